"""Rule-based reference driver for the E-DSAC highway envs: IDM + MOBIL driving the ego through the action interface.

``IDMMobilDriver(env)`` is usable wherever an SB3 model is: ``action, state = driver.predict(obs, state=None,
episode_start=None, deterministic=True)``. It reads the **true scene from the env's task core** (privileged, noise-free
information: ``env.unwrapped.task``, a :class:`~edsac_envs.core.task.DrivingTask`), not the observation, so it is a
reference for what a sensible rule-based ego achieves, comparable to the paper's SUMO rule-based ego. Any env exposing
``unwrapped.task`` works (``edsac/Highway-v0``, and the SUMO env if it does the same). For an SB3 ``DummyVecEnv`` pass
the VecEnv: one driver per sub-env, batched actions. The per-episode state (the lane target) is forgotten on
``episode_start`` and whenever a sub-env starts a new episode on its own (a new ``task`` object, which every reset
builds, or the env's step counter going back), so one driver can be reused over any number of episodes.

Policy (every step, after the env stepped), with the traffic's IDM and MOBIL formulas (``edsac_envs.traffic.idm``:
:func:`~edsac_envs.traffic.idm.idm_acceleration`, :func:`~edsac_envs.traffic.idm.mobil_incentive`,
:func:`~edsac_envs.traffic.idm.mobil_safe`) and the env's configured parameters (its ``traffic.idm`` and
``traffic.mobil`` sections, or the IDM backend's defaults where the env has none, as on SUMO; the MOBIL ones can be
overridden per driver):

* longitudinal: IDM with v0 = the current lane's upper limit, towards the leader in the target lane (and the current
  one while changing lanes), as acc_x_exp clipped to [-4, 2] m/s^2;
* lane choice: MOBIL at every step once t_lanekeep >= ``min_lanekeep_time`` (so the lane line is never crossed less
  than 3 s after the previous crossing): the incentive a_new - a_old + p (follower gains) (+ ``keep_right_bias`` to the
  right) must exceed ``min_acc_gain`` and the new follower's braking stay below ``max_braking_imposed``; with
  ``lookahead_lanes`` k > 0, a_new is the IDM acceleration behind the candidate lane's leader towards the highest upper
  limit among the candidate and the k lanes beyond it (MOBIL looks one lane ahead only, so from the rightmost lane,
  whose limit the next lane shares, it sees no reason to move towards the 120 km/h lanes two over); a change is
  aborted while the ego's centre is within ``ABORT_OFFSET`` (0.9 m) of its lane centre if a vehicle moves in beside it
  (bumper gap < 2 m) or the new follower would brake harder than that bound;
* lateral: a heading-and-offset controller to the target lane's centre, converted to a steering wheel angle through the
  linear bicycle model (yaw rate -> front wheel angle, times the steering ratio), sent as dxi = xi_des - xi clipped to
  the action bound.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from edsac_envs.core.task import ACTION_HIGH, ACTION_LOW, DrivingTask
from edsac_envs.traffic.idm import (
    IDMParameters,
    default_idm_config,
    default_mobil_config,
    idm_acceleration,
    mobil_incentive,
    mobil_safe,
)

__all__ = ["ABORT_OFFSET", "DRIVER_SETTINGS", "MOBIL_KEYS", "IDMMobilDriver"]

ABORT_OFFSET = 0.9
"""A lane change is aborted only while the ego's centre is within this lateral distance of its lane centre (m)."""
MOBIL_KEYS = ("politeness", "min_acc_gain", "max_braking_imposed", "keep_right_bias")
"""The ``traffic.mobil`` keys the driver uses (``enabled`` and ``decision_period`` are the traffic's own)."""
DRIVER_SETTINGS = (*MOBIL_KEYS, "min_lanekeep_time", "lateral_gain", "heading_gain", "lookahead_lanes")
"""The driver's numeric keyword arguments (the MOBIL overrides and its own controller settings; see its ``:param:``s)."""


