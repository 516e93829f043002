"""A rule-based safety shield around any ego policy of the E-DSAC highway envs (not in the paper).

``SafetyShield(policy, env)`` is an SB3-``predict``-compatible policy: it asks ``policy`` for its action, then
corrects that action where it would produce one of the task's failures, with the IDM + MOBIL driver's formulas
(:class:`~edsac_envs.drivers.IDMMobilDriver`) on the **true scene of the env's task core** (privileged information,
like the driver's). It is a deployment option for a learned policy, the kind of rule-based fallback an automated
vehicle keeps beside a learned planner; a shielded policy is a different policy from the learned one and is reported
under its own name. Each step, in this order:

* **Lane-line crossing** (the failures ``lane_change_too_soon`` and ``off_road``, and the collisions of a lane change
  into an occupied gap): the ego's centre is predicted to cross a lane line within ``horizon`` s at its current lateral
  speed (u sin(Phi_ego), m/s); towards the road's edge or a lane it may not enter, the guarded line is where the
  body's side would reach the lane line (a corner past the edge is ``off_road``; a wide vehicle beside reaches close to
  the line), and inside that band the ego counts as crossing it whichever way it moves. The crossing is held back
  when it would come before ``t_lanekeep`` reaches the task's 3 s rule plus ``keep_margin``, when it would leave the
  road, when the gap in the lane being entered is unsafe (a vehicle beside the ego or its new follower braking harder
  than ``max_braking_imposed``, MOBIL's safety criterion), or when the ego creeps towards the line slower than
  ``min_lateral_speed`` (a policy that turns back just after the line breaks the 3 s rule). Held back means the
  steering increment of the driver's lane-keeping controller towards the current lane's centre, or the policy's own
  where it turns the same way harder.
* **Longitudinal** (rear-end collisions): ``acc_x_exp = min(policy's, IDM's braking)``, with IDM's interaction term
  only (no desired speed: the shield does not drive the speed, the policy does) and the shield's ``time_gap``, behind
  the leader of the current lane and, while a crossing goes ahead, of the lane being entered (the traffic's other
  IDM parameters).

The shield only steers back towards the lane centre or brakes harder than the policy, so a policy that keeps its lane
and a safe distance drives exactly as without it. ``last_interventions`` counts the steps at which each
correction acted since the last reset (``steer``, ``acc``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from edsac_envs.core.task import ACTION_HIGH, ACTION_LOW, DrivingTask
from edsac_envs.drivers import IDMMobilDriver

__all__ = ["EDGE_MARGIN", "INTERVENTION_KINDS", "SHIELD_SETTINGS", "SafetyShield", "is_finite_number"]

EDGE_MARGIN = 0.3
"""Lateral margin (m) beyond half the ego's width kept from the road edge or the line beside a car the ego may not pass:
a heading of a few degrees swings the body's front corners out by L/2 sin(Phi_ego), about 0.2 m at 5 deg."""
INTERVENTION_KINDS = ("steer", "acc")
"""The corrections counted in ``last_interventions``: a crossing held back, a braking limit applied."""
SHIELD_SETTINGS = ("horizon", "keep_margin", "max_braking_imposed", "time_gap", "min_lateral_speed")
"""The shield's numeric keyword arguments (see :class:`SafetyShield`'s ``:param:``s)."""


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float (not a bool): the shield's settings and the training penalties.

    :param value: a setting's value
    """
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


class SafetyShield:
    """A learned (or any) ego policy with its failure-producing actions corrected by rules.

    :param policy: an object with SB3's ``predict(obs, state, episode_start, deterministic)``, or ``None`` for the
        corrections alone (:meth:`correct`; :class:`~edsac_envs.shielded_env.ShieldedEnv` trains through them)
    :param env: the gymnasium env the policy drives (its ``unwrapped.task`` is read; one env, not a VecEnv)
    :param horizon: look-ahead of the lane-line crossing prediction (s, > 0)
    :param keep_margin: margin over the task's ``min_lanekeep_time`` before a crossing may go ahead (s, >= 0)
    :param max_braking_imposed: MOBIL's safety bound on the new follower's deceleration for a crossing (m/s^2, > 0)
    :param time_gap: IDM's time gap T of the longitudinal check (s, > 0; the traffic's is 1.0 s)
    :param min_lateral_speed: a crossing goes ahead only at this lateral speed towards the new lane or more (m/s, >= 0)
    """

    policy: Any
    """The wrapped policy (``None``: corrections only)."""

    def __init__(
        self,
        policy: Any | None,
        env: Any,
        horizon: float = 1.5,
        keep_margin: float = 0.3,
        max_braking_imposed: float = 4.0,
        time_gap: float = 0.6,
        min_lateral_speed: float = 0.3,
    ) -> None:
        if policy is not None and not hasattr(policy, "predict"):
            raise TypeError(f"SafetyShield needs a policy with predict(); got {type(policy).__name__}")
        if hasattr(env, "envs"):
            raise ValueError("SafetyShield drives one gymnasium env, not a VecEnv")
        self.check_settings(
            dict(
                horizon=horizon,
                keep_margin=keep_margin,
                max_braking_imposed=max_braking_imposed,
                time_gap=time_gap,
                min_lateral_speed=min_lateral_speed,
            )
        )
        self.policy = policy
        self.env = env
        self.horizon = float(horizon)
        self.keep_margin = float(keep_margin)
        self.time_gap = float(time_gap)
        self.min_lateral_speed = float(min_lateral_speed)
        self.driver = IDMMobilDriver(env, max_braking_imposed=max_braking_imposed, lane_memory=False)
        self.last_interventions = dict.fromkeys(INTERVENTION_KINDS, 0)

    @staticmethod
    def check_settings(settings: Mapping[str, Any]) -> None:
        """Refuse a settings mapping the shield cannot use, naming the key (before any env or model is built).

        :param settings: keys of :data:`SHIELD_SETTINGS` with their values
        :raises ValueError: an unknown key, or a value that is not a finite number in its range
        """
        for key, value in settings.items():
            if key not in SHIELD_SETTINGS:
                raise ValueError(f"SafetyShield: unknown setting {key!r}; expected some of {list(SHIELD_SETTINGS)}")
            ok = is_finite_number(value)
            may_be_zero = key in ("keep_margin", "min_lateral_speed")
            if not ok or value < 0.0 or (not may_be_zero and value == 0.0):
                bound = ">= 0" if may_be_zero else "> 0"
                raise ValueError(f"SafetyShield: {key}={value!r} must be a finite number {bound}")

    def reseed(self, seed: int) -> None:
        """Forward an episode's seed to the policy if it draws (the protocol calls this at each episode start).

        :param seed: the episode's seed
        """
        self.last_interventions = dict.fromkeys(INTERVENTION_KINDS, 0)
        if callable(getattr(self.policy, "reseed", None)):
            self.policy.reseed(seed)

    def crossing(self, task: DrivingTask) -> tuple[int, float]:
        """The lane line the ego's centre is predicted to cross within ``horizon`` s, and when.

        :param task: the task core
        :return: ``(side, t_cross)``: side +1 (left, towards higher lane indices) or -1 (right), 0 for none; t_cross in s
            (``inf`` for none)
        """
        self.driver.bind(task)
        side, t_cross, _ = self._crossing(task)
        return side, t_cross

    def _crossing(self, task: DrivingTask) -> tuple[int, float, bool]:
        """:meth:`crossing` (the driver bound to ``task``), and whether the lane line crossed is one the body must keep
        off (:meth:`_blocked`; ``False`` for none)."""
        off = task.d - float(task.road.lane_center(task.lane))
        d_dot = task.ego.u * math.sin(task.heading_rel)  # lateral speed along the road normal (m/s)
        guarded = {k: self._blocked(task, k) for k in (-1, 1)}
        for k in (-1, 1):  # already inside the band at a road edge or beside a car: crossing "now", whichever way it moves
            if guarded[k] and self._room(task, k, off, body=True) <= 0.0:
                return k, 0.0, True
        if abs(d_dot) < 1e-6:
            return 0, math.inf, False
        side = 1 if d_dot > 0 else -1
        t_cross = max(self._room(task, side, off, body=guarded[side]), 0.0) / abs(d_dot)
        return (side, t_cross, guarded[side]) if t_cross <= self.horizon else (0, math.inf, False)

    def _blocked(self, task: DrivingTask, side: int) -> bool:
        """Whether the ego's body must keep off the line towards ``side``: the road ends there, or the lane there is
        unsafe to enter (:meth:`~edsac_envs.drivers.IDMMobilDriver.gap_unsafe`; a wide vehicle beside the ego reaches
        close to the line).

        :param task: the task core
        :param side: +1 left, -1 right
        """
        lane = task.lane + side
        return not 0 <= lane < task.road.n_lanes or self.driver.gap_unsafe(task, lane)

    @staticmethod
    def _room(task: DrivingTask, side: int, off: float, body: bool) -> float:
        """Lateral distance (m) the ego's centre may still move towards ``side`` before the line the shield guards.

        The lane line itself; with ``body``, the point where the body's side would reach it less :data:`EDGE_MARGIN`
        (half the width plus that margin inside the line: at a road edge a corner past it is ``off_road``, beside a car
        its side would touch).

        :param task: the task core
        :param side: +1 left, -1 right
        :param off: the ego centre's offset from its lane centre (m, + left)
        :param body: guard the body's side instead of the centre
        """
        room = 0.5 * task.road.lane_width - side * off
        return room - (0.5 * task.ego.params.width + EDGE_MARGIN) if body else room

    def correct(self, task: DrivingTask, action: np.ndarray) -> np.ndarray:
        """``action`` corrected for ``task``'s scene (see the module docstring).

        :param task: the task core after the last step
        :param action: the policy's ``[dxi (rad), acc_x_exp (m/s^2)]``
        :return: the corrected action within the action bounds
        """
        self.driver.bind(task)  # this episode's IDM / MOBIL parameters for the driver's formulas below
        dxi, acc = float(action[0]), float(action[1])
        side, t_cross, blocked = self._crossing(task)
        entering = task.lane + side if side else None
        if entering is not None:
            too_soon = task.t_lanekeep + t_cross < task.min_lanekeep_time + self.keep_margin
            # A crossing at a crawl is one the policy may turn back from just after the line: the 3 s rule again.
            hesitant = side * task.ego.u * math.sin(task.heading_rel) < self.min_lateral_speed
            if too_soon or hesitant or blocked:  # blocked: off the road or into a gap MOBIL calls unsafe
                back = self.driver.steer_towards(task, task.lane)
                # The policy's own increment is kept where it turns back harder than the lane-keeping controller.
                dxi = dxi if dxi * back > 0.0 and abs(dxi) > abs(back) else back
                entering = None
                self.last_interventions["steer"] += 1
        limit = self.driver.idm_command(task, task.lane, math.inf, self.time_gap)
        if entering is not None:
            limit = min(limit, self.driver.idm_command(task, entering, math.inf, self.time_gap))
        if limit < acc:
            acc = limit
            self.last_interventions["acc"] += 1
        return np.clip(np.array([dxi, acc], dtype=np.float32), ACTION_LOW, ACTION_HIGH)

    def predict(
        self, observation: Any, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """The policy's action for ``observation``, corrected for the env's current scene.

        :param observation: passed to the policy
        :param state: the policy's recurrent state, passed through
        :param episode_start: passed to the policy
        :param deterministic: passed to the policy
        :return: ``(action of shape (2,), state)``
        :raises RuntimeError: a shield built without a policy
        """
        if self.policy is None:
            raise RuntimeError("SafetyShield(None, env) has no policy to ask: it only corrects actions (correct())")
        action, state = self.policy.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        return self.correct(self.env.unwrapped.task, action), state
