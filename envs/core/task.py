"""The backend-agnostic driving task: ego model + sensors + observation + reward + failures on one road.

:class:`DrivingTask` consumes a :class:`~edsac_envs.core.traffic_interface.TrafficState` and knows nothing of where it comes
from, so the numpy IDM/MOBIL env and the SUMO env compose the same object and give identical observations and rewards
for the same scene. Scenes can be built directly (``set_ego`` + ``set_traffic``/``make_traffic``) for tests.

Per env step (:meth:`DrivingTask.step`): validate + clip the action, then for each simulation frame advance the ego
(dynamic bicycle model, dt), update its Frenet pose, lane and t_lanekeep, and let the backend advance the traffic
given the new ego pose; finally :meth:`evaluate` builds the observation, the reward terms and the failure. The
action's steering increment dxi is per *policy* step: with several frames per step it is spread evenly over them
(dxi / frames each), acc_x_exp is held.

Interpretations where the paper is silent (documented choices, configurable where it makes sense):

* actions outside ``[-pi/9, pi/9] x [-4, 2]`` are clipped to the bounds; non-finite actions raise ``ValueError``;
  the smoothness terms use the clipped action;
* lane membership is the lane containing the ego's *centre*; a lane change is the moment this lane index changes.
  t_lanekeep is the time since the last change (incremented by dt before the check), a change while
  t_lanekeep < ``min_lanekeep_time`` (3 s) is the failure ``lane_change_too_soon``; t_lanekeep starts at
  ``initial_lanekeep_time`` (default 0 s: the ego has just entered its lane, so an immediate lane change fails);
* failures, in priority order: ``collision`` (the ego's rotated box overlaps any other vehicle's box, SAT),
  ``off_road`` (any ego corner beyond an outer road edge), ``lane_change_too_soon``;
* the ego starts on its lane centre, aligned with the road, at steady-state cornering (yaw rate u kappa and the linear
  bicycle model's steering for the local curvature), with zero acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from edsac_envs.core.geometry import box_corners, boxes_overlap_one
from edsac_envs.core.observation import EGO_FEATURES, LOOKAHEAD_M, observation_space, pack_observation
from edsac_envs.core.reward import r_rule, r_safe, r_smooth, r_speed
from edsac_envs.core.road import Road
from edsac_envs.core.sensors import DEFAULT_NOISE_STD, SensorConfig, SensorModel, wrap_angle
from edsac_envs.core.traffic_interface import EgoPose, TrafficBackend, TrafficState
from edsac_envs.core.vehicle import EgoVehicle, VehicleParams

ACTION_LOW = np.array([-math.pi / 9.0, -4.0], dtype=np.float32)
"""Lower action bounds: steering wheel increment (rad per policy step), expected longitudinal acceleration (m/s^2)."""
ACTION_HIGH = np.array([math.pi / 9.0, 2.0], dtype=np.float32)
"""Upper action bounds (rad per policy step, m/s^2)."""
COLLISION = "collision"
"""``info["failure"]`` of an overlap with another vehicle's box."""
OFF_ROAD = "off_road"
"""``info["failure"]`` of the ego's box past either road edge."""
LANE_CHANGE_TOO_SOON = "lane_change_too_soon"
"""``info["failure"]`` of a lane change within the paper's 3 s of the last one."""
FAILURES = (COLLISION, OFF_ROAD, LANE_CHANGE_TOO_SOON)
"""Every failure type, in the priority order of :meth:`DrivingTask.failure`."""
_BOUNDS = (float(ACTION_LOW[0]), float(ACTION_HIGH[0]), float(ACTION_LOW[1]), float(ACTION_HIGH[1]))
_TWO_PI = 2.0 * math.pi
SPEED_HOLD_GAIN = 1.0
"""Gain of the speed hold (m/s^2 of expected acceleration per m/s of speed error), clipped to the action bounds."""


def speed_hold_acceleration(target: float, speed: float) -> float:
    """The expected acceleration (m/s^2) of a proportional speed hold at ``target`` from ``speed`` (both m/s).

    The longitudinal controller of the paper's real-vehicle test (lateral control by the policy only, at 20 km/h);
    used by the envs' ``speed_hold_kmh`` and by the steering-disturbance evaluation.
    """
    return min(max(SPEED_HOLD_GAIN * (target - speed), _BOUNDS[2]), _BOUNDS[3])


