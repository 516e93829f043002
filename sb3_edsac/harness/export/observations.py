"""Real observations for parity checks: random-action rollouts of an E-DSAC env, stacked into one batch."""

from __future__ import annotations

from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np

from sb3_edsac.deploy.module import OBS_KEYS

__all__ = ["collect_observations"]


def collect_observations(
    env_id: str = "edsac/Highway-v0", n: int = 256, seed: int = 0, env_config: dict[str, Any] | None = None
) -> dict[str, np.ndarray]:
    """Real observations for parity checks: random-action rollouts (reset on termination), stacked into a batch.

    :param env_id: gymnasium id (``import edsac_envs`` registers the E-DSAC ids)
    :param n: number of observations
    :param seed: seed of the env and of the actions
    :param env_config: env config overrides
    :return: dict of arrays with leading dimension ``n``
    """
    env = gym.make(env_id, config=env_config or {})
    try:
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out: list[dict[str, np.ndarray]] = []
        episode = 0
        while len(out) < n:
            out.append(obs)
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset(seed=seed + episode)
    finally:
        env.close()
    return {k: np.stack([o[k] for o in out]).astype(np.float32) for k in OBS_KEYS}
