"""Driver guidance: a Q-filtered behaviour-cloning term toward a reference driver's labels (not in the paper).

With ``driver_bc_coef`` lambda > 0 the learner asks a reference driver (``label_policy``, e.g. the IDM + MOBIL driver
deciding afresh at each step) at every env step what it would do in the current scene, whoever acts, and stores that
label with the transition (:class:`~sb3_edsac.buffers.DriverLabelledDictReplayBuffer`; the labels of DAgger, Ross et
al. 2011, on the learner's own states). The actor loss then gains

    lambda * mean_batch[ 1[V(s, a_d) > V(s, a_pi)] * ||a_pi - a_d||^2 ]

with ``a_pi = tanh(mean(s))`` the actor's deterministic action, ``a_d`` the label (both in the scaled units [-1,
1], so ``||.||^2`` is at most 4 per action dimension), and ``V = min_i (mu_i - risk_coef sigma_i)`` the critic's
score the actor climbs. The indicator is the Q-filter of Nair et al. 2018 ("Overcoming exploration in reinforcement
learning with demonstrations"): the actor is pulled toward the driver only where the critic scores the driver's
action above its own, so once it has learned to do better (to overtake where the driver follows) the term falls
silent there. With ``driver_bc_filter="none"`` the indicator is dropped: every labelled sample pulls (behaviour
cloning as a regulariser, as TD3+BC does with its data), so the actor stays where the critic's gain outweighs
lambda's pull, ``|dV/da| = 2 lambda |a_pi - a_d|`` per dimension. lambda is in the critic's units (the scaled
reward) per squared scaled action. Samples without a label (NaN) never count. The critic, its targets and the entropy
terms are unchanged.

lambda may fall (or rise) over training: ``driver_bc_coef_final`` and ``driver_bc_decay = (start, end)`` ramp it
linearly over those env steps (:mod:`sb3_edsac.step_ramps`, resumable), e.g. tethered to the driver while the critic
is young and freer once it knows the task. Labels are asked for and stored whenever lambda is above 0 anywhere on the
ramp, so a lambda that reaches 0 still logs how far the actor is from the driver (``train/bc_loss``).

Why: the learner's failures are collisions in scenes it drives into itself, and the critic knows more than the actor
uses (deployment-time selection among actor proposals by the critic halves them); the rule driver never fails, and
its action is a candidate the actor's gradient ascent on the critic need not find.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th

from sb3_edsac.buffers import DRIVER_ACTION_KEY
from sb3_edsac.step_ramps import check_ramp, ramp_at
from sb3_edsac.validation import finite_float

__all__ = [
    "BC_FILTERS",
    "DriverLabelMixin",
    "check_driver_bc_coef",
    "check_driver_bc_decay",
    "check_driver_bc_filter",
    "driver_bc_loss",
]

BC_FILTERS: tuple[str, ...] = ("q", "none")
"""``driver_bc_filter`` values: ``"q"`` (Nair et al.'s Q-filter) or ``"none"`` (every labelled sample: plain behaviour
cloning as a regulariser, the actor tethered to the driver with the critic's gain against lambda's pull)."""


def check_driver_bc_coef(value: Any) -> float:
    """Validate ``driver_bc_coef`` (a finite float >= 0; critic units per squared scaled action) and return it.

    :param value: the requested coefficient
    :raises ValueError: when it is negative, not finite or not a number
    """
    return finite_float("driver_bc_coef", value, at_least=0.0, hint="0: no driver guidance, the paper's actor loss")


def check_driver_bc_decay(final: Any, decay: Any) -> tuple[float | None, tuple[int, int] | None]:
    """Validate ``driver_bc_coef_final`` (>= 0) and ``driver_bc_decay`` (``(start, end)`` env steps) together.

    :param final: lambda at and after the end of the decay, or ``None`` for a constant lambda
    :param decay: ``(start, end)`` env steps over which lambda moves linearly from ``driver_bc_coef`` to ``final``, or
        ``None`` together with ``final=None``
    :return: ``(final, (start, end))``, or ``(None, None)``
    :raises ValueError: naming the key (only one given, a negative or non-finite final, a bad span)
    """
    return check_ramp("driver_bc_coef_final", final, "driver_bc_decay", decay, at_least=0.0)


def check_driver_bc_filter(value: Any) -> str:
    """Validate ``driver_bc_filter`` (one of :data:`BC_FILTERS`) and return it.

    :param value: the requested filter
    :raises ValueError: for any other value
    """
    if value not in BC_FILTERS:
        raise ValueError(f"driver_bc_filter={value!r}: expected one of {list(BC_FILTERS)}")
    return str(value)


def driver_bc_loss(
    actor_action: th.Tensor,
    driver_action: th.Tensor,
    value_driver: th.Tensor | None,
    value_actor: th.Tensor | None,
) -> tuple[th.Tensor, th.Tensor]:
    """The behaviour-cloning loss (Q-filtered when the critic's scores are given) and the fraction of the batch it
    applies to.

    :param actor_action: the actor's deterministic action, ``(batch, action_dim)`` in [-1, 1] (carries the gradient)
    :param driver_action: the labels, same shape (NaN rows: no label)
    :param value_driver: the critic's score of the labels, ``(batch, 1)`` (no gradient needed); ``None`` with
        ``value_actor`` ``None``: no filter
    :param value_actor: the critic's score of ``actor_action``, ``(batch, 1)``
    :return: ``(mean over the batch of mask * ||actor_action - driver_action||^2, mean of the mask)``, the mask being
        "labelled and ``value_driver > value_actor``" (without scores: "labelled")
    """
    labelled = th.isfinite(driver_action).all(dim=1, keepdim=True)
    if (value_driver is None) != (value_actor is None):
        raise ValueError("driver_bc_loss: give both critic scores (the Q-filter) or neither (no filter)")
    keep = (
        labelled if value_driver is None or value_actor is None else labelled & (value_driver.detach() > value_actor.detach())
    )
    mask = keep.to(actor_action.dtype)
    target = th.where(labelled, driver_action, th.zeros_like(driver_action))
    squared = ((actor_action - target) ** 2).sum(dim=1, keepdim=True)
    return (mask * squared).mean(), mask.mean()


class DriverLabelMixin:
    """Label every collected transition with ``label_policy``'s action (put it before the SB3 class).

    The subclass sets ``self.driver_bc_coef`` (through :func:`check_driver_bc_coef`) and optionally its ramp
    ``self.driver_bc_coef_final`` / ``self.driver_bc_decay`` (through :func:`check_driver_bc_decay`); ``label_policy``
    (an object with SB3's ``predict(observation, state, episode_start, deterministic)`` returning env actions, one row
    per sub-env) is set on the model before ``learn``, like ``warmup_policy``. With lambda 0 all along nothing is asked
    or stored.
    """

    driver_bc_coef: float = 0.0
    driver_bc_coef_final: float | None = None
    driver_bc_decay: tuple[int, int] | None = None
    label_policy: Any = None
    _pending_labels: np.ndarray | None = None  # the labels of the observation being acted on, scaled

    @property
    def uses_driver_labels(self) -> bool:
        """Whether lambda is above 0 anywhere on its ramp (then every transition is labelled)."""
        return max(self.driver_bc_coef, self.driver_bc_coef_final or 0.0) > 0

    def current_driver_bc_coef(self) -> float:
        """lambda now: ``driver_bc_coef``, or on its ramp to ``driver_bc_coef_final`` at this env step."""
        return ramp_at(self.driver_bc_coef, self.driver_bc_coef_final, self.driver_bc_decay, self.num_timesteps)  # type: ignore[attr-defined]

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        """SB3's ``_setup_learn``, then a clear error when labels are needed but there is no label policy."""
        out = super()._setup_learn(*args, **kwargs)  # type: ignore[misc]  # a mixin of SB3's off-policy algorithm
        if self.uses_driver_labels and self.label_policy is None:
            raise ValueError(
                f"driver_bc_coef={self.driver_bc_coef} (final {self.driver_bc_coef_final}): the behaviour-cloning term "
                "needs labels but no label_policy is "
                "set (set model.label_policy, e.g. edsac_envs.drivers.IDMMobilDriver(model.get_env(), lane_memory=False), "
                "or use sb3-edsac train --warmup-driver idm)"
            )
        if self.label_policy is not None and not hasattr(self.label_policy, "predict"):
            raise TypeError(f"label_policy has no predict(); got {type(self.label_policy).__name__}")
        return out

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """SB3's (or the warm-up's) action; first the label policy's action for the same observation."""
        if self.uses_driver_labels and self.label_policy is not None:
            unscaled, _ = self.label_policy.predict(self._last_obs, deterministic=True)  # type: ignore[attr-defined]
            unscaled = np.asarray(unscaled, dtype=np.float32).reshape(n_envs, -1)
            if not np.all(np.isfinite(unscaled)):
                raise ValueError(f"label_policy returned a non-finite action {unscaled.tolist()}")
            policy = self.policy  # type: ignore[attr-defined]
            self._pending_labels = np.clip(policy.scale_action(unscaled), -1.0, 1.0).astype(np.float32)
        return super()._sample_action(learning_starts, action_noise, n_envs)  # type: ignore[misc]

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's ``_store_transition`` with each sub-env's label in its ``info`` (read by the labelled buffer)."""
        labels, self._pending_labels = self._pending_labels, None
        if labels is not None:
            infos = [{**info, DRIVER_ACTION_KEY: labels[i]} for i, info in enumerate(infos)]
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)  # type: ignore[misc]

    def _excluded_save_params(self) -> list[str]:
        """SB3's list plus ``label_policy`` (it holds the training env) and the pending labels."""
        return [*super()._excluded_save_params(), "label_policy", "_pending_labels"]  # type: ignore[misc]
