"""Reward scaling for off-policy algorithms: the rewards the critic learns from, not the returns anyone reports.

The DSAC authors multiply every environment reward by ``reward_scale`` before it reaches the replay buffer (0.2 in their
DSAC-v1 ``Main.py`` together with the fixed TD bound b = 10, which is in reward units). The driving task's raw rewards
(good steps ~+30 .. +70, slow driving down to -700, failures -5000) make Q of order 1e3 at raw scale, so almost every
target is clipped and the entropy term is negligible; a scale of ~0.01 restores both.

:class:`RewardScaleMixin` scales the reward *as it is stored* (``OffPolicyAlgorithm._store_transition``), so every
algorithm that samples its buffer (DSAC, SAC, TD3, DDPG, ...) trains on ``reward_scale * r`` while the ``Monitor``
episode returns, ``rollout/ep_rew_mean``, ``EvalCallback`` results and every evaluation stay in the env's units.
A buffer saved with one scale and reloaded under another mixes both: keep the scale of a resumed run. Under
``VecNormalize`` SB3 stores the original (unnormalised) rewards and this scale is not applied: use one or the other.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_edsac.validation import finite_float

__all__ = ["RewardScaleMixin", "check_reward_scale"]


def check_reward_scale(value: Any) -> float:
    """Validate ``reward_scale`` (a finite float > 0) and return it as a float.

    :param value: the requested scale (dimensionless)
    :raises ValueError: when it is not a finite positive number
    """
    return finite_float("reward_scale", value, above=0.0, hint="dimensionless")


class RewardScaleMixin:
    """Multiply the rewards stored in the replay buffer by ``self.reward_scale`` (put it before the SB3 class).

    The subclass sets ``self.reward_scale`` (through :func:`check_reward_scale`) before ``_setup_model``.
    """

    reward_scale: float = 1.0

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's ``_store_transition`` with ``reward * reward_scale`` (the episode bookkeeping reads ``infos``)."""
        scale = float(getattr(self, "reward_scale", 1.0))
        if scale != 1.0:
            reward = np.asarray(reward, dtype=np.float32) * np.float32(scale)
        super()._store_transition(  # type: ignore[misc]  # a mixin of SB3's off-policy algorithm
            replay_buffer, buffer_action, new_obs, reward, dones, infos
        )
