"""``edsac/SumoHighway-v0``: the same driving task as ``edsac/Highway-v0`` with SUMO traffic through libsumo.

A drop-in replacement for :class:`~edsac_envs.highway_env.EDSACHighwayEnv`: it *is* that env (subclass) with the
traffic backend swapped for :class:`~edsac_envs.traffic.sumo.SumoTraffic`, so the task core (road, dynamic bicycle
ego, sensors, observation, reward, failure checks), the spaces, the ``info`` keys, the renderer and the config
handling (deep merge, unknown keys raise ``KeyError``) are the very same code. Usage::

    import gymnasium as gym, edsac_envs
    env = gym.make("edsac/SumoHighway-v0", config={"traffic": {"vehicles_count": 30}, "sumo": {"lateral_resolution": 0.8}})
    obs, info = env.reset(seed=0, options={"start_lane": 0})

Config: the shared keys of ``edsac/Highway-v0`` (:meth:`EDSACHighwayEnv.shared_config`) with the same meaning; the
numpy backend's IDM/MOBIL sections (``traffic.idm``, ``traffic.mobil``) do not exist here (SUMO drives its traffic
with Krauss + SL2015; the initial traffic's warm-up uses the IDM/MOBIL defaults); this backend adds a ``sumo``
section (:func:`default_sumo_config`, nullable keys typed by :data:`SUMO_CONFIG_TYPES`):

* ``ego_driver``: ``"policy"`` (default; the action drives the bicycle ego, whose pose is pushed into SUMO each
  frame) or ``"sumo"`` (SUMO's own Krauss + SL2015 driver moves the ego, the paper's rule-based baseline; see
  :mod:`edsac_envs.sumo_driver`);
* ``lateral_resolution`` (m or ``None``): SL2015 sublane width, default 1.875 (half a lane). SL2015 changes lanes
  gradually only with sublanes; traffic moves sideways at lane width / mean ``traffic.lane_change_duration`` (m/s),
  so that key keeps its meaning. Measured at 50 vehicles: 0.8 m 706, 1.875 m 747, 3.75 m 852 env steps/s. ``None``
  turns the sublane model off (instantaneous lane changes; with ``--lanechange.duration`` instead, SL2015 made no
  lane change at all in SUMO 1.28);
* ``context_radius`` (m or ``None``): radius of the context subscription; ``None`` = the sensor range plus margins;
* ``edge_length`` (m), ``recycle_every`` (steps), ``extra_args`` (extra SUMO options), ``sumo_home``,
  ``sumo_binary``, ``cache_dir`` (network cache, default ``~/.cache/edsac_envs/sumo``).

Traffic: drawn at reset exactly as the numpy backend draws it (the env hands the SUMO backend the numpy backend as its
placer, :meth:`EDSACHighwayEnv._traffic_placer`: same RNG stream, so a seed gives the same initial vehicles, ego and
road as ``edsac/Highway-v0``), then simulated by SUMO in the same window, recycled; SUMO's ``--seed`` comes from the
env's RNG, so a seed fixes the whole episode.

libsumo runs **one simulation per process**: the first ``SumoHighwayEnv`` of a process takes it, every further one
opened while it is held runs its own ``sumo`` subprocess through TraCI (``env.unwrapped.session.api`` says which),
with the same network, options and seed, so the same episode. A training env plus an ``EvalCallback`` env, a
notebook's second env or ``SyncVectorEnv`` / ``DummyVecEnv`` with several SUMO envs therefore work in one process;
TraCI's socket round trips cost speed (0.76x libsumo's env steps/s at 50 vehicles, 0.58x at 100, BENCHMARKS.md), so
for several envs that all train ``AsyncVectorEnv`` / ``SubprocVecEnv`` (libsumo in each worker) stay faster. Once
the libsumo env is closed, the next env opened takes libsumo; closing a TraCI env (or dropping it) ends its ``sumo``.
The simulation starts in the constructor (highway-env's ``AbstractEnv`` resets there) and is reloaded, not
restarted, at every reset.

Faults: a SUMO error (libsumo exception, teleport, lost ego) ends the episode with ``truncated=True``, reward 0,
the last valid observation and ``info["failure"] = "simulator_error"``; the next ``reset`` restarts SUMO. Collisions
and road departure are always decided by the task core; SUMO's own collision list is only a cross-check
(:attr:`SumoHighwayEnv.sumo_collision_mismatches` counts the steps where the two disagree).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from edsac_envs.config import Nullable
from edsac_envs.core.road import Road
from edsac_envs.core.sensors import wrap_angle
from edsac_envs.core.task import COLLISION, DrivingTask
from edsac_envs.core.traffic_interface import EgoPose, TrafficState
from edsac_envs.highway_env import EDSACHighwayEnv
from edsac_envs.traffic.population import TYPE_LENGTH
from edsac_envs.traffic.sumo import EgoReading, SumoSimulationError, SumoTraffic
from edsac_envs.traffic.sumo_network import DEFAULT_VEHICLE_TYPES, EgoTypeSpec, NetworkSpec, SumoNetwork, build_network
from edsac_envs.traffic.sumo_session import SumoSession, find_sumo

__all__ = ["SUMO_CONFIG_TYPES", "SumoHighwayEnv", "default_sumo_config"]

EGO_DRIVERS = ("policy", "sumo")


def default_sumo_config() -> dict[str, Any]:
    """The ``sumo`` config section (units in comments)."""
    return {
        "ego_driver": "policy",  # "policy" (bicycle ego driven by the action) or "sumo" (SUMO drives the ego)
        "lateral_resolution": 1.875,  # m, SL2015 sublane width; None = no sublane model (instantaneous lane changes)
        "context_radius": None,  # m; None = sensor range + vehicle half lengths + 10 m
        "edge_length": 500.0,  # m, SUMO edge length along the reference line
        "recycle_every": 5,  # steps between window recycling passes
        "extra_args": [],  # additional SUMO command-line options
        "sumo_home": None,  # None = the eclipse-sumo wheel, then $SUMO_HOME
        "sumo_binary": None,  # None = <sumo_home>/bin/sumo
        "cache_dir": None,  # None = $EDSAC_SUMO_CACHE or ~/.cache/edsac_envs/sumo
    }


SUMO_CONFIG_TYPES: dict[str, Any] = {
    "lateral_resolution": Nullable(float),
    "context_radius": Nullable(float),
    "sumo_home": Nullable(os.PathLike),
    "sumo_binary": Nullable(os.PathLike),
    "cache_dir": Nullable(os.PathLike),
}
"""Declared types of the nullable keys of :func:`default_sumo_config` (``edsac_envs.config.Nullable``)."""


class _SumoDrivenTask(DrivingTask):
    """The task core with SUMO moving the ego (SUMO-driver mode); everything but :meth:`step` is the core's own."""

    def step(self, action: Any, backend: Any, dt: float, frames: int = 1) -> np.ndarray:
        """Ignore ``action`` (still validated), let SUMO drive for ``frames`` frames, copy its ego into the core.

        :param action: the policy's action (validated, then ignored: SUMO drives)
        :param backend: the SUMO backend in ``"sumo"`` ego mode
        :param dt: frame length (s)
        :param frames: frames per env step
        :return: the implied (clipped) action ``[xi_t - xi_{t-1}, acc_x]`` used by the reward's smoothness terms
        """
        self.clip_action(action)
        xi0 = self.ego.xi
        violation = False
        for _ in range(frames):
            traffic = backend.step(self.ego_pose(), dt)
            violation |= self._sync(backend.ego_reading(), dt)
            self.set_traffic(traffic)
            # The paper's 3 s lane-keeping rule: no autonomous lane change until t_lanekeep allows one (+0.5 s margin).
            backend.lock_ego_lane_changes(self.t_lanekeep < self.min_lanekeep_time + 0.5)
        self.lane_change_violation = violation
        self.last_action = self.clip_action([self.ego.xi - xi0, self.ego.acc_x])
        return self.last_action

    def _sync(self, r: EgoReading, dt: float) -> bool:
        """Copy SUMO's ego into the core's ego state; returns whether a lane change broke the 3 s rule.

        :param r: SUMO's ego after the frame (centre pose, speeds, acceleration)
        :param dt: frame length (s)
        """
        e, road = self.ego, self.road
        p = e.params
        w = float(wrap_angle(r.heading - e.phi)) / dt
        u = max(r.speed, 0.0)
        # Kinematic bicycle: yaw rate w = u tan(delta) / L -> steering wheel angle xi = ratio * delta.
        xi = p.steering_ratio * math.atan((p.lf + p.lr) * w / max(u, 1.0))
        s, d = road.to_frenet(r.x, r.y)
        lane_before, t_keep = self.lane, self.t_lanekeep + dt
        th = float(road.heading_at(float(s)))
        self.set_ego(
            float(s),
            float(d),
            u,
            phi_rel=float(wrap_angle(r.heading - th)),
            v_y=0.0,
            yaw_rate=w,
            xi=xi,
            acc_x=r.acceleration,
            acc_y=u * w,
            t_lanekeep=t_keep,
        )
        if self.lane != lane_before:
            self.t_lanekeep = 0.0
            return t_keep < self.min_lanekeep_time
        return False


