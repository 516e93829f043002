"""Policy-like objects for the evaluation protocol: SB3 models, saved zips, the rule-based drivers, a random policy.

:func:`make_policy` turns a spec into a :class:`PolicyAdapter` bound to one env:

* an SB3 model (anything with ``predict``) or a policy-like object;
* a path to a saved ``.zip`` (algorithm detected, see :mod:`sb3_edsac.harness.evaluation.loading`);
* ``"rule"``: the env's rule-based driver (``edsac/Highway-v0``: :class:`edsac_envs.drivers.IDMMobilDriver`;
  ``edsac/SumoHighway-v0``: :class:`edsac_envs.sumo_driver.SumoDriver`, SUMO's Krauss + SL2015 driving the ego);
  ``"idm"`` / ``"sumo"`` name one of them explicitly;
* an :class:`~sb3_edsac.harness.driver_options.IDMDriverSpec`: the IDM + MOBIL driver with its settings
  (``sb3-edsac evaluate --driver-kwargs``);
* ``"random"``: uniform actions from the action space (seeded per episode);
* ``"zero"``: the zero action (keep the wheel, no acceleration request).

:func:`critic_guided` wraps a learned DSAC / E-DSAC spec in :class:`sb3_edsac.dsac.action_selection.CriticGuidedPolicy`
(``sb3-edsac evaluate --critic-candidates K``, settings in :class:`~sb3_edsac.dsac.action_selection.CriticSelection`);
the rule-based and builtin policies pass through unchanged. :func:`shielded` wraps a learned spec in a
:class:`ShieldedSpec`, which :func:`make_policy` binds as :class:`edsac_envs.shield.SafetyShield` around the learned
policy (``sb3-edsac evaluate --shield``; not in the paper).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from edsac_envs.shield import SafetyShield
from edsac_envs.sumo_driver import SumoDriver

from sb3_edsac.dsac.action_selection import CriticSelection
from sb3_edsac.harness.driver_options import IDMDriverSpec
from sb3_edsac.harness.evaluation.loading import load_model

__all__ = [
    "BUILTIN_POLICIES",
    "PolicyAdapter",
    "RandomPolicy",
    "ShieldedSpec",
    "ZeroPolicy",
    "critic_guided",
    "make_policy",
    "policy_label",
    "shielded",
]

BUILTIN_POLICIES: tuple[str, ...] = ("rule", "idm", "sumo", "random", "zero")


class RandomPolicy:
    """Uniform random actions (SB3 ``predict`` signature).

    :param action_space: the env's Box action space
    :param seed: seed of the action draws
    """

    def __init__(self, action_space: Any, seed: int = 0) -> None:
        self.space = action_space
        self.rng = np.random.default_rng(seed)

    def reseed(self, seed: int) -> None:
        """Restart the action stream (one stream per episode, so every run draws the same actions)."""
        self.rng = np.random.default_rng(seed)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        a = self.rng.uniform(self.space.low, self.space.high).astype(np.float32)
        return a, state


class ZeroPolicy:
    """The zero action: steering wheel held, zero expected acceleration."""

    def __init__(self, action_space: Any) -> None:
        self.shape = action_space.shape

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        return np.zeros(self.shape, dtype=np.float32), state


def policy_label(spec: Any) -> str:
    """A short name for a policy spec (file stem for zips, class name for objects)."""
    if isinstance(spec, str | Path):
        p = Path(spec)
        return p.stem if p.suffix == ".zip" or p.exists() else str(spec)
    if isinstance(spec, IDMDriverSpec):
        return "idm"
    return type(spec).__name__


class PolicyAdapter:
    """A policy bound to one env: ``reset(seed)`` at each episode start, ``act(obs)`` each step.

    :param policy: object with SB3's ``predict(obs, state, episode_start, deterministic)``
    :param name: label used in tables and plots
    :param deterministic: passed to ``predict``
    """

    def __init__(self, policy: Any, name: str, deterministic: bool = True) -> None:
        if not hasattr(policy, "predict"):
            raise TypeError(f"policy {name!r} has no predict(); got {type(policy).__name__}")
        self.policy = policy
        self.name = name
        self.deterministic = deterministic
        self._state: Any = None
        self._start = True

    def reset(self, seed: int) -> None:
        """Start an episode (recurrent state cleared; a policy with ``reseed``, the random and the critic-guided
        ones, restarts its draws from ``seed``, so every run of the protocol draws the same)."""
        self._state, self._start = None, True
        if callable(getattr(self.policy, "reseed", None)):
            self.policy.reseed(seed)

    def act(self, obs: Any) -> np.ndarray:
        """The action for ``obs`` (physical units); raises ``ValueError`` on non-finite output."""
        action, self._state = self.policy.predict(
            obs, state=self._state, episode_start=np.array([self._start]), deterministic=self.deterministic
        )
        self._start = False
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"policy {self.name!r} returned a non-finite action {action.tolist()}")
        return action


def critic_guided(spec: Any, selection: CriticSelection, algo: str | None = None) -> Any:
    """``spec`` with its actions chosen by its critic (:class:`~sb3_edsac.dsac.action_selection.CriticGuidedPolicy`).

    :param spec: a policy spec of :func:`make_policy`; builtin names (``rule``, ``random``, ...) and policy-like
        objects other than models are returned unchanged
    :param selection: the settings (one candidate: ``spec`` unchanged)
    :param algo: algorithm of a zip (default detected)
    :return: the wrapped policy, or ``spec``
    :raises TypeError: a learned policy without a distributional critic (SAC, TD3, E-SAC / E-TD3 / E-DDPG)
    """
    if not selection.active or (isinstance(spec, str) and spec.lower() in BUILTIN_POLICIES):
        return spec
    if isinstance(spec, str | Path):
        return selection.wrap(load_model(Path(spec), algo=algo))
    if hasattr(spec, "policy") and hasattr(spec, "learn"):  # an SB3 model
        return selection.wrap(spec)
    return spec


@dataclass(frozen=True)
class ShieldedSpec:
    """A learned policy spec driven through the rule-based safety shield (:class:`edsac_envs.shield.SafetyShield`).

    :param spec: the learned policy's spec (a model, a policy-like object or a ``.zip`` path)
    :param settings: the shield's keyword arguments (keys of :data:`edsac_envs.shield.SHIELD_SETTINGS`)
    """

    spec: Any
    settings: dict[str, float] = field(default_factory=dict)


def _is_builtin(spec: Any) -> bool:
    return isinstance(spec, IDMDriverSpec) or (isinstance(spec, str) and spec.lower() in BUILTIN_POLICIES)


def shielded(spec: Any, settings: dict[str, float] | None = None) -> Any:
    """``spec`` through the safety shield; the rule-based drivers and builtin policies are returned unchanged.

    :param spec: a policy spec of :func:`make_policy`
    :param settings: the shield's settings (default: its defaults)
    :return: a :class:`ShieldedSpec`, or ``spec``
    """
    return spec if _is_builtin(spec) else ShieldedSpec(spec, dict(settings or {}))


def _is_sumo_env(env: Any) -> bool:
    return hasattr(env.unwrapped, "set_ego_driver")


def make_policy(
    spec: Any, env: Any, name: str | None = None, algo: str | None = None, deterministic: bool = True
) -> PolicyAdapter:
    """Resolve ``spec`` (see the module docstring) into a policy bound to ``env``.

    The rule-based drivers attach to ``env`` (the SUMO driver switches the env to SUMO-driver mode; it takes effect
    at the next reset).

    :param spec: model, policy-like object, ``.zip`` path, or one of :data:`BUILTIN_POLICIES`
    :param env: the evaluation env (gymnasium, possibly wrapped)
    :param name: label (default: derived from ``spec``)
    :param algo: algorithm for zips (default: detected)
    :param deterministic: deterministic actions for learned policies
    :return: the adapter
    :raises ValueError: unknown string spec, or a driver that does not fit the env
    """
    if isinstance(spec, ShieldedSpec):
        inner = make_policy(spec.spec, env, name, algo, deterministic)
        return PolicyAdapter(SafetyShield(inner.policy, env, **spec.settings), name or f"{inner.name}+shield", deterministic)
    label = name or policy_label(spec)
    if isinstance(spec, IDMDriverSpec):
        return PolicyAdapter(spec.build(env), label)
    if isinstance(spec, str) and spec.lower() in BUILTIN_POLICIES:
        key = spec.lower()
        if key == "rule":
            key = "sumo" if _is_sumo_env(env) else "idm"
        if key == "sumo":
            if not _is_sumo_env(env):
                raise ValueError("policy 'sumo' (SUMO's own ego driver) needs edsac/SumoHighway-v0")
            return PolicyAdapter(SumoDriver(env), name or "sumo")
        if key == "idm":
            return PolicyAdapter(IDMDriverSpec().build(env), name or "idm")
        if key == "random":
            return PolicyAdapter(RandomPolicy(env.action_space), name or "random")
        return PolicyAdapter(ZeroPolicy(env.action_space), name or "zero")
    if isinstance(spec, str | Path):
        p = Path(spec)
        if p.suffix != ".zip" and not p.exists() and not p.with_suffix(".zip").exists():
            raise ValueError(f"policy {str(spec)!r} is neither a model file nor one of {BUILTIN_POLICIES}")
        return PolicyAdapter(load_model(p, algo=algo), label, deterministic)
    return PolicyAdapter(spec, label, deterministic)
