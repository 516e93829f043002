"""Warm-up by a driver: the first ``warmup_steps`` env steps of training are acted by another policy.

SB3's off-policy algorithms act uniformly at random until ``learning_starts``. On the driving task that fills the
replay buffer with a wheel jerked at random (every episode ends within seconds), so the critic first learns what
crashing costs and only later what following a leader at a safe distance earns. :class:`WarmupPolicyMixin` lets a
given policy act instead, for example the IDM + MOBIL rule driver: its transitions (its actions, the env's rewards)
enter the replay buffer like any other, and the learner's own updates start at ``learning_starts`` as usual, also
while the driver still acts (off-policy learning from the driver's data). From ``warmup_steps`` on the learner acts.

Nothing of the paper: its E-DSAC starts from its own exploration. The warm-up steps are env steps of the training
budget (``num_timesteps`` counts them, ``Monitor`` logs their episodes), so a curve over env steps stays honest.

``warmup_policy`` is an object with SB3's ``predict(observation, state, episode_start, deterministic)`` returning
actions in the env's units, one row per sub-env, e.g. ``edsac_envs.drivers.IDMMobilDriver(model.get_env())``. It holds
the env and is not saved with the model (``warmup_steps`` is); ``sb3-edsac train --warmup-driver idm`` builds it.

``warmup_noise_std`` (0 by default) adds Gaussian noise of that standard deviation to the warm-up policy's actions,
in the scaled units SB3 stores (the action space mapped to [-1, 1]; one value, or one per action dimension), before
the clip: the driver then also visits states off its own path and shows how it recovers from them (the idea of DART,
Laskey et al. 2017, "noise injection into the supervisor"). Without it a rule driver keeps the lane centre and the
buffer holds no state near the road's edge. The draws come from ``np.random`` (seeded by SB3's ``seed``, like SB3's
own action noise).

``warmup_handover`` (0 by default) makes the warm-up a per-episode hand-over instead of a block (the jump-start of
JSRL, Uchendu et al. 2023): the warm-up policy drives only the first ``h`` env steps of each episode and the learner
(SB3's uniform actions before ``learning_starts``, then its policy) the rest, with ``h`` fixed at the episode's first
step and falling linearly from ``warmup_handover`` at env step 0 to 0 at ``warmup_steps``. The learner then acts from
the first episode on, from the states the driver leads it to, and its own failures enter the buffer next to the
driver's data; after ``warmup_steps`` it drives whole episodes. 0 keeps the block: the warm-up policy drives every
step of the warm-up.

``warmup_start`` (0 by default) lets SB3's own sampling act before the warm-up policy: the warm-up policy acts from
env step ``warmup_start`` to ``warmup_steps`` (and a hand-over's horizon falls over that span). With ``warmup_start =
learning_starts`` the run first takes SB3's uniform random actions, as a run without a warm-up does (their crashes
show the critic both road edges), then the driver drives, then the learner.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "WarmupPolicyMixin",
    "add_warmup_noise",
    "check_warmup_handover",
    "check_warmup_noise_std",
    "check_warmup_start",
    "check_warmup_steps",
    "handover_horizon",
]


def check_warmup_steps(value: Any) -> int:
    """Validate ``warmup_steps`` (an integer >= 0, env steps) and return it as an int.

    :param value: the requested number of env steps
    :raises ValueError: when it is not a non-negative integer
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 0:
        raise ValueError(f"warmup_steps must be an integer >= 0 (env steps), got {value!r}")
    return int(value)