def default_task_config() -> dict[str, Any]:
    """The task core's config sections (merged into the env's ``default_config()``); units in the key names/comments."""
    return {
        "ego": {
            "length": 4.8,  # m
            "width": 1.8,  # m
            "kf": -128916.0,  # N/rad
            "kr": -85944.0,  # N/rad
            "lf": 1.06,  # m
            "lr": 1.85,  # m
            "mass": 1412.0,  # kg
            "iz": 1536.7,  # kg m^2
            "steering_ratio": 16.0,  # steering wheel angle / front wheel angle
            "xi_max": 7.85,  # rad (450 deg) steering wheel bound
            "acc_time_constant": 0.3,  # s, first-order lag of acc_x behind acc_x_exp
        },
        "sensors": {
            "lidar_range": 80.0,  # m
            "camera_range": 100.0,  # m
            "camera_fov_deg": 38.0,  # deg
            "occlusion": True,
            "noise": True,
            "noise_std": list(DEFAULT_NOISE_STD),  # m, m, m/s, rad, m, m
            "origin_offset": 0.0,  # m ahead of the ego centre
        },
        "reward": {
            "failure_reward": -5000.0,
            "v_max_kmh": 120.0,  # km/h, v_max of R_speed
            "safe_vehicles": "observed",  # "observed" (the set X) or "all" (every simulated vehicle)
            "speed_floor": 1.0,  # m/s, floor of the divisors in R_safe
            "min_lanekeep_time": 3.0,  # s
        },
        "initial_lanekeep_time": 0.0,  # s
        "max_observed_vehicles": 20,  # N_max
        "normalize_observation": True,
        "observation_mode": "dict",  # "dict" or "sequence"
    }


@dataclass
class StepResult:
    """What :meth:`DrivingTask.evaluate` returns.

    :param observation: the observation dict
    :param reward: the scalar reward (failure reward on failure, else the sum of the terms)
    :param terms: the reward terms ``speed``, ``smooth``, ``rule``, ``safe``
    :param failure: ``None`` or one of :data:`FAILURES`
    """

    observation: dict[str, np.ndarray]
    reward: float
    terms: dict[str, float]
    failure: str | None