def _traffic_section(env: Any, name: str) -> Mapping[str, Any] | None:
    """The env's ``config["traffic"][name]`` section, or ``None`` where it has none.

    :param env: a gymnasium env (wrapped or not) or ``None``
    :param name: ``"idm"`` or ``"mobil"``
    """
    cfg = getattr(getattr(env, "unwrapped", env), "config", None)
    traffic = cfg.get("traffic") if isinstance(cfg, Mapping) else None
    section = traffic.get(name) if isinstance(traffic, Mapping) else None
    return section if isinstance(section, Mapping) else None


class IDMMobilDriver:
    """IDM + MOBIL ego driver, SB3-``predict`` compatible.

    :param env: a gymnasium env whose ``unwrapped`` has a ``task`` (DrivingTask), or an SB3 VecEnv with ``envs``
    :param min_acc_gain: MOBIL threshold (m/s^2); ``None`` = the env's ``traffic.mobil.min_acc_gain``
    :param max_braking_imposed: MOBIL safety bound on the new follower's deceleration (m/s^2); ``None`` = the env's
    :param keep_right_bias: MOBIL bonus for moving right (m/s^2); ``None`` = the env's
    :param politeness: MOBIL politeness (dimensionless); ``None`` = the env's
    :param min_lanekeep_time: no lane change before this time in lane (s; the task's 3 s rule plus a margin)
    :param lateral_gain: gain from lateral offset (m) to desired heading (rad per m, scaled by 10 m/s over speed)
    :param heading_gain: gain from heading error (rad) to yaw rate (1/s)
    :param lookahead_lanes: lanes beyond a candidate lane whose upper speed limit counts in the candidate's incentive
        (a whole number >= 0; 0 = MOBIL as published, the candidate's own limit only); the longitudinal IDM always
        drives towards the current lane's own limit
    :param lane_memory: keep the lane target between steps (a lane change, once begun, is driven to its end unless
        aborted); ``False`` decides afresh at every step from the ego's current lane (MOBIL from there, else that
        lane's centre), so the action depends on the scene only, not on what the driver did before: what the driver
        would do in a scene another policy drove into
    """

    def __init__(
        self,
        env: Any,
        min_acc_gain: float | None = None,
        max_braking_imposed: float | None = None,
        keep_right_bias: float | None = None,
        politeness: float | None = None,
        min_lanekeep_time: float = 3.5,
        lateral_gain: float = 0.15,
        heading_gain: float = 1.5,
        lookahead_lanes: float = 0,
        lane_memory: bool = True,
    ) -> None:
        if not float(lookahead_lanes).is_integer() or lookahead_lanes < 0:
            raise ValueError(f"lookahead_lanes={lookahead_lanes!r} must be a whole number >= 0")
        self.lookahead_lanes = int(lookahead_lanes)
        self.env = env
        self.lane_memory = bool(lane_memory)
        self.sub = list(env.envs) if hasattr(env, "envs") else None
        given = dict(
            min_acc_gain=min_acc_gain,
            max_braking_imposed=max_braking_imposed,
            keep_right_bias=keep_right_bias,
            politeness=politeness,
        )
        self.mobil_overrides: dict[str, float] = {k: float(v) for k, v in given.items() if v is not None}
        self.params = dict(min_lanekeep_time=min_lanekeep_time, lateral_gain=lateral_gain, heading_gain=heading_gain)
        self._idm_params = self.idm_parameters(None)
        self._mobil = self.mobil_parameters(None, self.mobil_overrides)
        # Per-episode state, keyed by sub-env index: the lane target, the episode it belongs to (task, env steps) and
        # the IDM and MOBIL parameters read from the sub-env's config at the episode's start.
        self._target: dict[int, int] = {}
        self._episode: dict[int, tuple[DrivingTask, int | None]] = {}
        self._params_by_key: dict[int, tuple[IDMParameters, dict[str, float]]] = {}

    @staticmethod
    def idm_parameters(env: Any) -> IDMParameters:
        """The IDM parameters the driver uses on ``env``: those of its traffic.

        :param env: a gymnasium env (wrapped or not) or ``None``; its ``config["traffic"]["idm"]`` section is used
            where it has one (``edsac/Highway-v0``), else the IDM backend's defaults (the SUMO env's traffic has no IDM
            section)
        :return: ``(acc_max (m/s^2), decel_comfort (m/s^2), time_gap (s), jam_distance (m), delta (-))``
        """
        return IDMParameters.from_config({**default_idm_config(), **(_traffic_section(env, "idm") or {})})

    @staticmethod
    def mobil_parameters(env: Any, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """The MOBIL parameters the driver uses on ``env``: its traffic's, then ``overrides``.

        :param env: a gymnasium env (wrapped or not) or ``None``; its ``config["traffic"]["mobil"]`` section is used
            where it has one, else the IDM backend's defaults
        :param overrides: values given to the driver (keys of :data:`MOBIL_KEYS`)
        :return: ``politeness`` (-), ``min_acc_gain``, ``max_braking_imposed``, ``keep_right_bias`` (m/s^2)
        """
        mobil = {**default_mobil_config(), **(_traffic_section(env, "mobil") or {}), **dict(overrides or {})}
        return {k: float(mobil[k]) for k in MOBIL_KEYS}

    def reset(self, key: int | None = None) -> None:
        """Forget the per-episode state (lane target, IDM/MOBIL parameters) of sub-env ``key``, or of all if ``None``.

        :param key: sub-env index, or ``None`` for all
        """
        if key is None:
            self._target.clear()
            self._episode.clear()
            self._params_by_key.clear()
        else:
            self._target.pop(key, None)
            self._episode.pop(key, None)
            self._params_by_key.pop(key, None)

    def _sync_episode(self, task: DrivingTask, key: int, steps: int | None = None) -> None:
        """Reset ``key``'s per-episode state when ``task`` belongs to a new episode.

        A new episode is a different task object (every env reset builds a new :class:`DrivingTask`) or, when the
        env's step counter ``steps`` is known, a counter that went back (a reset that kept the task object).

        :param task: the sub-env's current task core
        :param key: sub-env index
        :param steps: the env's step counter (``env.unwrapped.steps``), or ``None`` if unknown
        """
        last = self._episode.get(key)
        if last is None or last[0] is not task or (steps is not None and last[1] is not None and steps < last[1]):
            self.reset(key)
        self._episode[key] = (task, steps)

    # ------------------------------------------------------------------ SB3 interface
    def predict(
        self, observation: Any, state: Any = None, episode_start: np.ndarray | None = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Actions [dxi, acc_x_exp] for the env's current scene(s).

        :param observation: ignored (the driver reads the task core)
        :param state: passed through
        :param episode_start: per sub-env flags (bool or array of shape (n_envs,)); a true flag resets that sub-env's
            per-episode state (a new episode is also detected without it, see :meth:`_sync_episode`)
        :param deterministic: ignored (the driver is deterministic)
        :return: ``(actions, state)``; actions of shape (2,) for a gymnasium env, (n_envs, 2) for a VecEnv
        """
        envs = [self.env] if self.sub is None else self.sub
        starts = (
            np.zeros(len(envs), dtype=bool)
            if episode_start is None
            else np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (len(envs),))
        )
        actions = []
        for i, e in enumerate(envs):
            base = e.unwrapped
            if starts[i]:
                self.reset(i)
            steps = getattr(base, "steps", None)
            self._sync_episode(base.task, i, int(steps) if isinstance(steps, (int, np.integer)) else None)
            actions.append(self.act(base.task, i))
        return (actions[0] if self.sub is None else np.stack(actions)), state

    # ------------------------------------------------------------------ policy
    def _in_lane(self, task: DrivingTask, lane: int) -> np.ndarray:
        """(n,) bool: the vehicles whose body overlaps ``lane`` (centre within half a lane plus half their width).

        :param task: the task core
        :param lane: lane index
        """
        road, t = task.road, task.traffic
        return np.abs(task.traffic_d - road.lane_center(lane)) < 0.5 * road.lane_width + 0.5 * t.width

    def _accel(
        self, v: float, v0: float, gap: float, v_front: float, half_lengths: float, params: IDMParameters | None = None
    ) -> float:
        """IDM acceleration (m/s^2) of one vehicle (the traffic's formula and this episode's parameters).

        :param v: own speed (m/s)
        :param v0: desired speed (m/s)
        :param gap: centre distance to the leader (m; ``inf`` for none)
        :param v_front: leader speed (m/s; 0 for none)
        :param half_lengths: (L_self + L_front) / 2 (m)
        :param params: IDM parameters; ``None`` = this episode's (the traffic's)
        """
        return float(
            idm_acceleration(
                np.array([v]),
                np.array([v0]),
                np.array([gap]),
                np.array([v_front]),
                np.array([half_lengths]),
                *(self._idm_params if params is None else params),
            )[0]
        )

    def _leader(self, task: DrivingTask, lane: int) -> int:
        """Traffic index of the nearest vehicle overlapping ``lane`` ahead of the ego's centre (-1 none).

        :param task: the task core
        :param lane: lane index
        """
        if len(task.traffic) == 0:
            return -1
        ahead = self._in_lane(task, lane) & (task.traffic_s > task.s)
        if not ahead.any():
            return -1
        cand = np.flatnonzero(ahead)
        return int(cand[np.argmin(task.traffic_s[cand])])

    def _follower(self, task: DrivingTask, lane: int) -> int:
        """Traffic index of the nearest vehicle overlapping ``lane`` at or behind the ego's centre (-1 none).

        :param task: the task core
        :param lane: lane index
        """
        if len(task.traffic) == 0:
            return -1
        behind = self._in_lane(task, lane) & (task.traffic_s <= task.s)
        if not behind.any():
            return -1
        cand = np.flatnonzero(behind)
        return int(cand[np.argmax(task.traffic_s[cand])])

    def _idm(
        self, task: DrivingTask, lane: int, v0: float | None = None, params: IDMParameters | None = None
    ) -> tuple[float, int]:
        """IDM acc_x_exp (m/s^2) behind the leader in ``lane``, and the leader's traffic index (-1 none).

        :param task: the task core
        :param lane: lane index
        :param v0: desired speed (m/s); ``None`` = the lane's upper limit
        :param params: IDM parameters; ``None`` = this episode's (the traffic's)
        """
        e, t = task.ego, task.traffic
        v0 = float(task.road.speed_upper[lane]) if v0 is None else v0
        lead = self._leader(task, lane)
        if lead < 0:
            return self._accel(e.u, v0, np.inf, 0.0, 0.0, params), -1
        return self._accel(
            e.u, v0, task.traffic_s[lead] - task.s, t.speed[lead], 0.5 * (t.length[lead] + e.params.length), params
        ), lead

    def _follower_acc(self, task: DrivingTask, lane: int, f: int, lead: int) -> float:
        """IDM acceleration (m/s^2) of vehicle ``f`` in ``lane`` behind vehicle ``lead`` (-1: none), v0 the lane's limit.

        :param task: the task core
        :param lane: the lane (its upper limit is v0)
        :param f: the follower's traffic index
        :param lead: its leader's traffic index, -1 for none
        """
        t = task.traffic
        v0 = float(task.road.speed_upper[lane])
        if lead < 0:
            return self._accel(t.speed[f], v0, np.inf, 0.0, 0.0)
        return self._accel(
            t.speed[f], v0, task.traffic_s[lead] - task.traffic_s[f], t.speed[lead], 0.5 * (t.length[f] + t.length[lead])
        )

    def _alongside(self, task: DrivingTask, lane: int, margin: float = 2.0) -> bool:
        """Whether a vehicle in ``lane`` overlaps the ego longitudinally (bumper gap below ``margin`` m, either side).

        :param task: the task core
        :param lane: lane index
        :param margin: bumper gap below which a vehicle is alongside (m)
        """
        e, t = task.ego, task.traffic
        if len(t) == 0:
            return False
        gap = np.abs(task.traffic_s - task.s) - 0.5 * (t.length + e.params.length)
        return bool(np.any(self._in_lane(task, lane) & (gap < margin)))

    def _behind_ego(self, task: DrivingTask, lane: int, f: int) -> float:
        """IDM acceleration (m/s^2) of vehicle ``f`` in ``lane`` with the ego as its leader, v0 the lane's limit.

        :param task: the task core
        :param lane: the lane (its upper limit is v0)
        :param f: the vehicle's traffic index
        """
        e, t = task.ego, task.traffic
        v0 = float(task.road.speed_upper[lane])
        return self._accel(t.speed[f], v0, task.s - task.traffic_s[f], e.u, 0.5 * (t.length[f] + e.params.length))

    def _follower_braking(self, task: DrivingTask, lane: int) -> float:
        """IDM acceleration of the follower in ``lane`` if the ego were its leader (m/s^2; 0 if none, -inf if too close).

        :param task: the task core
        :param lane: lane index
        """
        e, t = task.ego, task.traffic
        f = self._follower(task, lane)
        if f < 0:
            return 0.0
        if task.s - task.traffic_s[f] - 0.5 * (t.length[f] + e.params.length) <= 1.0:
            return -np.inf
        return self._behind_ego(task, lane, f)

    def _incentive_speed(self, task: DrivingTask, lane: int) -> float:
        """The desired speed (m/s) of the ego's IDM acceleration in candidate ``lane`` for the MOBIL incentive.

        The highest upper limit among ``lane`` and the ``lookahead_lanes`` lanes beyond it, on the side away from the
        ego's current lane (the lane's own limit with no lookahead).

        :param task: the task core
        :param lane: the candidate lane (next to the ego's current lane)
        """
        upper = task.road.speed_upper
        step = 1 if lane > task.lane else -1
        last = min(max(lane + step * self.lookahead_lanes, 0), len(upper) - 1)
        lo, hi = min(lane, last), max(lane, last)
        return float(np.max(upper[lo : hi + 1]))

    def _gain(self, task: DrivingTask, lane: int, acc_cur: float, a_nf_new: float) -> float:
        """MOBIL incentive (m/s^2, without the keep-right bias) of moving to ``lane``.

        The follower terms are evaluated only with a non-zero politeness (they are multiplied by it).

        :param task: the task core
        :param lane: the candidate lane
        :param acc_cur: the ego's IDM acceleration in its lane (m/s^2)
        :param a_nf_new: the candidate lane's follower's acceleration behind the ego (m/s^2; 0 without follower)
        """
        a_self_new, lead_new = self._idm(task, lane, self._incentive_speed(task, lane))
        p = self._mobil["politeness"]
        a_nf_old = a_of_new = a_of_old = 0.0
        if p != 0.0:
            nf, of = self._follower(task, lane), self._follower(task, task.lane)
            if nf >= 0:  # the new follower, now behind the ego's new leader
                a_nf_old = self._follower_acc(task, lane, nf, lead_new)
            if of >= 0:  # the old follower, now behind the ego, then behind the ego's old leader
                a_of_old = self._behind_ego(task, task.lane, of)
                a_of_new = self._follower_acc(task, task.lane, of, self._leader(task, task.lane))
        return float(mobil_incentive(a_self_new, acc_cur, a_nf_new, a_nf_old, a_of_new, a_of_old, p))

    def bind(self, task: DrivingTask, key: int = 0) -> None:
        """Bind ``task``'s episode to sub-env ``key``: a new episode resets its state, and the IDM and MOBIL parameters
        of that episode's config become the driver's (read once per episode) for the formulas that follow.

        :param task: the sub-env's task core; a task other than the last one seen for ``key`` starts a new episode
        :param key: sub-env index
        """
        if key not in self._episode or self._episode[key][0] is not task:
            self._sync_episode(task, key)
        if key not in self._params_by_key:  # read once per episode: the traffic's config of this episode
            envs = [self.env] if self.sub is None else self.sub
            env = envs[key] if 0 <= key < len(envs) else None
            self._params_by_key[key] = (self.idm_parameters(env), self.mobil_parameters(env, self.mobil_overrides))
        self._idm_params, self._mobil = self._params_by_key[key]

    def act(self, task: DrivingTask, key: int = 0) -> np.ndarray:
        """One action for ``task``'s current state (``key`` separates the sub-envs' lane targets).

        :param task: the sub-env's task core; a task other than the last one seen for ``key`` starts a new episode
        :param key: sub-env index
        :return: ``[dxi (rad), acc_x_exp (m/s^2)]`` within the action bounds
        """
        self.bind(task, key)
        p, mob = self.params, self._mobil
        road, e = task.road, task.ego
        target = self._target.get(key, task.lane) if self.lane_memory else task.lane
        if abs(task.d - float(road.lane_center(target))) > 1.5 * road.lane_width:
            target = task.lane  # a new episode started elsewhere: re-sync
        t_now = task.t_lanekeep
        acc_cur, _ = self._idm(task, task.lane)
        acc = acc_cur
        if (
            target != task.lane
            and abs(task.d - float(road.lane_center(task.lane))) <= ABORT_OFFSET
            and self.gap_unsafe(task, target)
        ):
            # The gap closed (someone moved in beside) while the ego can still stop short of the lane line: abort.
            # Later, its lateral momentum would carry its centre across the line and back within 3 s.
            target = task.lane
        if target != task.lane:
            acc = min(acc, self._idm(task, target)[0])
        elif t_now >= p["min_lanekeep_time"] and e.u > 1.0:
            best, best_gain = target, -np.inf
            for side, bias in ((-1, mob["keep_right_bias"]), (1, 0.0)):  # two candidate lanes, not a per-vehicle loop
                lane = task.lane + side
                if not 0 <= lane < road.n_lanes:
                    continue
                a_nf_new = self._follower_braking(task, lane)
                if not mobil_safe(a_nf_new, mob["max_braking_imposed"]):
                    continue
                gain = self._gain(task, lane, acc_cur, a_nf_new) + bias
                if gain > mob["min_acc_gain"] and gain > best_gain:
                    best, best_gain = lane, gain
            target = best
        self._target[key] = target
        return np.clip(np.array([self.steer_towards(task, target), acc], dtype=np.float32), ACTION_LOW, ACTION_HIGH)

    def steer_towards(self, task: DrivingTask, lane: int) -> float:
        """The lateral controller's steering-wheel increment dxi (rad, before the action bound) towards ``lane``'s centre.

        Desired heading towards the centre, the yaw rate to track it, converted to a steering wheel angle through the
        linear bicycle model (yaw rate -> front wheel angle, times the steering ratio).

        :param task: the task core
        :param lane: the target lane
        """
        p, road, e = self.params, task.road, task.ego
        err = float(road.lane_center(lane)) - task.d
        u = max(e.u, 1.0)
        phi_rel = task.heading_rel
        phi_des = max(-0.05, min(0.05, p["lateral_gain"] * err * 10.0 / max(u, 10.0)))
        kappa = float(road.curvature_at(task.s))
        w_des = u * kappa + p["heading_gain"] * (phi_des - phi_rel)
        vp = e.params
        wheelbase = vp.lf + vp.lr
        k_us = vp.mass * (vp.lr * -vp.kr - vp.lf * -vp.kf) / (wheelbase * vp.kf * vp.kr)
        xi_des = vp.steering_ratio * w_des * (wheelbase + k_us * u * u) / u
        return float(xi_des - e.xi)

    def gap_unsafe(self, task: DrivingTask, lane: int) -> bool:
        """Whether moving into ``lane`` now is unsafe: a vehicle beside the ego (bumper gap below 2 m) or the new
        follower braking harder than ``max_braking_imposed`` behind it (MOBIL's safety criterion).

        :param task: the task core
        :param lane: the lane to move into
        """
        return self._alongside(task, lane) or not mobil_safe(
            self._follower_braking(task, lane), self._mobil["max_braking_imposed"]
        )

    def idm_command(self, task: DrivingTask, lane: int, v0: float | None = None, time_gap: float | None = None) -> float:
        """The IDM acc_x_exp (m/s^2) behind ``lane``'s leader.

        :param task: the task core
        :param lane: lane index
        :param v0: desired speed (m/s); ``None`` = the lane's upper limit, ``inf`` = no free-road term (only the
            braking the leader demands)
        :param time_gap: IDM's time gap T (s); ``None`` = the traffic's
        """
        params = None if time_gap is None else self._idm_params._replace(time_gap=float(time_gap))
        return self._idm(task, lane, v0, params)[0]
