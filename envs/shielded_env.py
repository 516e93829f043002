"""Training through the safety shield: a gymnasium wrapper that corrects each action before the env steps it (not in
the paper).

:class:`ShieldedEnv` puts :class:`~edsac_envs.shield.SafetyShield`'s correction between the learner and the env:
``step(action)`` steps ``shield.correct(task, action)`` instead of ``action``. An off-policy learner that wraps its
training env this way stores the action *it* chose (SB3 keeps its own action in the replay buffer), so its critic
learns the value of an action under the shielded dynamics: an action the shield would turn into a safe one is worth
what the safe one earns, and the failures the shield prevents never reach the buffer. That is what a policy deployed
through the shield (``sb3-edsac evaluate --shield``) meets; without a penalty it also removes the learner's reason to
avoid the unsafe actions itself.

``penalties`` (raw reward units, the paper's, per step; keyed by :data:`~edsac_envs.shield.INTERVENTION_KINDS`) are
subtracted from the reward of each step at which that correction acted, so the learner is also taught to need the
shield less (the "punishment" of shielded RL, Alshiekh et al. 2018). The term is reported as
``info["rewards"]["shield_penalty"]`` and which corrections acted as ``info["shield"]``. Wrapped *outside* the
``Monitor`` (where rl_zoo3's ``env_wrapper`` and SB3's ``make_vec_env(wrapper_class=...)`` put a wrapper), the logged
episode returns stay the env's own (no penalty), the executed (corrected) actions being those the env saw.

With rl_zoo3 / ``sb3-edsac train``::

    --hyperparams "env_wrapper:{'edsac_envs.shielded_env.ShieldedEnv': {'penalties': {'steer': 100.0}}}"
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from edsac_envs.shield import INTERVENTION_KINDS, SafetyShield, is_finite_number

__all__ = ["ShieldedEnv"]


class ShieldedEnv(gym.Wrapper):
    """An env whose actions pass through a :class:`~edsac_envs.shield.SafetyShield` before each step.

    :param env: a single edsac env (its ``unwrapped.task`` is read; not a VecEnv)
    :param penalties: reward subtracted at each step at which a correction acted (raw reward units per step, >= 0),
        keyed by :data:`~edsac_envs.shield.INTERVENTION_KINDS`; missing kinds cost 0; ``None``: no penalty
    :param shield_kwargs: the shield's settings (:data:`~edsac_envs.shield.SHIELD_SETTINGS`; its defaults otherwise)
    """

    shield: SafetyShield
    penalties: dict[str, float]

    def __init__(self, env: gym.Env, penalties: Mapping[str, float] | None = None, **shield_kwargs: float) -> None:
        super().__init__(env)
        self.penalties = self.check_penalties(penalties or {})
        SafetyShield.check_settings(shield_kwargs)  # an unknown key by name, before Python's unexpected-keyword error
        self.shield = SafetyShield(None, env, **shield_kwargs)

    @staticmethod
    def check_penalties(penalties: Mapping[str, float]) -> dict[str, float]:
        """Validate ``penalties`` and return one value per correction kind (0 where not given).

        :param penalties: raw reward units per step, keyed by correction kind
        :raises ValueError: an unknown kind, or a value that is not a finite number >= 0
        """
        for key, value in penalties.items():
            if key not in INTERVENTION_KINDS:
                raise ValueError(f"ShieldedEnv: unknown penalty {key!r}; expected some of {list(INTERVENTION_KINDS)}")
            if not is_finite_number(value) or value < 0:
                raise ValueError(f"ShieldedEnv: penalty {key}={value!r} must be a finite number >= 0 (reward units per step)")
        return {kind: float(penalties.get(kind, 0.0)) for kind in INTERVENTION_KINDS}

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        """Reset the env and the shield's correction counts (``last_interventions``).

        :param kwargs: passed to the env's ``reset``
        """
        self.shield.last_interventions = dict.fromkeys(INTERVENTION_KINDS, 0)
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        """Step the shield's correction of ``action``; the reward less the penalties of the corrections that acted.

        :param action: the learner's ``[dxi (rad), acc_x_exp (m/s^2)]``
        :return: gymnasium's 5-tuple; ``info["shield"]`` maps each correction kind to whether it acted this step,
            ``info["rewards"]["shield_penalty"]`` is the (non-positive) reward term added
        """
        before = dict(self.shield.last_interventions)
        core: Any = self.env.unwrapped  # an edsac env: its task core holds the scene the shield reads
        corrected = self.shield.correct(core.task, np.asarray(action, dtype=np.float32).reshape(-1))
        obs, reward, terminated, truncated, info = self.env.step(corrected)
        acted = {kind: self.shield.last_interventions[kind] > before[kind] for kind in INTERVENTION_KINDS}
        penalty = sum(self.penalties[kind] for kind in INTERVENTION_KINDS if acted[kind])
        info = dict(info)
        info["shield"] = acted
        info["rewards"] = {**info.get("rewards", {}), "shield_penalty": -penalty}
        return obs, float(reward) - penalty, terminated, truncated, info