class DrivingTask:
    """Ego, sensors, observation, reward and failure checks on a :class:`Road`, fed with a :class:`TrafficState`.

    :param road: the road
    :param config: a config dict with the sections of :func:`default_task_config` (extra keys are ignored, so the
        whole env config can be passed; validation is the env's job, see ``edsac_envs.config``)
    """

    road: Road
    ego: EgoVehicle
    sensors: SensorModel
    traffic: TrafficState
    traffic_s: np.ndarray
    traffic_d: np.ndarray
    s: float
    d: float
    road_heading: float
    lane: int
    t_lanekeep: float
    lane_change_violation: bool
    last_action: np.ndarray
    observed: np.ndarray
    observed_true: np.ndarray
    n_max: int
    normalize: bool
    mode: str

    def __init__(self, road: Road, config: Mapping[str, Any] | None = None) -> None:
        cfg = dict(default_task_config())
        if config:
            cfg.update({k: v for k, v in config.items() if k in cfg})
        self.config = cfg
        self.road = road
        self.ego = EgoVehicle(VehicleParams(**cfg["ego"]))
        sc = dict(cfg["sensors"])
        sc["noise_std"] = tuple(float(v) for v in sc["noise_std"])
        self.sensors = SensorModel(SensorConfig(**sc))
        self._noise_std = np.asarray(self.sensors.config.noise_std, dtype=np.float64)
        rc = cfg["reward"]
        if rc["safe_vehicles"] not in ("observed", "all"):
            raise ValueError(f"reward.safe_vehicles must be 'observed' or 'all', got {rc['safe_vehicles']!r}")
        self.failure_reward = float(rc["failure_reward"])
        self.v_max = float(rc["v_max_kmh"]) / 3.6
        self.safe_vehicles = str(rc["safe_vehicles"])
        self.speed_floor = float(rc["speed_floor"])
        self.min_lanekeep_time = float(rc["min_lanekeep_time"])
        self.initial_lanekeep_time = float(cfg["initial_lanekeep_time"])
        self.n_max = int(cfg["max_observed_vehicles"])
        if self.n_max < 1:
            raise ValueError(f"max_observed_vehicles must be >= 1, got {self.n_max}")
        self.normalize = bool(cfg["normalize_observation"])
        self.mode = str(cfg["observation_mode"])
        self.observation_space = observation_space(self.mode, self.n_max)
        self.set_traffic(TrafficState.empty())
        self.last_action = np.zeros(2)
        self.set_ego(s=0.0, d=float(road.lane_center(0)), speed=0.0)

    # ------------------------------------------------------------------ scene
    def set_ego(
        self,
        s: float,
        d: float,
        speed: float,
        phi_rel: float | None = None,
        v_y: float = 0.0,
        yaw_rate: float | None = None,
        xi: float | None = None,
        acc_x: float = 0.0,
        acc_y: float = 0.0,
        t_lanekeep: float | None = None,
    ) -> None:
        """Place the ego by its Frenet pose (m, m), speed (m/s), heading relative to the road (rad) and dynamic state.

        ``yaw_rate`` and ``xi`` default to steady-state cornering on the local curvature (0 on straights), and then a
        zero ``v_y`` is replaced by the steady-state lateral speed; ``phi_rel=None`` aligns the *velocity* with the
        road (heading = road heading - atan(v_y / u), the sideslip; 0 on straights);
        ``t_lanekeep`` defaults to ``initial_lanekeep_time``.

        :param s: arc length along the reference line (m)
        :param d: lateral offset (m, positive to the left)
        :param speed: longitudinal speed u (m/s)
        :param phi_rel: heading relative to the road (rad); ``None`` = velocity along the road
        :param v_y: lateral speed (m/s)
        :param yaw_rate: yaw rate (rad/s); ``None`` = steady cornering
        :param xi: steering wheel angle (rad); ``None`` = steady cornering
        :param acc_x: longitudinal acceleration (m/s^2)
        :param acc_y: lateral acceleration (m/s^2)
        :param t_lanekeep: time since the last lane change (s); ``None`` = ``initial_lanekeep_time``
        """
        x, y, th = self.road.to_world(s, d)
        kappa = float(self.road.curvature_at(s))
        kappa_lane = kappa / (1.0 - kappa * d)  # curvature of the path at offset d
        if yaw_rate is None or xi is None:
            w_ss, v_ss, xi_ss = self._steady_cornering(speed, kappa_lane)
            if yaw_rate is None:
                yaw_rate = w_ss
                v_y = v_y if v_y != 0.0 else v_ss
            if xi is None:
                xi = xi_ss
        if phi_rel is None:
            phi_rel = -math.atan2(v_y, speed) if speed > 0.1 else 0.0
        self.ego.set_state(float(x), float(y), float(th) + phi_rel, speed, v_y, yaw_rate, xi, acc_x, acc_y)
        self.s, self.d, self.road_heading = float(s), float(d), float(th)
        self.lane = int(self.road.lane_index(self.d))
        self.t_lanekeep = self.initial_lanekeep_time if t_lanekeep is None else float(t_lanekeep)
        self.lane_change_violation = False

    def _steady_cornering(self, u: float, kappa: float) -> tuple[float, float, float]:
        """Yaw rate (rad/s), lateral speed (m/s) and steering wheel angle (rad) of steady cornering on ``kappa``.

        Solves the fixed point of the discrete model (docs/vehicle_model.md), which is the linear bicycle model's steady
        state: w = u kappa and the 2x2 system for (v, delta).

        :param u: longitudinal speed (m/s)
        :param kappa: path curvature (1/m)
        """
        p = self.ego.params
        w = u * kappa
        if u < 0.1 or kappa == 0.0:
            return w, 0.0, p.steering_ratio * kappa * (p.lf + p.lr)
        kf, kr, lf, lr, m = p.kf, p.kr, p.lf, p.lr, p.mass
        a = np.array([[-(kf + kr), kf * u], [lf * kf - lr * kr, -lf * kf * u]])
        b = np.array([(lf * kf - lr * kr - m * u * u) * w, -(lf * lf * kf + lr * lr * kr) * w])
        v, delta = np.linalg.solve(a, b)
        return w, float(v), float(delta) * p.steering_ratio

    def set_traffic(self, traffic: TrafficState) -> None:
        """Replace the surrounding traffic (projects it to Frenet unless the state carries ``s``/``d``).

        :param traffic: the vehicles around the ego
        """
        self.traffic = traffic
        if traffic.s is not None and traffic.d is not None:
            self.traffic_s, self.traffic_d = traffic.s, traffic.d
        elif len(traffic) == 0:
            self.traffic_s, self.traffic_d = np.zeros(0), np.zeros(0)
        else:
            self.traffic_s, self.traffic_d = self.road.to_frenet(traffic.x, traffic.y)

    def make_traffic(
        self,
        s: np.ndarray,
        d: np.ndarray,
        speed: np.ndarray,
        length: np.ndarray | float = 4.8,
        width: np.ndarray | float = 1.8,
        phi_rel: np.ndarray | float = 0.0,
        kind: np.ndarray | int = 0,
    ) -> TrafficState:
        """Build a :class:`TrafficState` from Frenet poses (m), speeds (m/s), sizes (m), relative headings (rad).

        :param s: arc lengths (m)
        :param d: lateral offsets (m)
        :param speed: speeds (m/s)
        :param length: body lengths (m)
        :param width: body widths (m)
        :param phi_rel: headings relative to the road (rad)
        :param kind: type indices
        """
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        n = s.shape[0]
        d = np.broadcast_to(np.asarray(d, dtype=np.float64), (n,)).copy()
        x, y, th = self.road.to_world(s, d)
        f = lambda a: np.broadcast_to(np.asarray(a, dtype=np.float64), (n,)).copy()  # noqa: E731
        return TrafficState(
            x=x,
            y=y,
            heading=th + f(phi_rel),
            speed=f(speed),
            length=f(length),
            width=f(width),
            ids=np.arange(n, dtype=np.int64),
            kind=np.broadcast_to(np.asarray(kind, dtype=np.int64), (n,)).copy(),
            s=s,
            d=d,
        )

    def ego_pose(self) -> EgoPose:
        """The ego pose handed to traffic backends."""
        e = self.ego
        return EgoPose(e.x, e.y, e.phi, e.u, e.params.length, e.params.width, self.s, self.d)

    # ------------------------------------------------------------------ dynamics
    @staticmethod
    def clip_action(action: Any) -> np.ndarray:
        """Validate and clip an action to ``[ACTION_LOW, ACTION_HIGH]`` (float64, shape (2,)).

        :param action: ``[dxi (rad per policy step), acc_x_exp (m/s^2)]``
        :raises ValueError: wrong shape or non-finite entries
        """
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) = [dxi (rad), acc_x_exp (m/s^2)], got shape {np.shape(action)}")
        dxi, acc = float(a[0]), float(a[1])  # two scalars: math is cheaper than np.isfinite / np.clip
        if not (math.isfinite(dxi) and math.isfinite(acc)):
            raise ValueError(f"action must be finite, got {a.tolist()} ([dxi (rad), acc_x_exp (m/s^2)])")
        lo0, hi0, lo1, hi1 = _BOUNDS
        return np.array((min(max(dxi, lo0), hi0), min(max(acc, lo1), hi1)))

    def step_ego(self, dxi: float, acc_x_exp: float, dt: float) -> None:
        """Advance the ego by one frame of ``dt`` s and update its Frenet pose, lane and t_lanekeep.

        :param dxi: steering wheel increment of this frame (rad)
        :param acc_x_exp: expected longitudinal acceleration (m/s^2)
        :param dt: frame length (s)
        """
        e = self.ego
        e.step(dxi, acc_x_exp, dt)
        self.s, self.d, self.road_heading = self.road.frenet_one(e.x, e.y, self.s + e.u * dt)
        lane = int(self.road.lane_index(self.d))
        self.t_lanekeep += dt
        if lane != self.lane:
            if self.t_lanekeep < self.min_lanekeep_time:
                self.lane_change_violation = True
            self.t_lanekeep = 0.0
            self.lane = lane

    def step(self, action: Any, backend: TrafficBackend | None, dt: float, frames: int = 1) -> np.ndarray:
        """Apply one (clipped) action for ``frames`` frames of ``dt`` s; the backend (if any) advances the traffic.

        The steering wheel increment dxi is the change over the whole policy step: it is spread evenly over the
        frames (dxi / ``frames`` per frame, a constant wheel rate; the ``xi_max`` bound applies per frame), so the wheel
        ends the step at xi + dxi whatever the simulation frequency. acc_x_exp is held for all frames.

        :param action: ``[dxi (rad per policy step), acc_x_exp (m/s^2)]``, clipped to the bounds
        :param backend: the traffic backend, or ``None`` to keep the traffic as it is
        :param dt: frame length (s)
        :param frames: simulation frames per policy step
        :return: the applied (clipped) action
        """
        a = self.clip_action(action)
        self.last_action = a
        self.lane_change_violation = False
        dxi = float(a[0]) / frames if frames > 1 else float(a[0])
        for _ in range(frames):
            self.step_ego(dxi, float(a[1]), dt)
            if backend is not None:
                self.set_traffic(backend.step(self.ego_pose(), dt))
        return a

    # ------------------------------------------------------------------ observation
    @property
    def heading_rel(self) -> float:
        """Phi_ego: the ego's heading relative to the road's centre line (rad, wrapped to [-pi, pi))."""
        return (self.ego.phi - self.road_heading + math.pi) % _TWO_PI - math.pi  # wrap_angle on a Python float

    def ego_features(self, m: int) -> np.ndarray:
        """x_else in the paper's order (docs/task.md; physical units), given the number ``m`` of observed vehicles.

        :param m: number of observed vehicles
        """
        e, road = self.ego, self.road
        phi_rel = self.heading_rel
        hl, hw = 0.5 * e.params.length, 0.5 * e.params.width
        reach = hl * abs(math.sin(phi_rel)) + hw * abs(math.cos(phi_rel))  # outermost corner's lateral extent
        d_left = road.half_width - (self.d + reach)
        d_right = (self.d - reach) + road.half_width
        lo, hi = float(road.speed_lower[self.lane]), float(road.speed_upper[self.lane])
        out = np.empty(len(EGO_FEATURES))
        out[:15] = (
            e.u,
            e.v,
            e.w,
            phi_rel,
            e.xi,
            e.acc_x,
            e.acc_y,
            self.d - road.lane_center(self.lane),
            d_left,
            d_right,
            float(self.lane),
            hi - e.u,
            e.u - lo,
            self.t_lanekeep,
            float(m),
        )
        heading = road.headings_py((self.s, *(self.s + ahead for ahead in LOOKAHEAD_M)))
        out[15:] = [h - heading[0] for h in heading[1:]]
        # The scalars the reward and failure checks read, as Python floats (numpy scalar arithmetic is slow).
        self._scalars = (phi_rel, float(out[7]), d_left, d_right, hi - e.u, e.u - lo)
        return out

    def vehicle_features(self, idx: np.ndarray) -> np.ndarray:
        """True (noise-free) features (k, 6) of the vehicles ``idx``: D_long, D_lat, dv, Phi_other, L, W.

        :param idx: traffic indices (k,)
        """
        t = self.traffic
        s = self.traffic_s[idx]
        out = np.empty((idx.shape[0], 6))
        # Written in place (out=): one numpy call per column instead of a temporary and a copy.
        np.subtract(s, self.s, out=out[:, 0])
        np.subtract(self.traffic_d[idx], self.d, out=out[:, 1])
        np.subtract(t.speed[idx], self.ego.u, out=out[:, 2])
        out[:, 3] = wrap_angle(t.heading[idx] - self.road.heading_at(s))
        t.length.take(idx, out=out[:, 4], mode="clip")  # idx is valid: "clip" only skips take's buffering
        t.width.take(idx, out=out[:, 5], mode="clip")
        return out

    def observe(self, rng: np.random.Generator | None) -> dict[str, np.ndarray]:
        """Detect the vehicles, keep the nearest ``N_max``, add noise (if enabled and ``rng`` given), pack.

        Side effects: ``observed`` (indices into the traffic) and ``observed_true`` (their noise-free features).

        :param rng: generator of the sensor noise; ``None`` = no noise
        """
        t, e = self.traffic, self.ego
        idx, self._dist = self.sensors.detect(e.x, e.y, e.phi, t.x, t.y, t.heading, t.length, t.width)
        idx = idx[: self.n_max]  # nearest first
        self.observed = idx
        feats = self.vehicle_features(idx)
        self.observed_true = feats
        if self.sensors.config.noise and rng is not None and idx.size:
            feats = feats + rng.standard_normal(feats.shape) * self._noise_std
        ego = self.ego_features(idx.size)
        self._ego_features, self._ego_scalars = ego, self._scalars
        return pack_observation(feats, ego, self.mode, self.n_max, self.normalize)

    # ------------------------------------------------------------------ reward / failure
    def reward_terms(self, action: np.ndarray | None = None) -> dict[str, float]:
        """R_speed, R_smooth, R_rule, R_safe (docs/task.md) of the current state.

        Call after :meth:`observe` (R_safe uses its observed set). ``action`` defaults to the last applied one.

        :param action: the applied action ``[dxi (rad), acc_x_exp (m/s^2)]``; ``None`` = the last one
        """
        e = self.ego
        a = self.last_action if action is None else self.clip_action(action)
        phi_rel, d_center, d_left, d_right, up_minus_u, u_minus_lo = self._ego_scalars
        if self.safe_vehicles == "observed":
            x = self.observed_true
        else:
            x = self.vehicle_features(np.arange(len(self.traffic)))
        dxi, acc = a.tolist()
        return {
            "speed": r_speed(e.u, self.v_max),
            "smooth": r_smooth(e.acc_x, acc, e.xi_exp, dxi, phi_rel, e.v, e.w, e.acc_y),
            "rule": r_rule(d_center, d_left, d_right, e.u, e.u - u_minus_lo, up_minus_u + e.u),
            "safe": r_safe(
                x[:, 0], x[:, 1], x[:, 2] + e.u, x[:, 4], x[:, 5], e.u, e.params.length, e.params.width, self.speed_floor
            ),
        }

    def collided(self) -> np.ndarray:
        """Indices of the vehicles whose box overlaps the ego's (rotated boxes, SAT)."""
        t, e = self.traffic, self.ego
        if len(t) == 0:
            return np.zeros(0, dtype=np.int64)
        dist = np.hypot(t.x - e.x, t.y - e.y)
        reach = 0.5 * (np.hypot(t.length, t.width) + math.hypot(e.params.length, e.params.width))
        cand = (dist <= reach).nonzero()[0]
        if cand.size == 0:
            return cand
        hit = boxes_overlap_one(
            e.x,
            e.y,
            e.phi,
            e.params.length,
            e.params.width,
            t.x[cand],
            t.y[cand],
            t.heading[cand],
            t.length[cand],
            t.width[cand],
        )
        return cand[hit]

    def failure(self) -> str | None:
        """The current failure (priority collision > off_road > lane_change_too_soon) or ``None``."""
        if self.collided().size:
            return COLLISION
        if hasattr(self, "_ego_scalars"):
            d_left, d_right = self._ego_scalars[2:4]
        else:
            self.ego_features(0)
            d_left, d_right = self._scalars[2:4]
        if min(d_left, d_right) < 0.0:
            return OFF_ROAD
        if self.lane_change_violation:
            return LANE_CHANGE_TOO_SOON
        return None

    def evaluate(self, rng: np.random.Generator | None = None, action: np.ndarray | None = None) -> StepResult:
        """Observation, reward, reward terms and failure of the current state (rng: sensor noise; None = no noise).

        :param rng: generator of the sensor noise; ``None`` = no noise
        :param action: the applied action; ``None`` = the last one
        """
        obs = self.observe(rng)
        terms = self.reward_terms(action)
        failure = self.failure()
        reward = self.failure_reward if failure is not None else float(sum(terms.values()))
        return StepResult(obs, reward, terms, failure)

    def ego_corners(self) -> np.ndarray:
        """World corners of the ego box (4, 2) (m)."""
        e = self.ego
        return box_corners(
            np.array([e.x]), np.array([e.y]), np.array([e.phi]), np.array([e.params.length]), np.array([e.params.width])
        )[0]


__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "EGO_FEATURES",
    "SPEED_HOLD_GAIN",
    "DrivingTask",
    "StepResult",
    "default_task_config",
    "speed_hold_acceleration",
]
