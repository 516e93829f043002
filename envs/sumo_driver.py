"""The "SUMO driver": SUMO itself drives the ego (Krauss car-following + SL2015 lane changing), as a policy-like object.

This is the paper's rule-based baseline (Sec. IV-C: "the SUMO rule-based ego"). The evaluation tools run it next to
learned policies on the same seeds, so it has SB3's ``predict`` signature.

How it attaches to the env: SUMO cannot follow actions it computes itself, so the *env* switches mode. In
``edsac/SumoHighway-v0`` with ``config={"sumo": {"ego_driver": "sumo"}}`` (or after ``env.unwrapped.set_ego_driver
("sumo")``, effective at the next ``reset``) the ego is an ordinary SUMO vehicle (vType ``ego``: the task's ego size,
sigma 0, speedFactor 1.0 with speedDev 0, docs/library_facts.md). Each step the env ignores the action, lets SUMO move
the ego, copies SUMO's pose, speed and acceleration into the task core's ego state (yaw rate from the heading change,
steering wheel angle from the kinematic bicycle relation ``delta = atan(L w / u)``), and then computes observation,
reward terms (with the *implied* action ``[xi_t - xi_{t-1}, acc_x]``) and failures with the same task core as for a
learned policy. The paper's 3 s lane-keeping rule is enforced on SUMO's ego by switching its autonomous lane changes
off for ``reward.min_lanekeep_time`` seconds after each lane change (``laneChangeMode`` 512 -> 1621).

:class:`SumoDriver` performs that attachment (``SumoDriver(env)`` or ``SumoDriver.attach(env)``, for a single env, a
gymnasium vector env or an SB3 ``VecEnv``) and its ``predict`` returns zero actions of the right shape (they are
ignored by an env in SUMO-driver mode; the applied implied action is ``env.unwrapped.task.last_action``).

Example (same seeds as a learned policy)::

    env = gym.make("edsac/SumoHighway-v0")
    driver = SumoDriver(env)                      # switches the env to SUMO-driver mode
    obs, info = env.reset(seed=0)
    action, _ = driver.predict(obs, deterministic=True)
    obs, reward, terminated, truncated, info = env.step(action)
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["SumoDriver"]


class SumoDriver:
    """Policy-like handle of SUMO's own driver model for the ego (see the module docstring).

    :param env: optional env to attach to now (a ``SumoHighwayEnv``, a wrapper of one, a gymnasium vector env or an
        SB3 ``VecEnv`` of them); the mode takes effect at the env's next ``reset``
    :param n_envs: number of parallel envs the observations come from when no env is given (batch size of ``predict``)
    """

    n_envs: int | None

    def __init__(self, env: Any | None = None, n_envs: int | None = None) -> None:
        self.n_envs = n_envs
        if env is not None:
            self.attach(env)

    def attach(self, env: Any) -> SumoDriver:
        """Switch ``env`` (or every sub-env of a vector env) to SUMO-driver mode from its next reset on.

        :param env: the env, wrapper, gymnasium vector env or SB3 VecEnv
        :raises TypeError: if the env is not a SUMO highway env
        """
        if hasattr(env, "env_method"):  # SB3 VecEnv
            env.env_method("set_ego_driver", "sumo")
            self.n_envs = int(env.num_envs)
        elif hasattr(env, "num_envs") and hasattr(env, "call"):  # gymnasium vector env
            env.call("set_ego_driver", "sumo")
            self.n_envs = int(env.num_envs)
        else:
            base = getattr(env, "unwrapped", env)
            if not hasattr(base, "set_ego_driver"):
                raise TypeError(f"SumoDriver needs edsac/SumoHighway-v0 (with set_ego_driver), got {type(base).__name__}")
            base.set_ego_driver("sumo")
            self.n_envs = None
        return self

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for ``observation`` (zeros: SUMO drives the ego; the env ignores them in SUMO-driver mode).

        :param observation: a single observation dict or a batch (leading axis = env)
        :param state: recurrent state (unused, returned as is)
        :param episode_start: episode starts (unused)
        :param deterministic: unused (SUMO's ego type has sigma 0, so the driver is deterministic given the seed)
        :return: ``(actions, state)``: shape ``(2,)`` for a single observation, ``(n_envs, 2)`` for a batch
        """
        ego = observation["ego"] if isinstance(observation, dict) else np.asarray(observation)
        ego = np.asarray(ego)
        if ego.ndim >= 2:
            return np.zeros((ego.shape[0], 2), dtype=np.float32), state
        return np.zeros(2, dtype=np.float32), state
