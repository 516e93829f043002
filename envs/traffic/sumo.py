"""SUMO through libsumo as a :class:`~edsac_envs.core.traffic_interface.TrafficBackend` (SUMO facts: docs/library_facts.md).

Per episode (``reset``): the running simulation is reloaded (``libsumo.load`` with ``--seed`` drawn from the env's RNG,
no new process). The vehicles and the ego's start come from a :class:`~edsac_envs.traffic.placement.Placement` made by
the backend's placer (a :class:`~edsac_envs.traffic.placement.TrafficPlacer` given at construction, drawing from the
env's RNG: the gymnasium env gives the numpy backend's draw, warm-up and ego fit, so a seed starts both envs from the
same traffic; without one, :class:`~edsac_envs.traffic.placement.GridPlacer`: the same slot grid and ego fit, no
warm-up), or from a placement passed to ``reset``; they are inserted front-most first with ``departSpeed="max"`` (so
all enter in the first step). Each vehicle's preferred speed becomes its SUMO ``maxSpeed``
with speedFactor 1, so its desired speed on a lane is ``min(v_pref, lane limit)`` as in the IDM backend; lanes whose
minimum it cannot reach are closed to it through its vehicle class (sumo#15055, see ``sumo_network``).

Per step (``step``), two ego modes:

- ``"external"`` (the RL ego, the default): the task core integrates the dynamic bicycle model; its pose is pushed
  with ``moveToXY(keepRoute=2)`` (SUMO wants the front-bumper centre and a navigational angle), then
  ``simulationStep()``, then ``setPreviousSpeed`` (else followers read a wrong implied speed when the ego crosses a
  lane line; docs/library_facts.md). SUMO never decides collisions or road departure for this ego: it misses
  lane-straddling egos (eclipse-sumo/sumo#7496). Its collision list is kept as a cross-check
  (:attr:`SumoTraffic.sumo_collision`).
- ``"sumo"`` (the rule-based baseline, see ``edsac_envs.sumo_driver``): SUMO drives the ego with Krauss + SL2015 and
  :meth:`SumoTraffic.ego_reading` returns its pose, speed and acceleration after each step.

Traffic comes from one context subscription around the ego (position, angle, speed; sizes and types are kept per
vehicle id at insertion), turned into arrays without per-vehicle getters, with Frenet ``s``/``d`` projected exactly
and cheaply from each vehicle's last ``s`` (:class:`~edsac_envs.core.frenet.ArcProjector`) so the task core does not
re-project. Every
``recycle_every`` steps, vehicles that left the window are removed and replaced at its other end (new ids, drawn from
the env's RNG as the numpy backend draws recycled vehicles) where ``traffic.spawn_gap`` is free; replacements that find
no spot, vehicles that reached the road's end and insertions SUMO could not make are owed and retried, so the window
keeps its vehicle count. A pass reads one ``getAllSubscriptionResults`` (per-vehicle position subscriptions).

Faults: any libsumo exception, a teleport, or a lost ego raises :class:`SumoSimulationError`; the env turns it into
``info["failure"] = "simulator_error"`` and the next ``reset`` restarts SUMO (``SumoSession.restart``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from edsac_envs.core.frenet import ArcProjector
from edsac_envs.core.road import Road
from edsac_envs.core.traffic_interface import EgoPose, TrafficBackend, TrafficState

from .placement import GridPlacer, Placement, TrafficPlacer
from .population import TRUCK, VEHICLE_TYPES, Population, shared_traffic_config
from .sumo_network import SLOW_CLASSES, SumoNetwork
from .sumo_session import SumoSession

__all__ = ["EgoReading", "SumoSimulationError", "SumoTraffic"]

# traci constants (traci.constants), inlined so this module imports without traci.
_CMD_GET_VEHICLE_VARIABLE = 0xA4
_VAR_SPEED, _VAR_POSITION, _VAR_ANGLE, _VAR_SPEED_LAT, _VAR_ACCELERATION, _VAR_TYPE = 0x40, 0x42, 0x43, 0x32, 0x72, 0x4F
EGO_ID = "ego"


class SumoSimulationError(RuntimeError):
    """SUMO failed during an episode (libsumo exception, teleport, lost ego); the episode must end."""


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
    """World heading (rad, CCW from +x) -> SUMO navigational angle (deg, 0 = north, clockwise).

    :param heading: world heading (rad)
    """
    return (90.0 - math.degrees(heading)) % 360.0


class SumoTraffic(TrafficBackend):
    """Traffic simulated by SUMO in a window around the ego (see the module docstring).

    :param session: the SUMO session (libsumo, or TraCI for further simulations of the process)
    :param network: the built network, types (``VEHICLE_TYPES`` order) and routes
    :param traffic_config: the env's ``traffic`` section (the keys of
        :func:`~edsac_envs.traffic.population.shared_traffic_config`; missing ones take its defaults): ``window_behind``,
        ``window_ahead``, ``spawn_gap`` (m), ``vehicle_mix``, ``truck_lanes``, speed factors for the recycled vehicles
    :param step_length: SUMO step (s); must equal the env's dt
    :param context_radius: radius of the context subscription around the ego's front bumper (m); cover the sensors
    :param lateral_resolution: SL2015 sublane width (m); ``None`` = no sublane model (instantaneous lane changes)
    :param max_speed_lat: lateral speed of traffic lane changes (m/s), e.g. lane width / lane-change duration
    :param recycle_every: steps between window checks
    :param ego_mode: ``"external"`` (bicycle ego pushed into SUMO) or ``"sumo"`` (SUMO drives the ego)
    :param extra_args: additional SUMO command-line options
    :param placer: makes each episode's initial traffic and ego start; ``None`` = a
        :class:`~edsac_envs.traffic.placement.GridPlacer` on ``traffic_config``
    """

    VEHICLE_TYPES: tuple[str, ...] = VEHICLE_TYPES

    def __init__(
        self,
        session: SumoSession,
        network: SumoNetwork,
        traffic_config: dict[str, Any] | None = None,
        step_length: float = 0.1,
        context_radius: float = 130.0,
        lateral_resolution: float | None = 1.875,
        max_speed_lat: float = 1.0,
        recycle_every: int = 5,
        ego_mode: str = "external",
        extra_args: Sequence[str] = (),
        placer: TrafficPlacer | None = None,
    ) -> None:
        if ego_mode not in ("external", "sumo"):
            raise ValueError(f"ego_mode must be 'external' or 'sumo', got {ego_mode!r}")
        if tuple(network.type_ids) != VEHICLE_TYPES:
            raise ValueError(f"the network's vehicle types {network.type_ids} must be {VEHICLE_TYPES} (in that order)")
        self.session = session
        self.net = network
        self.config: dict[str, Any] = {**shared_traffic_config(), **dict(traffic_config or {})}
        self.population = Population(self.config)  # the draws of recycled vehicles, as the numpy backend's
        self.placer: TrafficPlacer = GridPlacer(self.config) if placer is None else placer
        self.window_behind = float(self.config["window_behind"])
        self.window_ahead = float(self.config["window_ahead"])
        self.step_length = float(step_length)
        self.context_radius = float(context_radius)
        self.recycle_every = max(1, int(recycle_every))
        self.ego_mode = ego_mode
        self.n_vehicles = 0
        args = [
            "-n",
            network.net_file,
            "-r",
            network.routes_file,
            "--step-length",
            f"{self.step_length}",
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--duration-log.disable",
            "true",
            "--collision.action",
            "warn",
            "--collision.mingap-factor",
            "0",
            "--collision.check-junctions",
            "true",
            "--time-to-teleport",
            "-1",
            "--default.emergencydecel",
            "decel",
            "--begin",
            "0",
            "--xml-validation",
            "never",
        ]
        # SL2015 needs the sublane model for gradual lane changes: with --lanechange.duration instead, SL2015 vehicles
        # made no lane change at all here (measured, SUMO 1.28); without either, its lane changes are instantaneous.
        if lateral_resolution is not None:
            args += ["--lateral-resolution", f"{float(lateral_resolution)}"]
        self.max_speed_lat = float(max_speed_lat)
        self._base_args = args + list(extra_args)
        self._needs_restart = False
        self._road: Road | None = None
        self._rng: np.random.Generator | None = None
        self._steps = 0
        self._next_id = 0
        # Per integer vehicle id: kind, length (m), width (m); grown as vehicles are inserted.
        self._kind_of = np.zeros(0, dtype=np.int64)
        self._length_of = np.zeros(0)
        self._width_of = np.zeros(0)
        # Last known centre arc length per vehicle id (m): the hint of the exact projection (ArcProjector).
        self._s_of = np.zeros(0)
        self._proj: ArcProjector | None = None
        self._known: set[str] = set()
        self._lc_locked = False
        self._owed_front = self._owed_back = 0
        self.sumo_collision = False
        self.ego_length = 4.8
        self.last_seed = -1
        self.ego_start: tuple[float, float] | None = None
        """``(s, speed)`` (m, m/s) of the ego's fitted start in the last reset (see ``placement.fit_ego``)."""

    # ------------------------------------------------------------------ lifecycle
    @property
    def road(self) -> Road:
        """The road of the current episode (set by :meth:`reset`).

        :raises RuntimeError: before the first reset
        """
        if self._road is None:
            raise RuntimeError("SumoTraffic has no road before reset()")
        return self._road

    def sumo_args(self, seed: int) -> list[str]:
        """The SUMO options of an episode with SUMO random seed ``seed`` (without the binary).

        :param seed: SUMO's ``--seed``
        """
        return [*self._base_args, "--seed", str(int(seed))]

    def mark_broken(self) -> None:
        """Force a fresh SUMO at the next ``reset`` (after a fault)."""
        self._needs_restart = True

    def close(self) -> None:
        """End the simulation (idempotent)."""
        self.session.close()

    def reset(
        self,
        road: Road,
        ego: EgoPose,
        rng: np.random.Generator,
        placement: Placement | None = None,
    ) -> TrafficState:
        """Reload SUMO with a seed from ``rng``, insert traffic around ``ego`` and return it after one SUMO step.

        The insertion step places every vehicle at its drawn position (SUMO does not move a vehicle in the step that
        inserts it); speeds are SUMO's safe insertion speeds (``departSpeed="max"``).

        :param road: the task core's :class:`~edsac_envs.core.road.Road`
        :param ego: the ego's initial pose
        :param rng: the env's generator (every draw of the episode comes from it or from SUMO's ``--seed``)
        :param placement: the vehicles to insert and the ego's start; ``None`` = the placer's, drawn from ``rng``
        :raises SumoSimulationError: if SUMO fails
        """
        self._road, self._rng = road, rng
        if self._proj is None or self._proj.road is not road:
            self._proj = ArcProjector(road)
        self.ego_length = float(ego.length)
        placed = self.placer.place(road, ego, rng) if placement is None else placement
        self.ego_start = placed.ego_start
        if self.ego_start is not None:  # insert the ego where the placer fitted it in (the env places it there too)
            s_e, v_e = self.ego_start
            x, y, th = road.to_world(s_e, ego.d)
            ego = EgoPose(float(x), float(y), float(th), float(v_e), ego.length, ego.width, float(s_e), ego.d)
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
            self._lc_locked = False
            self._owed_front = self._owed_back = 0
            p = placed
            self.n_vehicles = p.n
            self.insert(p.s, p.lane, p.kind, p.length, p.width, p.v_pref)
            self._add_ego(ego)
            lib.simulationStep()
            if self.ego_mode == "external":
                lib.vehicle.setPreviousSpeed(EGO_ID, max(float(ego.speed), 0.0))
            return self._after_step()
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
            return self._after_step()
        except (lib.TraCIException, lib.FatalTraCIError) as exc:
            self._needs_restart = True
            raise SumoSimulationError(f"SUMO failed during step: {exc}") from exc

    # ------------------------------------------------------------------ ego
    def _push_ego(self, ego: EgoPose) -> None:
        """Move SUMO's ego to ``ego`` (``moveToXY`` of its front-bumper centre, navigational angle).

        :param ego: the ego's pose (centre)
        """
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        half = 0.5 * ego.length
        self.session.libsumo.vehicle.moveToXY(
            EGO_ID, "", -1, ego.x + half * c, ego.y + half * s, _nav_angle(ego.heading), keepRoute=2
        )

    def _add_ego(self, ego: EgoPose) -> None:
        """Insert the ego at ``ego`` with its mode's speed/lane-change settings and the context subscription.

        :param ego: the ego's initial pose (centre)
        """
        lib = self.session.libsumo
        lane = int(self.road.lane_index(ego.d))
        k, pos = self.net.locate(np.array([ego.s + 0.5 * ego.length]), np.array([lane]))
        lib.vehicle.add(
            EGO_ID,
            self.net.route_id(int(k[0])),
            typeID="ego",
            departLane=str(lane),
            departPos=f"{float(pos[0]):.3f}",
            departSpeed=f"{max(ego.speed, 0.0):.3f}",
        )
        if self.ego_mode == "external":
            lib.vehicle.setSpeedMode(EGO_ID, 0)
            lib.vehicle.setLaneChangeMode(EGO_ID, 0)
        else:
            lib.vehicle.subscribe(EGO_ID, [_VAR_POSITION, _VAR_ANGLE, _VAR_SPEED, _VAR_SPEED_LAT, _VAR_ACCELERATION])
            lib.vehicle.setLaneChangeMode(EGO_ID, 512)  # t_lanekeep starts below 3 s: no lane change yet
            self._lc_locked = True
        self._push_ego(ego)  # exact initial pose (also inserts the pending ego there)
        lib.vehicle.subscribeContext(
            EGO_ID, _CMD_GET_VEHICLE_VARIABLE, self.context_radius, [_VAR_POSITION, _VAR_ANGLE, _VAR_SPEED]
        )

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
        return EgoReading(
            fx - half * math.cos(heading),
            fy - half * math.sin(heading),
            heading,
            float(res[_VAR_SPEED]),
            float(res[_VAR_SPEED_LAT]),
            float(res[_VAR_ACCELERATION]),
        )

    def lock_ego_lane_changes(self, locked: bool) -> None:
        """SUMO-driver mode: switch the ego's autonomous lane changes off (``laneChangeMode`` 512) or back on (1621).

        :param locked: ``True`` = no autonomous lane change
        """
        if locked != self._lc_locked:
            self.session.libsumo.vehicle.setLaneChangeMode(EGO_ID, 512 if locked else 1621)
            self._lc_locked = locked

    def ego_s(self, ego: EgoPose) -> float:
        """Arc length of the ego (m): the pose's own in external mode, SUMO's in ``"sumo"`` mode.

        :param ego: the ego's pose (external mode)
        """
        if self.ego_mode == "external":
            return float(ego.s)
        r = self.ego_reading()
        s, _ = self.road.to_frenet(r.x, r.y)
        return float(s)

    # ------------------------------------------------------------------ traffic
    def _allowed_top_lane(self, kind: np.ndarray, v_pref: np.ndarray) -> np.ndarray:
        """Highest lane each vehicle may use: trucks' lanes and the lane minimum speeds (emulated, sumo#15055).

        Allowed lanes are a prefix ``0..k`` (lower limits grow to the left); ``k = -1`` cannot happen for vehicles drawn
        within a lane's range.

        :param kind: type indices
        :param v_pref: preferred speeds (m/s)
        """
        road = self.road
        ok = v_pref[:, None] >= road.speed_lower[None, :] - 1e-9  # (n, n_lanes)
        first_bad = np.where(ok.all(axis=1), road.n_lanes, np.argmin(ok, axis=1))
        top = np.maximum(first_bad - 1, 0)
        return np.where(kind == TRUCK, np.minimum(top, self._truck_top()), top)

    def _truck_top(self) -> int:
        """Highest lane trucks may use (the largest of ``traffic.truck_lanes``)."""
        return int(max(int(v) for v in self.config["truck_lanes"]))

    def _draw_recycled(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """New vehicles as the numpy backend draws them: kind from the mix, random allowed lane, size, preferred speed.

        :param k: number of vehicles
        :return: lane, kind, length (m), width (m), preferred speed (m/s)
        """
        rng, road = self._rng, self.road
        assert rng is not None
        pop = self.population
        kind = pop.draw_kind(rng, k)
        top = np.where(kind == TRUCK, self._truck_top(), road.n_lanes - 1)
        lane = np.minimum(np.floor(rng.random(k) * (top + 1)).astype(np.int64), top)
        length, width, v_pref = pop.draw(rng, kind, lane, road.speed_lower, road.speed_upper)
        return lane, kind, length, width, v_pref

    def insert(
        self, s: np.ndarray, lane: np.ndarray, kind: np.ndarray, length: np.ndarray, width: np.ndarray, v_pref: np.ndarray
    ) -> None:
        """Add vehicles with centres at arc length ``s`` (m) on ``lane``, front-most first.

        Each gets its size (m), its preferred speed as SUMO ``maxSpeed`` (m/s; speedFactor 1) and, when it cannot reach
        some lane's minimum, the permission class that keeps it off those lanes (set while pending, before insertion).

        :param s: centre arc lengths (m)
        :param lane: lane indices (0 = rightmost)
        :param kind: type indices into ``VEHICLE_TYPES``
        :param length: body lengths (m)
        :param width: body widths (m)
        :param v_pref: preferred speeds (m/s)
        """
        lib = self.session.libsumo
        road = self.road
        s, lane, kind = np.asarray(s, float), np.asarray(lane, np.int64), np.asarray(kind, np.int64)
        length, width, v_pref = np.asarray(length, float), np.asarray(width, float), np.asarray(v_pref, float)
        front = s + 0.5 * length
        ok = (s - 0.5 * length > 1.0) & (front < road.length - 20.0)
        order = np.flatnonzero(ok)[np.argsort(-front[ok])]
        s, lane, kind, length, width, v_pref, front = (a[order] for a in (s, lane, kind, length, width, v_pref, front))
        top = self._allowed_top_lane(kind, v_pref)
        lane = np.minimum(lane, top)
        edge, pos = self.net.locate(front, lane)
        n = len(s)
        ids = np.arange(self._next_id, self._next_id + n)
        self._next_id += n
        grow = self._next_id - len(self._kind_of)
        if grow > 0:
            self._kind_of = np.concatenate([self._kind_of, np.zeros(grow + 64, np.int64)])
            self._length_of = np.concatenate([self._length_of, np.zeros(grow + 64)])
            self._width_of = np.concatenate([self._width_of, np.zeros(grow + 64)])
            self._s_of = np.concatenate([self._s_of, np.zeros(grow + 64)])
        self._kind_of[ids], self._length_of[ids], self._width_of[ids], self._s_of[ids] = kind, length, width, s
        full_top = np.where(kind == TRUCK, self._truck_top(), road.n_lanes - 1)
        veh = lib.vehicle
        for i in range(n):  # insertion only (reset and recycling), never in the per-step observation path
            vid = str(int(ids[i]))
            veh.add(
                vid,
                self.net.route_id(int(edge[i])),
                typeID=self.net.type_ids[int(kind[i])],
                departLane=str(int(lane[i])),
                departPos=f"{pos[i]:.2f}",
                departSpeed="max",
            )
            veh.setLength(vid, float(length[i]))
            veh.setWidth(vid, float(width[i]))
            veh.setMaxSpeed(vid, float(v_pref[i]))
            veh.setMaxSpeedLat(vid, self.max_speed_lat)
            if top[i] < full_top[i]:  # cannot reach some lane's minimum: ban it from those lanes
                veh.setVehicleClass(vid, SLOW_CLASSES[int(top[i])])
            veh.subscribe(vid, [_VAR_POSITION])
            self._known.add(vid)

    def _recycle(self, s_ego: float) -> None:
        """Keep ``n_vehicles`` in the window: vehicles that left it are removed and replaced at its far end.

        Replacements (drawn as the numpy backend draws them) land in a 30 m band at the window's front (or back, for
        vehicles that ran ahead of it) in a lane with ``traffic.spawn_gap`` metres of free space to the vehicles there;
        those without a free spot, and vehicles SUMO could not insert, are retried at the next pass.

        :param s_ego: the ego's arc length (m), the window's centre
        """
        lib = self.session.libsumo
        road = self.road
        rng = self._rng
        assert rng is not None
        subs = lib.vehicle.getAllSubscriptionResults()
        present = [v for v in subs if v != EGO_ID]
        xy = np.array([subs[v][_VAR_POSITION] for v in present], dtype=np.float64).reshape(-1, 2)
        ids = np.array(present, dtype=np.int64)
        half = 0.5 * self._length_of[ids]
        assert self._proj is not None
        front_s, d = self._proj.project(xy[:, 0], xy[:, 1], self._s_of[ids] + half)  # positions are front bumpers
        s = front_s - half
        self._s_of[ids] = s  # fresh hints for the vehicles outside the context too
        behind = s < s_ego - self.window_behind
        ahead = s > s_ego + self.window_ahead
        out = [v for v, b, a in zip(present, behind, ahead) if b or a]
        stale = self._known.difference(present)  # arrived at the road's end, or never inserted (still pending)
        pending = set(lib.simulation.getPendingVehicles())
        for v in out + [v for v in stale if v in pending]:
            lib.vehicle.unsubscribe(v)  # first: libsumo keeps a removed vehicle's subscription and the next step fails
            lib.vehicle.remove(v)
        self._known.difference_update(out)
        self._known.difference_update(stale)
        keep = ~(behind | ahead)
        # Pending replacements per window end: leavers behind re-enter at the front, leavers ahead at the back; vehicles
        # gone at the road's end, never inserted or without a free spot last time stay owed (re-synced to the count).
        self._owed_front += int(np.count_nonzero(behind))
        self._owed_back += int(np.count_nonzero(ahead))
        need = self.n_vehicles - int(np.count_nonzero(keep))
        self._owed_back = min(self._owed_back, max(need, 0))
        self._owed_front = max(need - self._owed_back, 0)
        if need <= 0:
            return
        lane, kind, length, width, v_pref = self._draw_recycled(need)
        at_back = np.arange(need) >= self._owed_front
        band = 30.0  # m, as the numpy backend
        s_new = np.where(
            at_back, s_ego - self.window_behind + rng.random(need) * band, s_ego + self.window_ahead - rng.random(need) * band
        )
        top = self._allowed_top_lane(kind, v_pref)
        occ_s, occ_l = s[keep], np.asarray(road.lane_index(d[keep]), dtype=np.int64).reshape(-1)
        occ_len = self._length_of[ids[keep]]
        gap = float(self.config["spawn_gap"])
        placed = np.zeros(need, dtype=bool)
        # Greedy landing (a handful of vehicles per pass, vectorised against the occupied spots): own lane first, then
        # the other allowed lanes in random order; a spot needs spawn_gap metres bumper to bumper (as the numpy backend).
        for k in range(need):
            lanes = [int(lane[k]), *[int(x) for x in rng.permutation(int(top[k]) + 1) if x != lane[k]]]
            for cand in lanes:
                if cand > top[k]:
                    continue
                same = occ_l == cand
                if np.all(np.abs(occ_s[same] - s_new[k]) - 0.5 * (occ_len[same] + length[k]) >= gap):
                    lane[k], placed[k] = cand, True
                    occ_s, occ_l, occ_len = np.append(occ_s, s_new[k]), np.append(occ_l, cand), np.append(occ_len, length[k])
                    break
        self._owed_front -= int(np.count_nonzero(placed & ~at_back))
        self._owed_back -= int(np.count_nonzero(placed & at_back))
        if placed.any():
            self.insert(s_new[placed], lane[placed], kind[placed], length[placed], width[placed], v_pref[placed])

    def _after_step(self) -> TrafficState:
        """Check SUMO's state after a step (teleports, lost ego) and read the traffic around the ego.

        :raises SumoSimulationError: teleported vehicles or no ego
        """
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
        if not keys:
            return TrafficState.empty()
        rows = np.array([(*res[k][_VAR_POSITION], res[k][_VAR_ANGLE], res[k][_VAR_SPEED]) for k in keys], dtype=np.float64)
        ids = np.array(keys, dtype=np.int64)
        length = self._length_of[ids]
        heading = np.deg2rad(90.0 - rows[:, 2])
        # SUMO positions are front-bumper centres: step back half a length along the heading.
        x = rows[:, 0] - 0.5 * length * np.cos(heading)
        y = rows[:, 1] - 0.5 * length * np.sin(heading)
        heading = (heading + np.pi) % (2 * np.pi) - np.pi
        # Frenet s/d here (exact, from each vehicle's last s), so the task core does not re-project.
        assert self._proj is not None
        s, d = self._proj.project(x, y, self._s_of[ids])
        self._s_of[ids] = s
        return TrafficState(x, y, heading, rows[:, 3].copy(), length, self._width_of[ids], ids, self._kind_of[ids], s, d)
