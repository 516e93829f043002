"""Vectorised numpy IDM + MOBIL traffic in a window around the ego, with recycling (issue 4).

Vehicles live in Frenet coordinates of the task's :class:`~edsac_envs.core.road.Road` (s along the centre line, d
positive to the left) as flat numpy arrays; one step costs O(n log n) (a single sort) whatever the road length.

* **Neighbours**: each vehicle occupies the lane of its centre and, while changing lanes, its target lane; the ego
  occupies the lanes its body overlaps. One sort of the keys ``lane * 1e6 + s`` answers every leader/follower query
  with ``searchsorted``.
* **IDM** (Treiber et al. 2000) in highway-env's form (``IDMVehicle.acceleration``), generalised to mixed lengths:
  a = A (1 - (v / v0)^delta) - A (d* / d)^2, d = centre distance along the road, d* = s0 + (L_self + L_front) / 2
  + v T + v dv / (2 sqrt(A B)); with two 5 m cars and s0 = 5 m this *is* highway-env's IDM (DISTANCE_WANTED = 10 m).
  v0 = min(preferred speed, the lane's upper limit); the result is clipped to +-``acc_limit``. While changing lanes the
  minimum of the accelerations behind the leaders of both lanes is used (as highway-env).
* **MOBIL** (Kesting et al. 2007) every ``decision_period`` s for all vehicles at once: change to the adjacent lane
  with the larger incentive a_new - a_old + p (follower gains) - threshold > 0, when the new follower's braking stays
  below ``max_braking_imposed`` and both physical gaps are positive. Moving right gets a ``keep_right_bias`` (m/s^2)
  bonus. A lane is allowed only if the vehicle's preferred speed reaches the lane's lower limit and, for trucks, if it is
  one of ``truck_lanes``.
* **Lane changes** are executed as a smooth quintic lateral motion (zero lateral speed and acceleration at both ends)
  over a duration drawn from ``lane_change_duration`` (s), so D_lat and side gaps are continuous. Heading = road
  heading + atan(d_dot / v).
* **Window and recycling**: ``vehicles_count`` vehicles (or ``vehicles_density`` veh/km/lane) are placed in
  [s_ego - window_behind, s_ego + window_ahead]; a vehicle that falls behind the window is moved to its front end, one
  that runs ahead of it to its back end (new id, new type, size and preferred speed), when the landing spot has at
  least ``spawn_gap`` m of free space to both neighbours in a random allowed lane; otherwise it retries next step.

All randomness comes from the generator given to :meth:`IDMMobilTraffic.reset`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from edsac_envs.core.road import Road
from edsac_envs.traffic.base import EgoPose, TrafficBackend, TrafficState

VEHICLE_TYPES: tuple[str, ...] = ("car_small", "car_medium", "car_large", "truck", "motorcycle")
"""Vehicle type names; ``TrafficState.kind`` indexes this tuple."""
TYPE_LENGTH = np.array([[3.6, 4.2], [4.3, 4.9], [4.9, 5.5], [10.0, 16.0], [2.0, 2.3]])
"""Uniform length range per type (m)."""
TYPE_WIDTH = np.array([[1.6, 1.75], [1.75, 1.9], [1.9, 2.05], [2.4, 2.55], [0.7, 0.9]])
"""Uniform width range per type (m)."""
TYPE_MAX_SPEED = np.array([np.inf, np.inf, np.inf, 90.0 / 3.6, np.inf])
"""Cap on the preferred speed per type (m/s): trucks 90 km/h."""
TRUCK = VEHICLE_TYPES.index("truck")
_BIG = 1.0e6  # lane stride of the sort keys (m), > any road length


def default_traffic_config() -> dict[str, Any]:
    """The ``traffic`` config section (units in comments)."""
    return {
        "vehicles_count": 50,
        "vehicles_density": None,  # veh/km/lane; when set, overrides vehicles_count
        "window_behind": 250.0,  # m
        "window_ahead": 450.0,  # m
        "vehicle_mix": {"car_small": 0.3, "car_medium": 0.35, "car_large": 0.1, "truck": 0.15, "motorcycle": 0.1},
        "truck_lanes": [0, 1],
        "spawn_gap": 20.0,  # m of free space (bumper to bumper) required at spawn
        "ego_clearance": 25.0,  # m kept free around the ego at reset (centre distance, ego lane)
        "lane_change_duration": [3.0, 5.0],  # s, uniform
        "idm": {
            "acc_max": 3.0,  # m/s^2 (highway-env COMFORT_ACC_MAX)
            "decel_comfort": 5.0,  # m/s^2 (-COMFORT_ACC_MIN)
            "time_gap": 1.5,  # s
            "jam_distance": 5.0,  # m bumper to bumper
            "delta": 4.0,
            "acc_limit": 6.0,  # m/s^2 (highway-env ACC_MAX)
        },
        "mobil": {
            "enabled": True,
            "politeness": 0.0,
            "min_acc_gain": 0.2,  # m/s^2
            "max_braking_imposed": 2.0,  # m/s^2
            "keep_right_bias": 0.1,  # m/s^2
            "decision_period": 1.0,  # s
        },
    }


def idm_acceleration(
    v: np.ndarray, v0: np.ndarray, gap_cc: np.ndarray, v_front: np.ndarray, half_lengths: np.ndarray,
    acc_max: float, decel: float, time_gap: float, jam: float, delta: float,
) -> np.ndarray:
    """IDM acceleration (m/s^2), highway-env form; ``gap_cc`` = centre distance (m, inf = free road).

    :param v: own speeds (m/s)
    :param v0: desired speeds (m/s)
    :param gap_cc: centre-to-centre distance to the leader along the road (m); ``np.inf`` for no leader
    :param v_front: leader speeds (m/s; ignored where gap_cc is inf)
    :param half_lengths: (L_self + L_front) / 2 (m)
    """
    ratio = np.maximum(v, 0.0) / np.maximum(v0, 1e-3)
    free = acc_max * (1.0 - (np.square(np.square(ratio)) if delta == 4.0 else np.power(ratio, delta)))
    d_star = jam + half_lengths + v * time_gap + v * (v - v_front) / (2.0 * math.sqrt(acc_max * decel))
    with np.errstate(invalid="ignore", divide="ignore"):
        inter = np.where(np.isfinite(gap_cc), acc_max * (d_star / np.maximum(gap_cc, 1e-3)) ** 2, 0.0)
    return free - inter


class IDMMobilTraffic(TrafficBackend):
    """The numpy IDM + MOBIL backend.

    :param config: the ``traffic`` section (see :func:`default_traffic_config`); validated by the env
    """

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        cfg = default_traffic_config()
        if config:
            cfg.update(config)
        self.config = cfg
        idm = cfg["idm"]
        self._idm = (float(idm["acc_max"]), float(idm["decel_comfort"]), float(idm["time_gap"]),
                     float(idm["jam_distance"]), float(idm["delta"]))
        self._acc_limit = float(idm["acc_limit"])
        mix = cfg["vehicle_mix"]
        unknown = set(mix) - set(VEHICLE_TYPES)
        if unknown:
            raise KeyError(f"unknown vehicle type(s) in traffic.vehicle_mix: {sorted(unknown)} (known: {VEHICLE_TYPES})")
        p = np.array([float(mix.get(t, 0.0)) for t in VEHICLE_TYPES])
        if np.any(p < 0) or p.sum() <= 0:
            raise ValueError(f"traffic.vehicle_mix weights must be >= 0 with a positive sum, got {dict(mix)}")
        self._mix = p / p.sum()
        self.road: Road | None = None
        self.rng: np.random.Generator | None = None
        self.n = 0
        self.time = 0.0
        self._step_count = 0

    # ------------------------------------------------------------------ setup
    def vehicle_count(self, road: Road) -> int:
        """Number of simulated vehicles for ``road`` (from the count or the density)."""
        cfg = self.config
        if cfg["vehicles_density"] is not None:
            window_km = (float(cfg["window_behind"]) + float(cfg["window_ahead"])) / 1000.0
            return round(float(cfg["vehicles_density"]) * window_km * road.n_lanes)
        return int(cfg["vehicles_count"])

    def _allowed(self, kind: np.ndarray, v_pref: np.ndarray) -> np.ndarray:
        """(n, n_lanes) bool: lanes each vehicle may use (truck lanes; preferred speed >= the lane's lower limit)."""
        road = self.road
        assert road is not None
        ok = v_pref[:, None] >= road.speed_lower[None, :] - 1e-9
        truck_ok = np.zeros(road.n_lanes, dtype=bool)
        truck_ok[[int(lane) for lane in self.config["truck_lanes"] if 0 <= int(lane) < road.n_lanes]] = True
        return ok & np.where((kind == TRUCK)[:, None], truck_ok[None, :], True)

    def _draw(self, kind: np.ndarray, lane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length, width and preferred speed (within the lane's range, capped per type) for new vehicles."""
        rng, road = self.rng, self.road
        assert rng is not None and road is not None
        k = kind.shape[0]
        u = rng.random((3, k))
        length = TYPE_LENGTH[kind, 0] + u[0] * (TYPE_LENGTH[kind, 1] - TYPE_LENGTH[kind, 0])
        width = TYPE_WIDTH[kind, 0] + u[1] * (TYPE_WIDTH[kind, 1] - TYPE_WIDTH[kind, 0])
        lo, hi = road.speed_lower[lane], np.minimum(road.speed_upper[lane], TYPE_MAX_SPEED[kind])
        hi = np.maximum(hi, lo)
        return length, width, lo + u[2] * (hi - lo)

    def _draw_kind(self, k: int) -> np.ndarray:
        assert self.rng is not None
        return self.rng.choice(len(VEHICLE_TYPES), size=k, p=self._mix).astype(np.int64)

    def reset(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> TrafficState:
        """Place the vehicles on a jittered slot grid in the window (none within ``ego_clearance`` of the ego)."""
        self.road, self.rng = road, rng
        cfg = self.config
        n = self.vehicle_count(road)
        if n < 0:
            raise ValueError(f"traffic.vehicles_count must be >= 0, got {n}")
        behind, ahead = float(cfg["window_behind"]), float(cfg["window_ahead"])
        spacing = float(cfg["spawn_gap"]) + 6.0
        n_slots = max(int((behind + ahead) // spacing), 1)
        slot_s = ego.s - behind + (np.arange(n_slots) + 0.5) * spacing
        lanes = np.repeat(np.arange(road.n_lanes), n_slots)
        s_all = np.tile(slot_s, road.n_lanes)
        ego_lanes = road.lane_index(np.array([ego.d - 0.5 * ego.width, ego.d + 0.5 * ego.width]))
        blocked = np.isin(lanes, ego_lanes) & (np.abs(s_all - ego.s) < float(cfg["ego_clearance"]))
        free = np.flatnonzero(~blocked & (s_all > 0.0) & (s_all < road.length))
        kind = self._draw_kind(n)
        order = rng.permutation(free)
        truck_lanes = np.isin(lanes[order], np.asarray(cfg["truck_lanes"], dtype=np.int64))
        n_truck = int((kind == TRUCK).sum())
        truck_slots = order[truck_lanes][:n_truck]
        other_slots = np.setdiff1d(order, truck_slots, assume_unique=True)
        other_slots = order[np.isin(order, other_slots)][: n - truck_slots.shape[0]]
        if truck_slots.shape[0] < n_truck or other_slots.shape[0] < n - n_truck:
            raise ValueError(
                f"traffic.vehicles_count = {n} does not fit in the window ({free.shape[0]} free slots of {spacing:.0f} m): "
                "lower it or enlarge traffic.window_behind / window_ahead"
            )
        slots = np.empty(n, dtype=np.int64)
        slots[kind == TRUCK] = truck_slots
        slots[kind != TRUCK] = other_slots
        lane = lanes[slots]
        s = s_all[slots] + (rng.random(n) - 0.5) * (spacing - float(cfg["spawn_gap"]))
        length, width, v_pref = self._draw(kind, lane)
        self.s, self.d, self.lane = s, road.lane_center(lane).astype(np.float64), lane.astype(np.int64)
        self.length, self.width, self.kind, self.v_pref = length, width, kind, v_pref
        self.speed = np.minimum(v_pref, road.speed_upper[lane])
        self.target = self.lane.copy()
        self.lane_from = self.lane.copy()
        self.changing = np.zeros(n, dtype=bool)
        self.d_from = self.d.copy()
        self.lc_time = np.zeros(n)
        self.lc_duration = np.ones(n)
        self.d_dot = np.zeros(n)
        self.ids = np.arange(n, dtype=np.int64)
        self._next_id = n
        self.n = n
        self.time = 0.0
        self._step_count = 0
        self._decision_steps = 1
        self._decision_phase = int(rng.integers(0, 1 << 30))
        # Start near the IDM equilibrium: no vehicle faster than its gap allows.
        keys, owner, key_lane, _ = self._sorted_keys(ego)
        lead = self._leader(keys, owner, key_lane, self.lane, self.s)
        has = lead >= 0
        s_ext, _, l_ext = self._ext(ego)
        gap = np.where(has, s_ext[lead] - self.s - 0.5 * (self.length + l_ext[lead]), np.inf)
        jam, tg = self._idm[3], self._idm[2]
        self.speed = np.clip(np.minimum(self.speed, (gap - jam) / tg), 0.0, None)
        return self.state()

    def set_vehicles(
        self, road: Road, s: np.ndarray, d: np.ndarray, speed: np.ndarray, v_pref: np.ndarray,
        length: np.ndarray | float = 5.0, width: np.ndarray | float = 2.0, kind: np.ndarray | int = 1,
        rng: np.random.Generator | None = None,
    ) -> TrafficState:
        """Replace the traffic by explicit vehicles (for tests and scripted scenarios); units m, m/s."""
        self.road = road
        self.rng = rng if rng is not None else np.random.default_rng(0)
        s = np.asarray(s, dtype=np.float64).copy()
        n = s.shape[0]
        b = lambda a, dt=np.float64: np.broadcast_to(np.asarray(a, dtype=dt), (n,)).copy()  # noqa: E731
        self.s, self.d, self.speed, self.v_pref = s, b(d), b(speed), b(v_pref)
        self.length, self.width, self.kind = b(length), b(width), b(kind, np.int64)
        self.lane = np.asarray(road.lane_index(self.d), dtype=np.int64).reshape(n)
        self.target, self.lane_from, self.d_from = self.lane.copy(), self.lane.copy(), self.d.copy()
        self.changing = np.zeros(n, dtype=bool)
        self.lc_time, self.lc_duration, self.d_dot = np.zeros(n), np.ones(n), np.zeros(n)
        self.ids = np.arange(n, dtype=np.int64)
        self._next_id, self.n, self.time, self._step_count = n, n, 0.0, 0
        self._decision_steps, self._decision_phase = 1, 0
        return self.state()

    # ------------------------------------------------------------------ neighbours
    def _ext(self, ego: EgoPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, speed, length of the traffic with the ego appended (index n)."""
        return (np.append(self.s, ego.s), np.append(self.speed, ego.speed), np.append(self.length, ego.length))

    def _sorted_keys(self, ego: EgoPose) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Sorted keys lane*BIG+s with their owner (vehicle index, n = ego) and lane."""
        road = self.road
        assert road is not None
        n = self.n
        ci = np.flatnonzero(self.changing)
        other = np.where(self.lane[ci] == self.target[ci], self.lane_from[ci], self.target[ci])
        ego_lanes = np.unique(road.lane_index(np.array([ego.d - 0.5 * ego.width, ego.d + 0.5 * ego.width])))
        owner = np.concatenate((np.arange(n), ci, np.full(ego_lanes.shape[0], n)))
        key_lane = np.concatenate((self.lane, other, ego_lanes))
        s_ext = np.append(self.s, ego.s)
        keys = key_lane * _BIG + s_ext[owner]
        order = np.argsort(keys, kind="stable")
        return keys[order], owner[order], key_lane[order], n

    @staticmethod
    def _leader(keys: np.ndarray, owner: np.ndarray, key_lane: np.ndarray, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Owner index of the first entry strictly ahead of (lane, s), or -1."""
        pos = np.searchsorted(keys, lane * _BIG + s, side="right")
        ok = pos < keys.shape[0]
        pos_c = np.minimum(pos, keys.shape[0] - 1)
        ok &= key_lane[pos_c] == lane
        return np.where(ok, owner[pos_c], -1)

    @staticmethod
    def _follower(keys: np.ndarray, owner: np.ndarray, key_lane: np.ndarray, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Owner index of the last entry strictly behind (lane, s), or -1."""
        pos = np.searchsorted(keys, lane * _BIG + s, side="left") - 1
        ok = pos >= 0
        pos_c = np.maximum(pos, 0)
        ok &= key_lane[pos_c] == lane
        return np.where(ok, owner[pos_c], -1)

    def _acc(
        self, idx: np.ndarray, lead: np.ndarray, s_ext: np.ndarray, v_ext: np.ndarray, l_ext: np.ndarray,
        v0_ext: np.ndarray, s_self: np.ndarray | None = None,
    ) -> np.ndarray:
        """IDM acceleration of entities ``idx`` (into the ego-extended arrays) behind ``lead`` (-1 = none)."""
        has = lead >= 0
        lc = np.where(has, lead, 0)
        s_i = s_ext[idx] if s_self is None else s_self
        gap = np.where(has, s_ext[lc] - s_i, np.inf)
        return idm_acceleration(v_ext[idx], v0_ext[idx], gap, v_ext[lc], 0.5 * (l_ext[idx] + l_ext[lc]), *self._idm)

    # ------------------------------------------------------------------ step
    def step(self, ego: EgoPose, dt: float) -> TrafficState:
        """Advance all vehicles by ``dt`` s (IDM, MOBIL decisions, lane-change motion, recycling)."""
        road = self.road
        assert road is not None and self.rng is not None
        n = self.n
        if n == 0:
            self.time += dt
            return self.state()
        keys, owner, key_lane, _ = self._sorted_keys(ego)
        s_ext, v_ext, l_ext = self._ext(ego)
        v0 = np.minimum(self.v_pref, road.speed_upper[self.lane])
        v0_ext = np.append(v0, max(ego.speed, 1.0))
        idx = np.arange(n)
        lead = self._leader(keys, owner, key_lane, self.lane, self.s)
        acc = self._acc(idx, lead, s_ext, v_ext, l_ext, v0_ext)
        if self.changing.any():
            ci = np.flatnonzero(self.changing)
            other = np.where(self.lane[ci] == self.target[ci], self.lane_from[ci], self.target[ci])
            lead_t = self._leader(keys, owner, key_lane, other, self.s[ci])
            acc[ci] = np.minimum(acc[ci], self._acc(ci, lead_t, s_ext, v_ext, l_ext, v0_ext))
        acc = np.minimum(np.maximum(acc, -self._acc_limit), self._acc_limit)

        mob = self.config["mobil"]
        period = max(round(float(mob["decision_period"]) / dt), 1)
        if mob["enabled"] and (self._step_count + self._decision_phase) % period == 0:
            self._mobil(keys, owner, key_lane, s_ext, v_ext, l_ext, v0_ext, acc, lead, mob)

        # Lateral motion of ongoing lane changes (quintic profile), then longitudinal integration.
        if self.changing.any():
            ai = np.flatnonzero(self.changing)
            self.lc_time[ai] += dt
            tau = np.minimum(self.lc_time[ai] / self.lc_duration[ai], 1.0)
            delta = road.lane_center(self.target[ai]) - self.d_from[ai]
            self.d[ai] = self.d_from[ai] + delta * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
            self.d_dot[ai] = delta / self.lc_duration[ai] * 30.0 * tau**2 * (1.0 - tau) ** 2
            self.lane[ai] = road.lane_index(self.d[ai])
            done = ai[tau >= 1.0]
            self.changing[done] = False
            self.lane[done] = self.target[done]
            self.d_dot[done] = 0.0
        kappa = road.curvature_at(self.s)
        self.s = self.s + self.speed * dt / (1.0 - kappa * self.d)
        self.speed = np.maximum(self.speed + acc * dt, 0.0)
        self.time += dt
        self._step_count += 1
        self._recycle(ego)
        return self.state()

    def _mobil(
        self, keys: np.ndarray, owner: np.ndarray, key_lane: np.ndarray, s_ext: np.ndarray, v_ext: np.ndarray,
        l_ext: np.ndarray, v0_ext: np.ndarray, acc_old: np.ndarray, lead_old: np.ndarray, mob: Mapping[str, Any],
    ) -> None:
        """MOBIL lane-change decisions for every vehicle that is not changing lanes (vectorised over both sides)."""
        road = self.road
        assert road is not None and self.rng is not None
        n = self.n
        cand = np.flatnonzero(~self.changing & (self.speed > 1.0))
        if cand.size == 0:
            return
        allowed = self._allowed(self.kind[cand], self.v_pref[cand])
        foll_old = self._follower(keys, owner, key_lane, self.lane[cand], self.s[cand])
        best_gain = np.full(cand.size, -np.inf)
        best_lane = self.lane[cand].copy()
        p = float(mob["politeness"])
        for side, bias in ((-1, float(mob["keep_right_bias"])), (1, 0.0)):  # 2 sides, vectorised over vehicles
            tl = self.lane[cand] + side
            valid = (tl >= 0) & (tl < road.n_lanes)
            tl_c = np.clip(tl, 0, road.n_lanes - 1)
            valid &= allowed[np.arange(cand.size), tl_c]
            if not valid.any():
                continue
            nl = self._leader(keys, owner, key_lane, tl_c, self.s[cand])
            nf = self._follower(keys, owner, key_lane, tl_c, self.s[cand])
            # Physical gaps must be positive (bumper to bumper).
            gap_l = np.where(nl >= 0, s_ext[np.maximum(nl, 0)] - self.s[cand]
                             - 0.5 * (l_ext[np.maximum(nl, 0)] + self.length[cand]), np.inf)
            gap_f = np.where(nf >= 0, self.s[cand] - s_ext[np.maximum(nf, 0)]
                             - 0.5 * (l_ext[np.maximum(nf, 0)] + self.length[cand]), np.inf)
            valid &= (gap_l > 0) & (gap_f > 0)
            # New follower: behind me after the change vs behind its current leader.
            nf_c = np.maximum(nf, 0)
            a_nf_new = np.where(nf >= 0, self._acc(nf_c, cand, s_ext, v_ext, l_ext, v0_ext), 0.0)
            a_nf_old = np.where(nf >= 0, self._acc(nf_c, nl, s_ext, v_ext, l_ext, v0_ext), 0.0)
            valid &= ~((nf >= 0) & (nf < n) & (a_nf_new < -float(mob["max_braking_imposed"])))
            valid &= ~((nf == n) & (a_nf_new < -float(mob["max_braking_imposed"])))  # the ego is protected too
            v0_t = np.minimum(self.v_pref[cand], road.speed_upper[tl_c])
            v0_tmp = v0_ext.copy()
            v0_tmp[cand] = v0_t
            a_self_new = self._acc(cand, nl, s_ext, v_ext, l_ext, v0_tmp)
            fo_c = np.maximum(foll_old, 0)
            a_of_old = np.where(foll_old >= 0, self._acc(fo_c, cand, s_ext, v_ext, l_ext, v0_ext), 0.0)
            a_of_new = np.where(foll_old >= 0, self._acc(fo_c, lead_old[cand], s_ext, v_ext, l_ext, v0_ext), 0.0)
            gain = a_self_new - acc_old[cand] + p * (a_nf_new - a_nf_old + a_of_new - a_of_old) + bias
            better = valid & (gain > float(mob["min_acc_gain"])) & (gain > best_gain)
            best_gain = np.where(better, gain, best_gain)
            best_lane = np.where(better, tl_c, best_lane)
        go = cand[best_lane != self.lane[cand]]
        if go.size:
            self.target[go] = best_lane[best_lane != self.lane[cand]]
            self.lane_from[go] = self.lane[go]
            self.changing[go] = True
            self.d_from[go] = self.d[go]
            self.lc_time[go] = 0.0
            lo, hi = self.config["lane_change_duration"]
            self.lc_duration[go] = float(lo) + self.rng.random(go.size) * (float(hi) - float(lo))

    def _recycle(self, ego: EgoPose) -> None:
        """Move vehicles that left the window to its other end (if the landing spot is free)."""
        cfg = self.config
        road, rng = self.road, self.rng
        assert road is not None and rng is not None
        behind, ahead = float(cfg["window_behind"]), float(cfg["window_ahead"])
        rel = self.s - ego.s
        out_back = rel < -behind
        out_front = rel > ahead
        out = np.flatnonzero(out_back | out_front)
        if out.size == 0:
            return
        k = out.size
        kind = self._draw_kind(k)
        v_pref_probe = road.speed_upper.max() * np.ones(k)
        allowed = self._allowed(kind, v_pref_probe)
        # Random allowed lane: argmax of random keys over allowed lanes.
        lane = np.argmax(np.where(allowed, rng.random((k, road.n_lanes)), -1.0), axis=1)
        s_new = np.where(out_back[out], ego.s + ahead - rng.random(k) * 30.0, ego.s - behind + rng.random(k) * 30.0)
        length, width, v_pref = self._draw(kind, lane)
        # Free-space check against the current traffic (excluding the vehicles being recycled) and the ego.
        keep = np.ones(self.n, dtype=bool)
        keep[out] = False
        others = np.flatnonzero(keep)
        s_o = np.append(self.s[others], ego.s)
        l_o = np.append(self.length[others], ego.length)
        lanes_o = np.append(self.lane[others], road.lane_index(ego.d))
        tg_o = np.append(np.where(self.changing[others], self.target[others], self.lane[others]), road.lane_index(ego.d))
        v_o = np.append(self.speed[others], ego.speed)
        same = (lanes_o[None, :] == lane[:, None]) | (tg_o[None, :] == lane[:, None])  # (k, m): k is tiny
        bumper = np.abs(s_o[None, :] - s_new[:, None]) - 0.5 * (l_o[None, :] + length[:, None])
        ok = ~np.any(same & (bumper < float(cfg["spawn_gap"])), axis=1)
        # Two recycled vehicles landing in the same lane at the same end: keep the first.
        key = lane * 2 + out_back[out]
        _, first = np.unique(key, return_index=True)
        uniq = np.zeros(k, dtype=bool)
        uniq[first] = True
        ok &= uniq
        if not ok.any():
            return
        sel = out[ok]
        lane, s_new, kind = lane[ok], s_new[ok], kind[ok]
        length, width, v_pref = length[ok], width[ok], v_pref[ok]
        # Speed: the preferred one, but not faster than a leader within 100 m of a front spawn.
        dist = s_o[None, :] - s_new[:, None]
        near_lead = same[ok] & (dist > 0) & (dist < 100.0)
        v_lead = np.where(near_lead, v_o[None, :], np.inf).min(axis=1)
        speed = np.minimum(np.minimum(v_pref, road.speed_upper[lane]), v_lead)
        self.s[sel], self.d[sel], self.lane[sel], self.target[sel] = s_new, road.lane_center(lane), lane, lane
        self.lane_from[sel], self.changing[sel] = lane, False
        self.d_from[sel], self.lc_time[sel], self.d_dot[sel] = self.d[sel], 0.0, 0.0
        self.kind[sel], self.length[sel], self.width[sel] = kind, length, width
        self.v_pref[sel], self.speed[sel] = v_pref, speed
        self.ids[sel] = self._next_id + np.arange(sel.size)
        self._next_id += int(sel.size)

    # ------------------------------------------------------------------ output
    def state(self) -> TrafficState:
        """The current traffic as a :class:`TrafficState` (world centres, headings, and Frenet s/d)."""
        road = self.road
        assert road is not None
        if self.n == 0:
            return TrafficState.empty()
        x, y, th = road.to_world(self.s, self.d)
        heading = th + np.arctan2(self.d_dot, np.maximum(self.speed, 0.1))
        return TrafficState(
            x=x, y=y, heading=heading, speed=self.speed.copy(), length=self.length, width=self.width,
            ids=self.ids.copy(), kind=self.kind.copy(), s=self.s.copy(), d=self.d.copy(),
        )
