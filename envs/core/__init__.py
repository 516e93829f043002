"""The task core shared by every traffic backend: road, ego model, sensors, observation, reward, failures.

Public API (stable; the SUMO env and the evaluation tools build on it):

``Road`` (``edsac_envs.core.road``)
    ``Road(curvature_profile=[(length_m, curvature_1_per_m), ...], n_lanes=4, lane_width=3.75,
    speed_ranges_kmh=((60, 100), (80, 100), (90, 120), (100, 120)))`` or ``Road.generate(rng, length=32000.0,
    min_radius=1500.0)``. The reference line is the road **centre line**; lane 0 = rightmost; d > 0 to the left;
    lane centres at d = -5.625, -1.875, +1.875, +5.625 m. Attributes ``n_lanes``, ``lane_width`` (m), ``length`` (m),
    ``speed_lower`` / ``speed_upper`` (per lane, **m/s**), ``v_max`` (m/s), ``half_width`` (m), ``curvature_profile``.
    Methods ``reference_points(spacing_m) -> (N, 2)`` world xy, ``to_frenet(x, y) -> (s, d)`` and
    ``to_world(s, d) -> (x, y, heading)`` (vectorised), ``heading_at(s)``, ``curvature_at(s)``, ``lane_center(lane)``,
    ``lane_index(d)``, ``speed_range(lane) -> (lo, hi)`` m/s.

``DrivingTask`` (``edsac_envs.core.task``)
    ``task = DrivingTask(road, config)`` with ``config`` = the env config (sections of ``default_task_config()``:
    ``ego``, ``sensors``, ``reward``, ``initial_lanekeep_time``, ``max_observed_vehicles``, ``normalize_observation``,
    ``observation_mode``). Scene: ``task.set_ego(s, d, speed, phi_rel=0, v_y=0, yaw_rate=None, xi=None, acc_x=0,
    acc_y=0, t_lanekeep=None)``; ``task.set_traffic(TrafficState)`` (or ``task.make_traffic(s, d, speed, length,
    width, phi_rel, kind)`` to build one from Frenet poses). Step: ``task.step(action, backend, dt, frames)``
    (clips the action, advances ego + backend). Evaluate: ``res = task.evaluate(rng_or_None, action=None)`` ->
    ``StepResult(observation, reward, terms={speed, smooth, rule, safe}, failure=None|"collision"|"off_road"|
    "lane_change_too_soon")``; pieces: ``observe(rng)``, ``reward_terms(action)``, ``failure()``, ``ego_pose()``.
    ``task.observed`` holds the traffic indices of the observed vehicles (nearest first).

``TrafficState`` / ``EgoPose`` / ``TrafficBackend`` (``edsac_envs.core.traffic_interface``)
    The interface every traffic backend implements: ``backend.reset(road, ego_pose, rng) -> TrafficState`` and
    ``backend.step(ego_pose, dt) -> TrafficState`` (arrays per vehicle: centres x, y (m), heading (rad), speed (m/s),
    length, width (m), ids, kind, optional Frenet s, d (m)). The core imports nothing from ``edsac_envs.traffic``.

Also: ``ACTION_LOW``/``ACTION_HIGH``, ``EgoVehicle``/``VehicleParams`` (dynamic bicycle model), ``SensorModel``/
``SensorConfig``, ``EGO_FEATURES``/``VEHICLE_FEATURES``/``VEHICLE_SCALE``/``EGO_SCALE``, reward functions in
``edsac_envs.core.reward``. Configs are validated with ``edsac_envs.config.merge_config`` (unknown keys -> KeyError).
"""

from edsac_envs.core.observation import EGO_FEATURES, EGO_SCALE, VEHICLE_FEATURES, VEHICLE_SCALE, observation_space
from edsac_envs.core.road import Road
from edsac_envs.core.sensors import SensorConfig, SensorModel
from edsac_envs.core.task import (
    ACTION_HIGH,
    ACTION_LOW,
    COLLISION,
    FAILURES,
    LANE_CHANGE_TOO_SOON,
    OFF_ROAD,
    DrivingTask,
    StepResult,
    default_task_config,
)
from edsac_envs.core.traffic_interface import EgoPose, TrafficBackend, TrafficState
from edsac_envs.core.vehicle import EgoVehicle, VehicleParams

__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "COLLISION",
    "EGO_FEATURES",
    "EGO_SCALE",
    "FAILURES",
    "LANE_CHANGE_TOO_SOON",
    "OFF_ROAD",
    "VEHICLE_FEATURES",
    "VEHICLE_SCALE",
    "DrivingTask",
    "EgoPose",
    "EgoVehicle",
    "Road",
    "SensorConfig",
    "SensorModel",
    "StepResult",
    "TrafficBackend",
    "TrafficState",
    "VehicleParams",
    "default_task_config",
    "observation_space",
]