def check_warmup_handover(value: Any) -> int:
    """Validate ``warmup_handover`` (an integer >= 0, env steps from an episode's start) and return it as an int.

    :param value: the requested hand-over horizon at the start of training
    :raises ValueError: when it is not a non-negative integer
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 0:
        raise ValueError(
            f"warmup_handover must be an integer >= 0 (env steps from each episode's start driven by the warm-up "
            f"policy; 0 = the warm-up policy drives the whole warm-up), got {value!r}"
        )
    return int(value)


def handover_horizon(handover: int, num_timesteps: int, warmup_steps: int, warmup_start: int = 0) -> int:
    """Env steps the warm-up policy drives of an episode that starts at env step ``num_timesteps``.

    Linear from ``handover`` at ``warmup_start`` to 0 at ``warmup_steps`` (rounded down, so it reaches 0 exactly
    there); 0 outside the warm-up.

    :param handover: the horizon at the start of the warm-up (env steps)
    :param num_timesteps: env steps of training done when the episode starts
    :param warmup_steps: the env step at which the warm-up ends
    :param warmup_start: the env step at which it starts
    :return: the episode's hand-over step (env steps from its start; 0 = the learner drives it all)
    """
    if num_timesteps >= warmup_steps or num_timesteps < warmup_start:
        return 0
    return int(handover * (warmup_steps - num_timesteps) // (warmup_steps - warmup_start))


def check_warmup_start(value: Any, warmup_steps: int) -> int:
    """Validate ``warmup_start`` (an integer, 0 <= value <= ``warmup_steps``, env steps) and return it as an int.

    :param value: the env step at which the warm-up policy starts acting
    :param warmup_steps: the env step at which it stops
    :raises ValueError: when it is not an integer in that range
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= int(value) <= warmup_steps:
        raise ValueError(
            f"warmup_start must be an integer in [0, warmup_steps={warmup_steps}] (the env step at which the warm-up "
            f"policy starts acting; before it SB3's own sampling), got {value!r}"
        )
    return int(value)


def check_warmup_noise_std(value: Any) -> float | tuple[float, ...]:
    """Validate ``warmup_noise_std`` (finite and >= 0, scaled action units: one number or one per action dimension).

    :param value: the requested standard deviation(s)
    :return: a float, or a tuple of floats for per-dimension values
    :raises ValueError: when a value is negative, not finite or not a number, or the sequence is empty
    """
    seq = isinstance(value, list | tuple | np.ndarray)
    values = list(np.asarray(value).ravel()) if seq else [value]
    ok = len(values) > 0 and all(
        not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating) and np.isfinite(v) and v >= 0
        for v in values
    )
    if not ok:
        raise ValueError(
            f"warmup_noise_std must be a finite number >= 0 or a non-empty sequence of them, one per action dimension "
            f"(standard deviation in the scaled units [-1, 1]), got {value!r}"
        )
    return tuple(float(v) for v in values) if seq else float(value)


def add_warmup_noise(scaled: np.ndarray, std: float | tuple[float, ...], rng: np.random.Generator | None = None) -> np.ndarray:
    """``scaled`` (actions in the scaled units [-1, 1], one row per sub-env) plus Gaussian noise of ``std``, clipped.

    :param scaled: the warm-up policy's actions mapped to [-1, 1] (dimensionless)
    :param std: standard deviation, one value or one per action dimension (scaled units; 0 = no noise)
    :param rng: the generator to draw from (``None``: the global ``np.random``, which SB3's ``seed`` sets)
    :return: the noisy actions clipped to [-1, 1], float32
    """
    sigma = np.asarray(std, dtype=np.float32)
    out = np.asarray(scaled, dtype=np.float32)
    if np.any(sigma > 0):
        draw = np.random.standard_normal(out.shape) if rng is None else rng.standard_normal(out.shape)
        out = out + sigma * draw.astype(np.float32)
    return np.clip(out, -1.0, 1.0)