class SumoHighwayEnv(EDSACHighwayEnv):
    """``edsac/Highway-v0`` with SUMO traffic (see the module docstring).

    :param config: config overrides (deep-merged into :meth:`default_config`; unknown keys raise ``KeyError``)
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"`` (the highway env's renderer)
    """

    backend: SumoTraffic
    session: SumoSession | None
    network: SumoNetwork | None
    sumo_collision_mismatches: int

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self.session = None
        self.network = None
        self._sumo_backend: SumoTraffic | None = None
        self._net_road: Road | None = None
        self.sumo_collision_mismatches = 0
        super().__init__(config=config, render_mode=render_mode)

    # ------------------------------------------------------------------ config
    @classmethod
    def backend_config(cls) -> dict:
        """This backend's keys, added to the shared config: the ``sumo`` section (SUMO's Krauss + SL2015 drive the
        traffic, so there is no ``traffic.idm`` / ``traffic.mobil``)."""
        return {"sumo": default_sumo_config()}

    @classmethod
    def backend_config_types(cls) -> dict:
        """Declared types of the ``sumo`` section's nullable keys."""
        return {"sumo": dict(SUMO_CONFIG_TYPES)}

    def set_ego_driver(self, driver: str) -> None:
        """Who drives the ego from the next reset on: ``"policy"`` (the action) or ``"sumo"`` (SUMO's driver model).

        :param driver: ``"policy"`` or ``"sumo"``
        """
        if driver not in EGO_DRIVERS:
            raise ValueError(f"sumo.ego_driver must be one of {EGO_DRIVERS}, got {driver!r}")
        self.config["sumo"]["ego_driver"] = driver

    # ------------------------------------------------------------------ SUMO plumbing
    def _context_radius(self) -> float:
        """Radius of the context subscription (m): ``sumo.context_radius``, else what covers the sensors' reach."""
        sc = self.config["sumo"]
        if sc["context_radius"] is not None:
            return float(sc["context_radius"])
        sens = self.config["sensors"]
        reach = max(float(sens["lidar_range"]), float(sens["camera_range"])) + abs(float(sens["origin_offset"]))
        # Centres within the sensor range <=> front bumpers within range + both half lengths.
        return reach + 0.5 * float(TYPE_LENGTH.max()) + 0.5 * float(self.config["ego"]["length"]) + 10.0

    def _build_backend(self, road: Road) -> SumoTraffic:
        """Build (cached) the network for ``road`` and a backend on this env's libsumo session.

        :param road: the task core's road
        """
        sc, tc = self.config["sumo"], self.config["traffic"]
        truck = sorted(int(v) for v in tc["truck_lanes"])
        if truck != list(range(len(truck))):
            raise ValueError(f"traffic.truck_lanes must be the rightmost lanes 0..k for SUMO permissions, got {truck}")
        if self.session is None:
            self.session = SumoSession(find_sumo(sc["sumo_home"], sc["sumo_binary"]))
        spec = NetworkSpec(
            road.reference_points(10.0),
            road.lane_width,
            tuple(float(v) for v in road.speed_upper),
            tuple(float(v) for v in road.speed_lower),
            truck_max_lane=truck[-1] if truck else -1,
            edge_length=float(sc["edge_length"]),
        )
        ec = self.config["ego"]
        self.network = build_network(
            spec,
            self.session.paths,
            DEFAULT_VEHICLE_TYPES,
            EgoTypeSpec(length=float(ec["length"]), width=float(ec["width"])),
            sc["cache_dir"],
        )
        lo, hi = (float(v) for v in tc["lane_change_duration"])
        return SumoTraffic(
            self.session,
            self.network,
            dict(tc),
            step_length=1.0 / float(self.config["simulation_frequency"]),
            context_radius=self._context_radius(),
            lateral_resolution=sc["lateral_resolution"],
            max_speed_lat=road.lane_width / (0.5 * (lo + hi)),
            recycle_every=int(sc["recycle_every"]),
            extra_args=[str(a) for a in sc["extra_args"]],
            placer=self._traffic_placer(),
        )

    def _reset(self) -> None:
        """The highway env's reset (road, task, ego, traffic draws) with the traffic inserted into SUMO."""
        if self.config["sumo"]["ego_driver"] not in EGO_DRIVERS:
            raise ValueError(f"sumo.ego_driver must be one of {EGO_DRIVERS}, got {self.config['sumo']['ego_driver']!r}")
        if int(self.config["simulation_frequency"]) % int(self.config["policy_frequency"]):
            raise ValueError("simulation_frequency must be a multiple of policy_frequency")
        super()._reset()

    def _make_task(self, road: Road) -> DrivingTask:
        """In SUMO-driver mode the ego's step reads SUMO's driver instead of integrating the action.

        :param road: the episode's road
        """
        task_class = _SumoDrivenTask if self.config["sumo"]["ego_driver"] == "sumo" else DrivingTask
        return task_class(road, self.config)

    def _start_traffic(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> tuple[SumoTraffic, TrafficState]:
        """Reuse the running simulation (reload), inserting the traffic the numpy backend's placer draws.

        :param road: the episode's road
        :param ego: the ego's requested initial pose
        :param rng: the env's generator
        """
        if self._sumo_backend is None or self._net_road is not road:
            self._sumo_backend = self._build_backend(road)
            self._net_road = road
        be = self._sumo_backend
        be.ego_mode = "sumo" if self.config["sumo"]["ego_driver"] == "sumo" else "external"
        try:
            traffic = be.reset(road, ego, rng)
        except SumoSimulationError:  # SUMO died in an earlier episode or during this reset: one clean restart
            be.mark_broken()
            traffic = be.reset(road, ego, rng)
        return be, traffic

    # ------------------------------------------------------------------ step
    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """The highway env's step on SUMO traffic; a SUMO fault ends the episode (``info["failure"]="simulator_error"``).

        :param action: ``[dxi (rad), acc_x_exp (m/s^2)]`` (clipped; non-finite raises ``ValueError``)
        """
        last = self._result
        try:
            obs, reward, terminated, truncated, info = super().step(action)
        except SumoSimulationError:
            self._result = last
            self.steps += 1
            info = self._info(last.observation, self.task.last_action)
            self.backend.mark_broken()
            info["failure"] = "simulator_error"
            info["crashed"] = False
            obs = {k: v.copy() for k, v in last.observation.items()}  # never hand out the same arrays twice
            return obs, 0.0, False, True, info
        if self.backend.sumo_collision != (self._result.failure == COLLISION):
            self.sumo_collision_mismatches += 1  # expected for lane-straddling egos (sumo#7496)
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Close SUMO (this process's libsumo simulation, or this env's TraCI ``sumo`` process) and the renderer."""
        if self._sumo_backend is not None:
            self._sumo_backend.close()
        if self.session is not None:
            self.session.close()
        super().close()

    def __deepcopy__(self, memo: dict) -> SumoHighwayEnv:
        """Refused: libsumo holds one simulation per process.

        :param memo: deepcopy's memo
        :raises TypeError: always
        """
        raise TypeError("SumoHighwayEnv cannot be deep-copied: libsumo holds one simulation per process")
