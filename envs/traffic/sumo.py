"""SUMO through libsumo as a :class:`~edsac_envs.traffic.base.TrafficBackend` (REFERENCE.md section 6).

Per episode (``reset``): the running simulation is reloaded (``libsumo.load`` with ``--seed`` drawn from the env's RNG,
no new process), ``n_vehicles`` vehicles are inserted front-most first with ``departSpeed="max"`` (so all enter in
the first step) at positions, lanes, types and speed factors drawn from the env's RNG in a window
``[s_ego - window_behind, s_ego + window_ahead]`` around the ego, and the ego is added.

Per step (``step``), two ego modes:

- ``"external"`` (the RL ego, the default): the task core integrates the dynamic bicycle model; its pose is pushed
  with ``moveToXY(keepRoute=2)`` (SUMO wants the front-bumper centre and a navigational angle), then
  ``simulationStep()``, then ``setPreviousSpeed`` (else followers read a wrong implied speed when the ego crosses a
  lane line; research/sumo.md section 2.1). SUMO never decides collisions or road departure for this ego: it misses
  lane-straddling egos (eclipse-sumo/sumo#7496). Its collision list is kept as a cross-check
  (:attr:`SumoTraffic.sumo_collision`).
- ``"sumo"`` (the rule-based baseline, see ``edsac_envs.sumo_driver``): SUMO drives the ego with Krauss + SL2015 and
  :meth:`SumoTraffic.ego_reading` returns its pose, speed and acceleration after each step.

Traffic comes from one context subscription around the ego (position, angle, speed; sizes cached per type), turned
into arrays without per-vehicle getters. Every ``recycle_every`` steps, vehicles that fell behind the window are
re-inserted ahead (and those that left it ahead, behind), with new ids, from the env's RNG; vehicles that reached
the road's end or could not be inserted are retried the same way. All of it reads one ``getAllSubscriptionResults``.

Faults: any libsumo exception, a teleport, or a lost ego raises :class:`SumoSimulationError`; the env turns it into
``info["failure"] = "simulator_error"`` and the next ``reset`` restarts SUMO (``SumoSession.restart``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import EgoPose, TrafficBackend, TrafficState
from .sumo_network import SLOW_CLASSES, SumoNetwork
from .sumo_session import SumoSession

__all__ = ["EgoReading", "SumoSimulationError", "SumoTraffic", "TrafficMix"]

# traci constants (traci.constants), inlined so this module imports without traci.
_CMD_GET_VEHICLE_VARIABLE = 0xA4
_VAR_SPEED, _VAR_POSITION, _VAR_ANGLE, _VAR_SPEED_LAT, _VAR_ACCELERATION, _VAR_TYPE = 0x40, 0x42, 0x43, 0x32, 0x72, 0x4F
EGO_ID = "ego"


class SumoSimulationError(RuntimeError):
    """SUMO failed during an episode (libsumo exception, teleport, lost ego); the episode must end."""


@dataclass(frozen=True)
class TrafficMix:
    """How traffic is drawn: type shares, speed-factor spread and the per-type lane restrictions.

    :param type_share: probability of each vehicle type (same order as the network's types), normalised here
    :param speed_factor_mean: mean of the driver's speed factor (desired speed = factor x lane limit)
    :param speed_factor_std: standard deviation of the speed factor
    :param speed_factor_bounds: clipping bounds of the speed factor
    :param max_lane: per type, the highest lane index it may use (trucks: right lanes only)
    """

    type_share: tuple[float, ...]
    speed_factor_mean: float = 1.0
    speed_factor_std: float = 0.08
    speed_factor_bounds: tuple[float, float] = (0.8, 1.15)
    max_lane: tuple[int, ...] = ()


@dataclass
class EgoReading:
    """The ego as SUMO simulates it (SUMO-driver mode).

    :param x: centre x (m)
    :param y: centre y (m)
    :param heading: world heading (rad)
    :param speed: longitudinal speed (m/s)
    :param lateral_speed: lateral speed (m/s, positive to the left)
    :param acceleration: longitudinal acceleration (m/s^2)
    """

    x: float
    y: float
    heading: float
    speed: float
    lateral_speed: float
    acceleration: float


def _nav_angle(heading: float) -> float:
    """World heading (rad, CCW from +x) -> SUMO navigational angle (deg, 0 = north, clockwise)."""
    return (90.0 - math.degrees(heading)) % 360.0


class SumoTraffic(TrafficBackend):
    """Traffic simulated by SUMO in a window around the ego (see the module docstring).

    :param session: the libsumo session (one per process)
    :param network: the built network, types and routes
    :param mix: how vehicles are drawn
    :param n_vehicles: vehicles kept in the window
    :param window_behind: window length behind the ego (m)
    :param window_ahead: window length ahead of the ego (m)
    :param step_length: SUMO step (s); must equal the env's dt
    :param context_radius: radius of the context subscription around the ego (m); cover the sensor ranges
    :param lateral_resolution: SL2015 sublane width (m); ``None`` = lane-granular SL2015 with continuous lane changes
        of ``lanechange_duration`` (2.7x faster, REFERENCE.md section 6)
    :param lanechange_duration: duration of a traffic lane change when ``lateral_resolution`` is ``None`` (s)
    :param recycle_every: steps between window checks
    :param slot_length: insertion slot per lane (m); vehicles are drawn into distinct slots so they never overlap
    :param ego_mode: ``"external"`` (bicycle ego pushed into SUMO) or ``"sumo"`` (SUMO drives the ego)
    :param extra_args: additional SUMO command-line options
    """

    VEHICLE_TYPES: list[str]

    def __init__(
        self,
        session: SumoSession,
        network: SumoNetwork,
        mix: TrafficMix,
        n_vehicles: int,
        window_behind: float = 1000.0,
        window_ahead: float = 1000.0,
        step_length: float = 0.1,
        context_radius: float = 130.0,
        lateral_resolution: float | None = None,
        lanechange_duration: float = 3.0,
        recycle_every: int = 10,
        slot_length: float = 25.0,
        ego_mode: str = "external",
        extra_args: Sequence[str] = (),
    ) -> None:
        if ego_mode not in ("external", "sumo"):
            raise ValueError(f"ego_mode must be 'external' or 'sumo', got {ego_mode!r}")
        n_types = len(network.type_ids)
        if len(mix.type_share) != n_types:
            raise ValueError(f"type_share needs {n_types} entries ({network.type_ids}), got {len(mix.type_share)}")
        self.session = session
        self.net = network
        self.mix = mix
        self.VEHICLE_TYPES = list(network.type_ids)
        self.n_vehicles = int(n_vehicles)
        self.window_behind = float(window_behind)
        self.window_ahead = float(window_ahead)
        self.step_length = float(step_length)
        self.context_radius = float(context_radius)
        self.recycle_every = int(recycle_every)
        self.slot_length = float(slot_length)
        self.ego_mode = ego_mode
        self._share = np.asarray(mix.type_share, dtype=np.float64) / np.sum(mix.type_share)
        self._max_lane = np.asarray(mix.max_lane if mix.max_lane else [99] * n_types, dtype=np.int64)
        self._lane_share: np.ndarray = np.zeros((0, n_types))  # (n_lanes, n_types), set at reset from the road
        args = ["-n", network.net_file, "-r", network.routes_file, "--step-length", f"{self.step_length}",
                "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
                "--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
                "--time-to-teleport", "-1", "--default.emergencydecel", "decel", "--begin", "0",
                "--xml-validation", "never"]
        if lateral_resolution is not None:
            args += ["--lateral-resolution", f"{float(lateral_resolution)}"]
        else:
            args += ["--lanechange.duration", f"{float(lanechange_duration)}"]
        self._base_args = args + list(extra_args)
        self._needs_restart = False
        self._road: Any = None
        self._rng: np.random.Generator | None = None
        self._steps = 0
        self._next_id = 0
        self._kind_of = np.zeros(0, dtype=np.int64)  # kind per integer vehicle id
        self._slow_lane: np.ndarray = np.zeros(0, dtype=np.int64)
        self._known: set[str] = set()
        self.sumo_collision = False
        self.ego_length = 4.8
        self.last_seed = -1

    # ------------------------------------------------------------------ lifecycle
    def sumo_args(self, seed: int) -> list[str]:
        """The SUMO options of an episode with SUMO random seed ``seed``."""
        return [*self._base_args, "--seed", str(int(seed))]

    def mark_broken(self) -> None:
        """Force a fresh SUMO at the next ``reset`` (after a fault)."""
        self._needs_restart = True

    def close(self) -> None:
        """End the simulation (idempotent)."""
        self.session.close()

    def reset(self, road: Any, ego: EgoPose, rng: np.random.Generator) -> TrafficState:
        """Reload SUMO with a seed from ``rng``, insert traffic around ``ego`` and return it after one SUMO step.

        :param road: the task core's road (``to_frenet``, ``lane_index``, ``length``, ``n_lanes``, ``speed_upper``)
        :param ego: the ego's initial pose
        :param rng: the env's generator (every draw of the episode comes from it or from SUMO's ``--seed``)
        :raises SumoSimulationError: if SUMO fails even after a restart
        """
        self._road, self._rng = road, rng
        allowed = self._max_lane[None, :] >= np.arange(road.n_lanes)[:, None]
        share = self._share[None, :] * allowed
        self._lane_share = share / np.maximum(share.sum(axis=1, keepdims=True), 1e-12)
        self.ego_length = float(ego.length)
        self.last_seed = int(rng.integers(0, 2**31 - 1))
        args = self.sumo_args(self.last_seed)
        lib = self.session.libsumo
        try:
            if self._needs_restart:
                self.session.restart(args)
            else:
                self.session.start(args)
            self._needs_restart = False
            self._steps = 0
            self._next_id = 0
            self._known = set()
            self._populate(ego)
            self._add_ego(ego)
            lib.simulationStep()
            if self.ego_mode == "external":
                lib.vehicle.setPreviousSpeed(EGO_ID, max(float(ego.speed), 0.0))
            return self._after_step(ego)
        except (lib.TraCIException, lib.FatalTraCIError) as exc:
            self._needs_restart = True
            raise SumoSimulationError(f"SUMO failed during reset: {exc}") from exc

    def step(self, ego: EgoPose, dt: float) -> TrafficState:
        """Push the ego pose (external mode), advance SUMO by one step and return the traffic around the ego.

        :param ego: the ego's new pose (ignored in ``"sumo"`` mode, where SUMO drives it)
        :param dt: step (s); must equal ``step_length``
        :raises SumoSimulationError: on any SUMO fault
        """
        if abs(dt - self.step_length) > 1e-9:
            raise ValueError(f"dt={dt} differs from the SUMO step_length={self.step_length}")
        if self._needs_restart:
            raise SumoSimulationError("SUMO is in a failed state; call reset()")
        lib = self.session.libsumo
        try:
            if self.ego_mode == "external":
                self._push_ego(ego)
            lib.simulationStep()
            if self.ego_mode == "external":  # else followers read the lane-position-implied speed (sumo.md 2.1)
                lib.vehicle.setPreviousSpeed(EGO_ID, max(float(ego.speed), 0.0))
            self._steps += 1
            if self._steps % self.recycle_every == 0:
                self._recycle(self.ego_s(ego))
            return self._after_step(ego)
        except (lib.TraCIException, lib.FatalTraCIError) as exc:
            self._needs_restart = True
            raise SumoSimulationError(f"SUMO failed during step: {exc}") from exc

    # ------------------------------------------------------------------ ego
    def _push_ego(self, ego: EgoPose) -> None:
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        half = 0.5 * ego.length
        self.session.libsumo.vehicle.moveToXY(EGO_ID, "", -1, ego.x + half * c, ego.y + half * s, _nav_angle(ego.heading),
                                              keepRoute=2)

    def _add_ego(self, ego: EgoPose) -> None:
        lib = self.session.libsumo
        lane = int(self._road.lane_index(ego.d))
        k, pos = self.net.locate(np.array([ego.s + 0.5 * ego.length]), np.array([lane]))
        lib.vehicle.add(EGO_ID, self.net.route_id(int(k[0])), typeID="ego", departLane=str(lane),
                        departPos=f"{float(pos[0]):.3f}", departSpeed=f"{max(ego.speed, 0.0):.3f}")
        if self.ego_mode == "external":
            lib.vehicle.setSpeedMode(EGO_ID, 0)
            lib.vehicle.setLaneChangeMode(EGO_ID, 0)
        else:
            lib.vehicle.subscribe(EGO_ID, [_VAR_POSITION, _VAR_ANGLE, _VAR_SPEED, _VAR_SPEED_LAT, _VAR_ACCELERATION])
        self._push_ego(ego)  # exact initial pose (also inserts the pending ego there)
        lib.vehicle.subscribeContext(EGO_ID, _CMD_GET_VEHICLE_VARIABLE, self.context_radius,
                                     [_VAR_POSITION, _VAR_ANGLE, _VAR_SPEED])

    def ego_reading(self) -> EgoReading:
        """The ego as SUMO last simulated it (centre pose, speeds, acceleration); ``"sumo"`` mode only.

        :raises SumoSimulationError: if the ego is not in the simulation
        """
        res = self.session.libsumo.vehicle.getSubscriptionResults(EGO_ID)
        if not res:
            raise SumoSimulationError("the SUMO-driven ego left the simulation")
        heading = math.radians(90.0 - res[_VAR_ANGLE])
        fx, fy = res[_VAR_POSITION]
        half = 0.5 * self.ego_length
        return EgoReading(fx - half * math.cos(heading), fy - half * math.sin(heading), heading, float(res[_VAR_SPEED]),
                          float(res[_VAR_SPEED_LAT]), float(res[_VAR_ACCELERATION]))

    def ego_s(self, ego: EgoPose) -> float:
        """Arc length of the ego (m): the pose's own in external mode, SUMO's in ``"sumo"`` mode."""
        if self.ego_mode == "external":
            return float(ego.s)
        r = self.ego_reading()
        s, _ = self._road.to_frenet(r.x, r.y)
        return float(s)

    # ------------------------------------------------------------------ traffic
    def _draw(self, n: int, s_lo: float, s_hi: float, avoid: tuple[float, float, int] | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Draw ``n`` vehicles: arc length, lane, kind, speed factor (all from the env's RNG)."""
        rng = self._rng
        assert rng is not None
        road = self._road
        # Distinct (slot, lane) cells of ``slot_length`` metres (plus jitter), so no two vehicles overlap at insertion:
        # an overlapping insertion would stay pending forever. The type is drawn given the lane (trucks: right lanes).
        n_slots = max(1, int((s_hi - s_lo) // self.slot_length))
        n_cells = n_slots * road.n_lanes
        cell = rng.choice(n_cells, size=min(n, n_cells), replace=False)
        lane = (cell % road.n_lanes).astype(np.int64)
        slot = cell // road.n_lanes
        cdf = np.cumsum(self._lane_share[lane], axis=1)
        kind = np.minimum((rng.uniform(0.0, 1.0, size=(len(cell), 1)) > cdf).sum(axis=1), len(self._share) - 1)
        sf = np.clip(rng.normal(self.mix.speed_factor_mean, self.mix.speed_factor_std, size=len(cell)),
                     *self.mix.speed_factor_bounds)
        s = s_lo + (slot + 0.5 + rng.uniform(-0.15, 0.15, size=len(cell))) * self.slot_length
        if avoid is not None:  # keep the ego's start slot free: push overlapping draws out of +-gap around the ego
            s_e, gap, lane_e = avoid
            near = (np.abs(s - s_e) < gap) & (lane == lane_e)
            s = np.where(near, s_e + np.sign(s - s_e + 1e-9) * gap, s)
        return s, lane, kind, sf

    def _allowed_top_lane(self, kind: np.ndarray, sf: np.ndarray) -> np.ndarray:
        """Highest lane each vehicle may use: its type's limit and the lane minimum speeds (emulated, sumo#15055)."""
        road = self._road
        vmax_type = self.net.type_max_speed[kind]
        desired = np.minimum(vmax_type[:, None], sf[:, None] * road.speed_upper[None, :])  # (n, n_lanes)
        ok = desired >= road.speed_lower[None, :] - 1e-9
        # allowed lanes form a prefix 0..k: k = last lane before the first not-ok lane
        first_bad = np.where(ok.all(axis=1), road.n_lanes, np.argmin(ok, axis=1))
        return np.minimum(np.maximum(first_bad - 1, 0), np.minimum(self._max_lane[kind], road.n_lanes - 1))

    def insert(self, s: np.ndarray, lane: np.ndarray, kind: np.ndarray, sf: np.ndarray) -> None:
        """Add vehicles at (s, lane), front-most first, each with its speed factor and permission class."""
        lib = self.session.libsumo
        road = self._road
        ok = (s > 5.0) & (s < road.length - 20.0)
        s, lane, kind, sf = s[ok], lane[ok], kind[ok], sf[ok]
        order = np.argsort(-s)
        s, lane, kind, sf = s[order], lane[order], kind[order], sf[order]
        top = self._allowed_top_lane(kind, sf)
        lane = np.minimum(lane, top)
        front = s + 0.5 * self.net.type_length[kind]
        edge, pos = self.net.locate(front, lane)
        n = len(s)
        ids = np.arange(self._next_id, self._next_id + n)
        self._next_id += n
        self._kind_of = np.concatenate([self._kind_of, np.full(max(0, self._next_id - len(self._kind_of)), -1)])
        self._kind_of[ids] = kind
        max_lane = np.minimum(self._max_lane[kind], road.n_lanes - 1)
        for i in range(n):  # insertion only (reset and recycling), never in the per-step observation path
            vid = str(int(ids[i]))
            lib.vehicle.add(vid, self.net.route_id(int(edge[i])), typeID=self.net.type_ids[int(kind[i])],
                            departLane=str(int(lane[i])), departPos=f"{pos[i]:.2f}", departSpeed="max")
            lib.vehicle.setSpeedFactor(vid, float(sf[i]))
            if top[i] < max_lane[i]:  # slower than some lane's minimum: ban it from those lanes
                lib.vehicle.setVehicleClass(vid, SLOW_CLASSES[int(top[i])])
            lib.vehicle.subscribe(vid, [_VAR_POSITION])
            self._known.add(vid)

    def _populate(self, ego: EgoPose) -> None:
        lo = max(0.0, ego.s - self.window_behind)
        hi = min(self._road.length, ego.s + self.window_ahead)
        lane_e = int(self._road.lane_index(ego.d))
        self.insert(*self._draw(self.n_vehicles, lo, hi, avoid=(ego.s, 15.0 + ego.speed * 0.5, lane_e)))

    def _recycle(self, s_ego: float) -> None:
        """Re-insert vehicles outside the window (or gone / stuck pending) on the far side of the window."""
        lib = self.session.libsumo
        subs = lib.vehicle.getAllSubscriptionResults()
        present = [v for v in subs if v != EGO_ID]
        xy = np.array([subs[v][_VAR_POSITION] for v in present], dtype=np.float64).reshape(-1, 2)
        s, _ = self._road.to_frenet(xy[:, 0], xy[:, 1])
        s = np.asarray(s).reshape(-1)
        pending = set(lib.simulation.getPendingVehicles())
        behind = s < s_ego - self.window_behind
        ahead = s > s_ego + self.window_ahead
        gone = self._known.difference(present)  # arrived at the road's end, or never inserted
        out = [v for v, b, a in zip(present, behind, ahead) if b or a]
        for v in out:  # unsubscribe first: libsumo keeps a removed vehicle's subscription and the next step fails
            lib.vehicle.unsubscribe(v)
            lib.vehicle.remove(v)
        self._known.difference_update(out)
        self._known.difference_update(gone)
        for v in pending & gone:  # never inserted: drop it (its subscription first, or the next step fails)
            lib.vehicle.unsubscribe(v)
            lib.vehicle.remove(v)
        n_front = int(np.count_nonzero(behind)) + len(gone)
        n_back = int(np.count_nonzero(ahead))
        band = 0.2 * min(self.window_ahead, self.window_behind)
        if n_front:
            hi = min(s_ego + self.window_ahead, self._road.length - 20.0)
            self.insert(*self._draw(n_front, hi - band, hi))
        if n_back:
            lo = max(s_ego - self.window_behind, 5.0)
            self.insert(*self._draw(n_back, lo, lo + band))

    def _after_step(self, ego: EgoPose) -> TrafficState:
        lib = self.session.libsumo
        if lib.simulation.getStartingTeleportNumber() > 0:
            raise SumoSimulationError(f"SUMO teleported vehicles {lib.simulation.getStartingTeleportIDList()}")
        res = lib.vehicle.getContextSubscriptionResults(EGO_ID)
        if EGO_ID not in res:
            raise SumoSimulationError("the ego is no longer in the SUMO simulation")
        self.sumo_collision = EGO_ID in lib.simulation.getCollidingVehiclesIDList()
        return self.state_from_context(res)

    def state_from_context(self, res: dict[str, dict[int, Any]]) -> TrafficState:
        """Context-subscription results ``{id: {var: value}}`` -> :class:`TrafficState` (vectorised after one pass).

        :param res: ``getContextSubscriptionResults`` of the ego (the ego's own entry is dropped)
        """
        keys = [k for k in res if k != EGO_ID]
        n = len(keys)
        if n == 0:
            return TrafficState.empty()
        rows = np.array([(*res[k][_VAR_POSITION], res[k][_VAR_ANGLE], res[k][_VAR_SPEED]) for k in keys], dtype=np.float64)
        ids = np.array(keys, dtype=np.int64)
        kind = self._kind_of[ids]
        length = self.net.type_length[kind]
        heading = np.deg2rad(90.0 - rows[:, 2])
        # SUMO positions are front-bumper centres: step back half a length along the heading.
        x = rows[:, 0] - 0.5 * length * np.cos(heading)
        y = rows[:, 1] - 0.5 * length * np.sin(heading)
        heading = (heading + np.pi) % (2 * np.pi) - np.pi
        return TrafficState(x, y, heading, rows[:, 3].copy(), length, self.net.type_width[kind], ids, kind)