class WarmupPolicyMixin:
    """Let ``self.warmup_policy`` act while ``num_timesteps < self.warmup_steps`` (put it before the SB3 class).

    The subclass sets ``self.warmup_steps`` (through :func:`check_warmup_steps`); ``warmup_policy`` is set on the
    model before ``learn``. Its actions, plus ``warmup_noise_std`` Gaussian noise in the scaled units (no SB3
    ``action_noise``), are clipped to the action space and stored scaled to [-1, 1] like SB3's own.
    """

    warmup_steps: int = 0
    warmup_noise_std: float | tuple[float, ...] = 0.0
    warmup_handover: int = 0
    warmup_start: int = 0
    warmup_policy: Any = None
    _episode_steps: np.ndarray | None = None  # env steps since each sub-env's episode started
    _handover_at: np.ndarray | None = None  # each sub-env's episode step from which the learner drives

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        """SB3's ``_setup_learn``, then a clear error when warm-up steps are left but no warm-up policy is set.

        When SB3 resets the env (a new ``_last_obs``), every sub-env starts a new episode: the hand-over counters too.
        """
        last_obs = getattr(self, "_last_obs", None)
        out = super()._setup_learn(*args, **kwargs)  # type: ignore[misc]  # a mixin of SB3's off-policy algorithm
        n_envs = int(self.env.num_envs)  # type: ignore[attr-defined]
        if self._last_obs is not last_obs or self._episode_steps is None or len(self._episode_steps) != n_envs:  # type: ignore[attr-defined]
            self._episode_steps = np.zeros(n_envs, dtype=np.int64)
            self._handover_at = np.zeros(n_envs, dtype=np.int64)
        check_warmup_handover(self.warmup_handover)
        check_warmup_start(self.warmup_start, int(self.warmup_steps))
        left = int(self.warmup_steps) - max(int(self.num_timesteps), int(self.warmup_start))  # type: ignore[attr-defined]
        if left > 0 and self.warmup_policy is None:
            raise ValueError(
                f"warmup_steps={self.warmup_steps}: {left} warm-up env steps are left but no warmup_policy is set "
                "(set model.warmup_policy to an object with predict(obs) returning env actions, e.g. "
                "edsac_envs.drivers.IDMMobilDriver(model.get_env()), or use sb3-edsac train --warmup-driver idm)"
            )
        if self.warmup_policy is not None and not hasattr(self.warmup_policy, "predict"):
            raise TypeError(f"warmup_policy has no predict(); got {type(self.warmup_policy).__name__}")
        std = check_warmup_noise_std(self.warmup_noise_std)
        n_dims = int(np.prod(self.action_space.shape))  # type: ignore[attr-defined]
        if isinstance(std, tuple) and len(std) not in (1, n_dims):
            raise ValueError(
                f"warmup_noise_std={list(std)}: {len(std)} values for an action space of {n_dims} dimensions "
                "(give one number or one per dimension)"
            )
        return out

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The warm-up policy's action during the warm-up, else SB3's (random before ``learning_starts``, the policy's).

        :param learning_starts: SB3's random warm-up length (env steps)
        :param action_noise: SB3's exploration noise (not applied to the warm-up policy's actions)
        :param n_envs: number of sub-envs
        :return: ``(action in env units, action stored in the buffer, scaled to [-1, 1])``
        """
        step = int(self.num_timesteps)  # type: ignore[attr-defined]
        if self.warmup_policy is None or not self.warmup_start <= step < self.warmup_steps:
            return super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
        driver = self._driver_mask(n_envs)
        if not np.any(driver):  # after every episode's hand-over step: SB3's own sampling
            return super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
        unscaled, _ = self.warmup_policy.predict(self._last_obs, deterministic=True)  # type: ignore[attr-defined]
        unscaled = np.asarray(unscaled, dtype=np.float32).reshape(n_envs, -1)
        if not np.all(np.isfinite(unscaled)):
            raise ValueError(f"warmup_policy returned a non-finite action {unscaled.tolist()}")
        policy = self.policy  # type: ignore[attr-defined]
        scaled = add_warmup_noise(policy.scale_action(unscaled), self.warmup_noise_std)
        action = policy.unscale_action(scaled)
        if not np.all(driver):  # the learner's rows: SB3's own sampling (uniform before learning_starts, then the policy)
            own_action, own_scaled = super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]
            action = np.where(driver[:, None], action, np.asarray(own_action).reshape(n_envs, -1))
            scaled = np.where(driver[:, None], scaled, np.asarray(own_scaled).reshape(n_envs, -1))
        return action, scaled

    def _driver_mask(self, n_envs: int) -> np.ndarray:
        """Which sub-envs the warm-up policy drives this step (all of them without a hand-over).

        An episode's hand-over step is fixed at its first step, from :func:`handover_horizon`.
        """
        if self.warmup_handover <= 0:
            return np.ones(n_envs, dtype=bool)
        if self._episode_steps is None or self._handover_at is None:
            raise RuntimeError("warmup_handover: the episode counters are set in _setup_learn (call learn())")
        starting = self._episode_steps == 0
        step = int(self.num_timesteps)  # type: ignore[attr-defined]
        horizon = handover_horizon(self.warmup_handover, step, int(self.warmup_steps), int(self.warmup_start))
        self._handover_at[starting] = horizon
        return self._episode_steps < self._handover_at

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's ``_store_transition``, then each sub-env's episode step counter (0 again where an episode ended)."""
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)  # type: ignore[misc]
        if self._episode_steps is not None:
            self._episode_steps += 1
            self._episode_steps[np.asarray(dones, dtype=bool)] = 0

    def _excluded_save_params(self) -> list[str]:
        """SB3's list plus ``warmup_policy`` (it holds the training env) and the episode counters (reset with the env)."""
        return [*super()._excluded_save_params(), "warmup_policy", "_episode_steps", "_handover_at"]  # type: ignore[misc]
