"""Vectorised numpy IDM + MOBIL traffic in a window around the ego, with recycling.

Vehicles live in Frenet coordinates of the task's :class:`~edsac_envs.core.road.Road` (s along the centre line, d
positive to the left) as flat numpy arrays; one step costs O(n log n) (a single sort) whatever the road length.

* **Neighbours**: each vehicle occupies the lane of its centre and, while changing lanes, its target lane; the ego
  occupies the lanes its body overlaps. One sort of the keys ``lane * 1e6 + s`` answers every leader/follower query
  with ``searchsorted``.
* **IDM** (Treiber et al. 2000) in highway-env's form, generalised to mixed lengths
  (:func:`~edsac_envs.traffic.idm.idm_acceleration`, the formula in ``edsac_envs.traffic.idm``):
  v0 = min(preferred speed, the lane's upper limit); the result is clipped to +-``acc_limit``. While changing lanes the
  minimum of the accelerations behind the leaders of both lanes is used (as highway-env).
* **MOBIL** (Kesting et al. 2007) every ``decision_period`` s for all vehicles at once: change to the adjacent lane
  with the larger incentive a_new - a_old + p (follower gains) - threshold > 0
  (:func:`~edsac_envs.traffic.idm.mobil_incentive`), when the new follower's braking stays below
  ``max_braking_imposed`` (:func:`~edsac_envs.traffic.idm.mobil_safe`) and both physical gaps are positive. Moving
  right gets a ``keep_right_bias`` (m/s^2) bonus. A lane is allowed only if the vehicle's preferred speed reaches the
  lane's lower limit and, for trucks, if it is one of ``truck_lanes``.
* **Lane changes** are executed as a smooth quintic lateral motion (zero lateral speed and acceleration at both ends)
  over a duration drawn from ``lane_change_duration`` (s), so D_lat and side gaps are continuous. Heading = road
  heading + atan(d_dot / v).
* **Window and recycling**: ``vehicles_count`` vehicles (or ``vehicles_density`` veh/km/lane) are placed in
  [s_ego - window_behind, s_ego + window_ahead] (the shared initial draw,
  :func:`~edsac_envs.traffic.population.draw_initial_vehicles`); a vehicle that falls behind the window is moved to
  its front end, one that runs ahead of it to its back end (new id, new type, size and preferred speed), when the
  landing spot has at least ``spawn_gap`` m of free space to both neighbours in a random allowed lane; otherwise it
  retries next step.

Config: the ``traffic`` section is the backend-agnostic keys of
:func:`~edsac_envs.traffic.population.shared_traffic_config` plus this backend's ``idm`` and ``mobil`` sections
(:func:`default_backend_config`); :func:`default_traffic_config` is the whole section.

The backend is also a :class:`~edsac_envs.traffic.placement.TrafficPlacer` (:meth:`IDMMobilTraffic.place`): the
gymnasium envs give it to the SUMO backend, which inserts the warmed-up traffic it returns.

All randomness comes from the generator given to :meth:`IDMMobilTraffic.reset`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from edsac_envs.config import extend_config
from edsac_envs.core.road import Road
from edsac_envs.core.traffic_interface import EgoPose, TrafficBackend, TrafficState

from .idm import IDMParameters, default_idm_config, default_mobil_config, idm_acceleration, mobil_incentive, mobil_safe
from .placement import Placement, fit_ego
from .population import TRUCK, Population, draw_initial_vehicles, shared_traffic_config, vehicle_count

__all__ = ["IDMMobilTraffic", "default_backend_config", "default_traffic_config", "idm_acceleration"]

WARMUP_DT = 0.1
"""Step of the traffic warm-up before an episode (s)."""
_BIG = 1.0e6  # lane stride of the sort keys (m), > any road length
_NOBODY = (np.inf, 0.0, 0.0, 1.0)
"""Sentinel column (s, speed, length, v0) of the extended arrays, indexed by -1 = "no leader": at s = +inf the IDM gap
is infinite and the interaction term exactly 0, so lookups need no masking."""


def default_backend_config() -> dict[str, Any]:
    """The keys this backend adds to the ``traffic`` section: ``idm`` and ``mobil`` (units in their comments)."""
    return {"idm": default_idm_config(), "mobil": default_mobil_config()}


def default_traffic_config() -> dict[str, Any]:
    """The whole ``traffic`` section of this backend: the shared keys plus :func:`default_backend_config`."""
    return extend_config(shared_traffic_config(), default_backend_config())


class IDMMobilTraffic(TrafficBackend):
    """The numpy IDM + MOBIL backend.

    :param config: the ``traffic`` section (see :func:`default_traffic_config`); validated by the env
    """

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        cfg = default_traffic_config()
        if config:
            cfg.update(config)
        self.config = cfg
        self._idm = IDMParameters.from_config(cfg["idm"])
        self._acc_limit = float(cfg["idm"]["acc_limit"])
        self.population = Population(cfg)
        self.road: Road | None = None
        self.rng: np.random.Generator | None = None
        self.n = 0
        self.time = 0.0
        self._step_count = 0
        self._ghost = False
        self.ego_start: tuple[float, float] | None = None
        """``(s, speed)`` (m, m/s) at which :meth:`reset` fitted the ego in; ``None`` before a reset."""

    # ------------------------------------------------------------------ setup
    def _set_road(self, road: Road) -> None:
        """Per-episode constants: the lanes trucks may use, the window bounds (m).

        :param road: the episode's road
        """
        self._truck_ok = self.population.truck_lane_mask(road.n_lanes)
        self._window = (float(self.config["window_behind"]), float(self.config["window_ahead"]))

    def vehicle_count(self, road: Road) -> int:
        """Number of simulated vehicles for ``road`` (see :func:`~edsac_envs.traffic.population.vehicle_count`).

        :param road: the road (its lane count)
        """
        return vehicle_count(self.config, road.n_lanes)

    def _allowed(self, kind: np.ndarray, v_pref: np.ndarray) -> np.ndarray:
        """(n, n_lanes) bool: lanes each vehicle may use (truck lanes; preferred speed >= the lane's lower limit).

        :param kind: type indices (n,)
        :param v_pref: preferred speeds (n,) (m/s)
        """
        road = self.road
        assert road is not None
        ok = v_pref[:, None] >= road.speed_lower[None, :] - 1e-9
        return ok & np.where((kind == TRUCK)[:, None], self._truck_ok[None, :], True)

    def _draw(self, kind: np.ndarray, lane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length, width and preferred speed (m, m, m/s) of new vehicles (see :class:`Population`).

        :param kind: type indices (k,)
        :param lane: lane indices (k,)
        """
        assert self.rng is not None and self.road is not None
        return self.population.draw(self.rng, kind, lane, self.road.speed_lower, self.road.speed_upper)

    def _draw_kind(self, k: int) -> np.ndarray:
        """Vehicle types of ``k`` new vehicles, drawn from ``vehicle_mix``.

        :param k: number of vehicles
        """
        assert self.rng is not None
        return self.population.draw_kind(self.rng, k)

    def reset(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> TrafficState:
        """Start an episode: populate the window, warm the traffic up, fit the ego into its lane.

        1. ``vehicles_count`` vehicles (or ``vehicles_density`` veh/km/lane) on a jittered slot grid in
           ``[s_ego - window_behind, s_ego + window_ahead]``
           (:func:`~edsac_envs.traffic.population.draw_initial_vehicles`), each no faster than its gap allows
           (``(gap - s0) / T``);
        2. ``warmup_time`` s of IDM + MOBIL in steps of :data:`WARMUP_DT` around a *ghost* ego that occupies no lane
           and moves with the traffic's mean speed, so the episode starts from settled traffic, not from the grid;
        3. the ego is fitted into its lane next to the ghost's final position with the traffic's safe-gap rule
           (:meth:`fit_ego`); :attr:`ego_start` holds the resulting ``(s, speed)`` for the env to place the ego.

        :param road: the episode's road
        :param ego: the requested ego pose (its lane ``d``, its wanted speed, its size; ``s`` is the window centre hint)
        :param rng: the env's generator; every draw of the traffic comes from it
        """
        self.road, self.rng = road, rng
        cfg = self.config
        self._set_road(road)
        s, lane, kind, length, width, v_pref = draw_initial_vehicles(self.population, cfg, road, ego.s, rng)
        n = int(s.shape[0])
        self.s, self.d, self.lane = s, np.asarray(road.lane_center(lane), dtype=np.float64), lane.astype(np.int64)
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
        self._index = np.arange(n, dtype=np.int64)
        self._next_id = n
        self.n = n
        self.time = 0.0
        self._step_count = 0
        self._decision_steps = 1
        self._decision_phase = int(rng.integers(0, 1 << 30))
        self._ghost = True  # the ego occupies no lane until it is fitted in
        try:
            # Start near the IDM equilibrium: no vehicle faster than its gap allows.
            ext = self._extended(ego, self.speed)
            *_, lead_u = self._neighbours(ego, ext, self.changing.nonzero()[0])
            lead = lead_u[:n]
            gap = ext[0, lead] - self.s - 0.5 * (self.length + ext[2, lead])  # +inf without leader (sentinel)
            jam, tg = self._idm.jam_distance, self._idm.time_gap
            self.speed = np.clip(np.minimum(self.speed, (gap - jam) / tg), 0.0, None)
            ghost = EgoPose(ego.x, ego.y, ego.heading, ego.speed, ego.length, ego.width, ego.s, ego.d)
            for _ in range(round(float(cfg["warmup_time"]) / WARMUP_DT)):
                if n:
                    ghost.s += float(self.speed.mean()) * WARMUP_DT
                self.step(ghost, WARMUP_DT)
        finally:
            self._ghost = False
        self.ego_start = self.fit_ego(int(road.lane_index(ego.d)), ghost.s, ego.speed, ego.length)
        self.time = 0.0
        self._step_count = 0
        return self.state()

    def _lane_occupants(self, lane: int) -> np.ndarray:
        """Indices of the vehicles in ``lane``: centred in it, or changing into or out of it.

        :param lane: lane index
        """
        occ = (self.lane == lane) | (self.changing & ((self.target == lane) | (self.lane_from == lane)))
        return occ.nonzero()[0]

    def fit_ego(
        self, lane: int, s_hint: float, v_wanted: float, ego_length: float, search: float = 100.0
    ) -> tuple[float, float]:
        """A safe start ``(s, speed)`` (m, m/s) for an ego of ``ego_length`` m in ``lane`` near ``s_hint``.

        The traffic's safe-gap rule, :func:`~edsac_envs.traffic.placement.fit_ego`, among the vehicles centred in
        ``lane`` or changing into or out of it; the vehicles it clears from a jammed lane are removed.

        :param lane: the ego's lane (0 = rightmost)
        :param s_hint: preferred centre arc length (m)
        :param v_wanted: the largest start speed wanted (m/s)
        :param ego_length: the ego's body length (m)
        :param search: half width of the searched stretch of road (m)
        """
        occ = self._lane_occupants(lane)
        s, v, cleared = fit_ego(
            self.s[occ], self.speed[occ], self.length[occ], s_hint, v_wanted, ego_length, self._idm, search
        )
        self._remove(occ[cleared])
        return s, v

    def placement(self) -> Placement:
        """The current vehicles and the ego's fitted start as a :class:`~edsac_envs.traffic.placement.Placement` (copies)."""
        return Placement(
            self.s.copy(),
            self.lane.copy(),
            self.kind.copy(),
            self.length.copy(),
            self.width.copy(),
            self.v_pref.copy(),
            self.ego_start,
        )

    def place(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> Placement:
        """:meth:`reset` (slot grid, warm-up, ego fit), then the resulting :meth:`placement` (the TrafficPlacer protocol).

        :param road: the episode's road
        :param ego: the requested ego pose
        :param rng: the episode's generator
        """
        self.reset(road, ego, rng)
        return self.placement()

    def _remove(self, idx: np.ndarray) -> None:
        """Delete vehicles ``idx`` from the simulation (arrays compacted).

        :param idx: vehicle indices
        """
        if idx.size == 0:
            return
        keep = np.ones(self.n, dtype=bool)
        keep[idx] = False
        for name in (
            "s",
            "d",
            "lane",
            "length",
            "width",
            "kind",
            "v_pref",
            "speed",
            "target",
            "lane_from",
            "changing",
            "d_from",
            "lc_time",
            "lc_duration",
            "d_dot",
            "ids",
        ):
            setattr(self, name, getattr(self, name)[keep])
        self.n = int(keep.sum())
        self._index = np.arange(self.n, dtype=np.int64)

    def set_vehicles(
        self,
        road: Road,
        s: np.ndarray,
        d: np.ndarray,
        speed: np.ndarray,
        v_pref: np.ndarray,
        length: np.ndarray | float = 5.0,
        width: np.ndarray | float = 2.0,
        kind: np.ndarray | int = 1,
        rng: np.random.Generator | None = None,
    ) -> TrafficState:
        """Replace the traffic by explicit vehicles (for tests and scripted scenarios); units m, m/s.

        :param road: the road
        :param s: arc lengths (m)
        :param d: lateral offsets (m)
        :param speed: speeds (m/s)
        :param v_pref: preferred speeds (m/s)
        :param length: body lengths (m)
        :param width: body widths (m)
        :param kind: type indices
        :param rng: generator of later draws; ``None`` = ``default_rng(0)``
        """
        self.road = road
        self._set_road(road)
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
        self._index = np.arange(n, dtype=np.int64)
        self._next_id, self.n, self.time, self._step_count = n, n, 0.0, 0
        self._decision_steps, self._decision_phase = 1, 0
        self._ghost, self.ego_start = False, None
        return self.state()

    # ------------------------------------------------------------------ neighbours
    def _extended(self, ego: EgoPose, v0: np.ndarray) -> np.ndarray:
        """Rows s, speed, length, v0 (4, n + 2) of the vehicles, the ego (column n) and the sentinel (column n + 1 = -1).

        ``v0`` is the vehicles' desired speed; the ego's is its own speed (>= 1 m/s), the sentinel's see ``_NOBODY``.

        :param ego: the ego's pose
        :param v0: the vehicles' desired speeds (n,) (m/s)
        """
        n = self.n
        ext = np.empty((4, n + 2))
        ext[0, :n], ext[1, :n], ext[2, :n], ext[3, :n] = self.s, self.speed, self.length, v0
        ext[:, n] = (ego.s, ego.speed, ego.length, max(ego.speed, 1.0))
        ext[:, n + 1] = _NOBODY
        return ext

    def _ego_lanes(self, ego: EgoPose) -> list[int]:
        """Lanes the ego's body overlaps (scalar math: one vehicle).

        :param ego: the ego's pose
        """
        if self._ghost:
            return []
        road = self.road
        assert road is not None
        lo = int(road.lane_index(ego.d - 0.5 * ego.width))
        hi = int(road.lane_index(ego.d + 0.5 * ego.width))
        return [lo] if lo == hi else [lo, hi]

    def _neighbours(
        self, ego: EgoPose, ext: np.ndarray, ci: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lane-occupancy entries sorted by lane*BIG+s and the leader of every entry.

        Entries, unsorted order: every vehicle in its centre lane (n), the lane-changing vehicles ``ci`` in their other
        lane, the ego in each lane it overlaps, and a terminal sentinel (key +inf, lane -1, owner -1) so searches never
        run off the end. The leader of an entry (first entry strictly ahead in its lane) is what ``_leader`` returns for
        the entry's own (lane, s), for all entries with one ``searchsorted``.

        :param ego: the ego's pose (its lanes)
        :param ext: the extended arrays of :meth:`_extended`
        :param ci: indices of the lane-changing vehicles
        :return: sorted keys, their owners (vehicle index, n = ego, -1 = sentinel) and lanes; then in *unsorted* order
            the owners and the leader owner of each entry (-1 = none): ``[:n]`` are the vehicles in their own lanes,
            ``[n:n + ci.size]`` ``ci`` in their target/origin lanes
        """
        n = self.n
        other = np.where(self.lane[ci] == self.target[ci], self.lane_from[ci], self.target[ci])
        ego_lanes = self._ego_lanes(ego)
        owner_u = np.concatenate((self._index, ci, np.full(len(ego_lanes) + 1, n, dtype=np.int64)))
        owner_u[-1] = -1
        lane_u = np.concatenate((self.lane, other, np.array([*ego_lanes, -1], dtype=np.int64)))
        keys_u = lane_u * _BIG + ext[0, owner_u]
        order = keys_u.argsort(kind="stable")
        keys, owner, key_lane = keys_u[order], owner_u[order], lane_u[order]
        pos = np.minimum(np.searchsorted(keys, keys, side="right"), keys.shape[0] - 1)
        lead_u = np.empty_like(owner)
        lead_u[order] = np.where(key_lane[pos] == key_lane, owner[pos], -1)
        return keys, owner, key_lane, owner_u, lead_u

    @staticmethod
    def _leader(keys: np.ndarray, owner: np.ndarray, key_lane: np.ndarray, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Owner index of the first entry strictly ahead of (lane, s), or -1 (keys end with the +inf sentinel).

        :param keys: sorted keys ``lane * 1e6 + s``
        :param owner: their owners
        :param key_lane: their lanes
        :param lane: queried lanes
        :param s: queried arc lengths (m)
        """
        pos = np.searchsorted(keys, lane * _BIG + s, side="right")
        return np.where(key_lane[pos] == lane, owner[pos], -1)

    @staticmethod
    def _follower(keys: np.ndarray, owner: np.ndarray, key_lane: np.ndarray, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Owner index of the last entry strictly behind (lane, s), or -1.

        :param keys: sorted keys ``lane * 1e6 + s``
        :param owner: their owners
        :param key_lane: their lanes
        :param lane: queried lanes
        :param s: queried arc lengths (m)
        """
        pos = np.searchsorted(keys, lane * _BIG + s, side="left") - 1
        return np.where(key_lane[pos] == lane, owner[pos], -1)  # pos = -1 reads the sentinel (lane -1): no follower

    def _acc(self, ext: np.ndarray, me: np.ndarray, lead: np.ndarray, v0: np.ndarray | None = None) -> np.ndarray:
        """IDM acceleration of entities ``me`` (columns of ``ext``) behind ``lead`` (-1 = none: the sentinel's infinite gap).

        One call serves all pairs of a step (own and target lanes, MOBIL's hypotheses): numpy's per-call cost, not the
        arithmetic, dominates at these sizes. ``v0`` overrides the desired speeds of ``me``.

        :param ext: the extended arrays (s, speed, length, v0) of :meth:`_extended`
        :param me: columns of the followers
        :param lead: columns of their leaders (-1: none)
        :param v0: desired speeds of ``me`` (m/s); ``None`` = theirs
        """
        s, v, length, v0_ext = ext
        return idm_acceleration(
            v[me], v0_ext[me] if v0 is None else v0, s[lead] - s[me], v[lead], 0.5 * (length[me] + length[lead]), *self._idm
        )

    # ------------------------------------------------------------------ step
    def step(self, ego: EgoPose, dt: float) -> TrafficState:
        """Advance all vehicles by ``dt`` s (IDM, MOBIL decisions, lane-change motion, recycling).

        :param ego: the ego's new pose
        :param dt: time step (s)
        """
        road = self.road
        assert road is not None and self.rng is not None
        n = self.n
        if n == 0:
            self.time += dt
            return self.state()
        ext = self._extended(ego, np.minimum(self.v_pref, road.speed_upper[self.lane]))
        ci = self.changing.nonzero()[0]
        keys, owner, key_lane, owner_u, lead_u = self._neighbours(ego, ext, ci)
        m = n + ci.size
        # IDM behind the own-lane leader and, while changing lanes, the minimum with the other lane's (as highway-env).
        acc_all = self._acc(ext, owner_u[:m], lead_u[:m])
        acc = acc_all[:n]
        if ci.size:
            acc[ci] = np.minimum(acc[ci], acc_all[n:])
        acc = np.minimum(np.maximum(acc, -self._acc_limit), self._acc_limit)
        lead = lead_u[:n]

        mob = self.config["mobil"]
        period = max(round(float(mob["decision_period"]) / dt), 1)
        if mob["enabled"] and (self._step_count + self._decision_phase) % period == 0:
            self._mobil(keys, owner, key_lane, ext, acc, lead, mob)

        # Lateral motion of ongoing lane changes (quintic profile), then longitudinal integration.
        ai = self.changing.nonzero()[0]
        if ai.size:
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
        self,
        keys: np.ndarray,
        owner: np.ndarray,
        key_lane: np.ndarray,
        ext: np.ndarray,
        acc_old: np.ndarray,
        lead_old: np.ndarray,
        mob: Mapping[str, Any],
    ) -> None:
        """MOBIL lane-change decisions for every vehicle that is not changing lanes (vectorised over both sides).

        Rows ``[0, k)`` of the side arrays are the moves to the right (lane - 1), rows ``[k, 2k)`` to the left; the right
        move wins ties (it is tested first, the left one must be strictly better). All IDM hypotheses go through one
        :meth:`_acc` call.

        :param keys: sorted occupancy keys (see :meth:`_neighbours`)
        :param owner: their owners
        :param key_lane: their lanes
        :param ext: the extended arrays
        :param acc_old: the vehicles' current accelerations (m/s^2)
        :param lead_old: their current leaders (columns of ``ext``)
        :param mob: the ``traffic.mobil`` section
        """
        road = self.road
        assert road is not None and self.rng is not None
        cand = (~self.changing & (self.speed > 1.0)).nonzero()[0]
        k = cand.size
        if k == 0:
            return
        s_ext, l_ext = ext[0], ext[2]
        lane_c, s_c, len_c = self.lane[cand], self.s[cand], self.length[cand]
        allowed = self._allowed(self.kind[cand], self.v_pref[cand])
        foll_old = self._follower(keys, owner, key_lane, lane_c, s_c)
        tl = np.concatenate((lane_c - 1, lane_c + 1))
        tl_c = np.minimum(np.maximum(tl, 0), road.n_lanes - 1)
        rows = np.concatenate((np.arange(k), np.arange(k)))
        cand2, s2, len2 = cand[rows], s_c[rows], len_c[rows]
        valid = (tl >= 0) & (tl < road.n_lanes) & allowed[rows, tl_c]
        nl = self._leader(keys, owner, key_lane, tl_c, s2)
        nf = self._follower(keys, owner, key_lane, tl_c, s2)
        # Physical gaps must be positive (bumper to bumper); no leader: the sentinel at +inf.
        gap_l = s_ext[nl] - s2 - 0.5 * (l_ext[nl] + len2)
        gap_f = np.where(nf >= 0, s2 - s_ext[nf] - 0.5 * (l_ext[nf] + len2), np.inf)
        valid &= (gap_l > 0) & (gap_f > 0)
        # Hypotheses, one IDM call: new follower behind me / behind its leader (2k each), me behind the new leader with
        # the target lane's v0 (2k), old follower behind me / behind my old leader (k each, the same for both sides).
        has_nf, has_fo = nf >= 0, foll_old >= 0
        nf_c, fo_c = np.maximum(nf, 0), np.maximum(foll_old, 0)
        me = np.concatenate((nf_c, nf_c, cand2, fo_c, fo_c))
        lead = np.concatenate((cand2, nl, nl, cand, lead_old[cand]))
        v0 = ext[3, me]
        v0[4 * k : 6 * k] = np.minimum(self.v_pref[cand2], road.speed_upper[tl_c])
        a = self._acc(ext, me, lead, v0)
        a_nf_new = np.where(has_nf, a[: 2 * k], 0.0)
        a_nf_old = np.where(has_nf, a[2 * k : 4 * k], 0.0)
        a_self_new = a[4 * k : 6 * k]
        a_of_old = np.where(has_fo, a[6 * k : 7 * k], 0.0)[rows]
        a_of_new = np.where(has_fo, a[7 * k :], 0.0)[rows]
        valid &= ~has_nf | mobil_safe(a_nf_new, float(mob["max_braking_imposed"]))  # the ego (nf = n) is protected too
        gain = mobil_incentive(a_self_new, acc_old[cand2], a_nf_new, a_nf_old, a_of_new, a_of_old, float(mob["politeness"]))
        gain[:k] += float(mob["keep_right_bias"])
        ok = valid & (gain > float(mob["min_acc_gain"]))
        right, left = ok[:k], ok[k:] & (gain[k:] > np.where(ok[:k], gain[:k], -np.inf))
        best_lane = np.where(left, tl_c[k:], np.where(right, tl_c[:k], lane_c))
        change = best_lane != lane_c
        go = cand[change]
        if go.size:
            self.target[go] = best_lane[change]
            self.lane_from[go] = self.lane[go]
            self.changing[go] = True
            self.d_from[go] = self.d[go]
            self.lc_time[go] = 0.0
            lo, hi = self.config["lane_change_duration"]
            self.lc_duration[go] = float(lo) + self.rng.random(go.size) * (float(hi) - float(lo))

    def _recycle(self, ego: EgoPose) -> None:
        """Move vehicles that left the window to its other end (if the landing spot is free).

        :param ego: the ego's pose (the window's centre)
        """
        cfg = self.config
        road, rng = self.road, self.rng
        assert road is not None and rng is not None
        behind, ahead = self._window
        # Cheap test first (most steps nobody left): all inside [s_ego - behind, s_ego + ahead] with a 1 um margin that
        # covers the rounding of the centred form; only otherwise the exact per-vehicle test below.
        if np.abs(self.s - (ego.s + 0.5 * (ahead - behind))).max() <= 0.5 * (ahead + behind) - 1e-6:
            return
        rel = self.s - ego.s
        out_back = rel < -behind
        out = (out_back | (rel > ahead)).nonzero()[0]
        if out.size == 0:
            return
        k = out.size
        kind = self._draw_kind(k)
        v_pref_probe = np.full(k, road.speed_upper.max())
        allowed = self._allowed(kind, v_pref_probe)
        # Random allowed lane: argmax of random keys over allowed lanes.
        lane = np.argmax(np.where(allowed, rng.random((k, road.n_lanes)), -1.0), axis=1)
        s_new = np.where(out_back[out], ego.s + ahead - rng.random(k) * 30.0, ego.s - behind + rng.random(k) * 30.0)
        length, width, v_pref = self._draw(kind, lane)
        # Free-space check against the current traffic (excluding the vehicles being recycled) and the ego (last column).
        ego_lane = int(road.lane_index(ego.d))
        keep = np.ones(self.n + 1, dtype=bool)
        keep[out] = False
        keep[self.n] = not self._ghost
        s_o = np.concatenate((self.s, [ego.s]))
        l_o = np.concatenate((self.length, [ego.length]))
        lanes_o = np.concatenate((self.lane, [ego_lane]))
        tg_o = np.concatenate((np.where(self.changing, self.target, self.lane), [ego_lane]))
        v_o = np.concatenate((self.speed, [ego.speed]))
        same = ((lanes_o[None, :] == lane[:, None]) | (tg_o[None, :] == lane[:, None])) & keep  # (k, n + 1): k is tiny
        bumper = np.abs(s_o[None, :] - s_new[:, None]) - 0.5 * (l_o[None, :] + length[:, None])
        ok = ~np.any(same & (bumper < float(cfg["spawn_gap"])), axis=1)
        # Two recycled vehicles landing in the same lane at the same end: keep the first.
        key = lane * 2 + out_back[out]
        ok &= (key[:, None] == key[None, :]).argmax(axis=1) == np.arange(k)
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
            x=x,
            y=y,
            heading=heading,
            speed=self.speed.copy(),
            length=self.length,
            width=self.width,
            ids=self.ids.copy(),
            kind=self.kind.copy(),
            s=self.s.copy(),
            d=self.d.copy(),
        )
