"""Vehicle types, the draws of new vehicles and the initial population, shared by every traffic backend.

One place for the facts both simulators (numpy IDM + MOBIL and SUMO) must agree on, so a seed gives the same
population on both:

* the backend-agnostic ``traffic`` config section (:func:`shared_traffic_config`, with the declared types of its
  nullable keys in :data:`TRAFFIC_CONFIG_TYPES`); each backend adds its own keys (``traffic.idm`` / ``traffic.mobil``
  for the numpy backend);
* the number of vehicles in the window (:func:`vehicle_count`: ``vehicles_count``, or ``vehicles_density``
  veh/km/lane over the window) and their initial draw (:func:`draw_initial_vehicles`: a jittered slot grid in
  ``[s_ego - window_behind, s_ego + window_ahead]``, trucks on their lanes);
* the type table (``VEHICLE_TYPES`` with uniform length/width ranges per type, trucks capped at 90 km/h);
* the type draw from ``traffic.vehicle_mix`` (one uniform per vehicle searched in the mix's CDF, the same stream as
  ``rng.choice(p=mix)``);
* the preferred (desired) speed, drawn like SUMO's speed distribution: the lane's upper limit times a speed factor
  ``N(speed_factor_mean, speed_factor_std)`` (SUMO's ``speedFactor``/``speedDev``, default N(1, 0.1)), clipped to the
  lane's speed range and to the type's cap. Most of the traffic therefore wants the lane's upper limit or slightly
  less, as on a real motorway, instead of a speed uniform inside the range (which made the paper's traffic ~25 km/h
  too slow). Trucks are allowed on ``truck_lanes`` only; a lane is allowed to a vehicle whose preferred speed reaches
  its lower limit.

Units: m, m/s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from edsac_envs.config import Nullable
from edsac_envs.core.road import Road

__all__ = [
    "TRAFFIC_CONFIG_TYPES",
    "TRUCK",
    "TYPE_LENGTH",
    "TYPE_MAX_SPEED",
    "TYPE_WIDTH",
    "VEHICLE_TYPES",
    "Population",
    "draw_initial_vehicles",
    "shared_traffic_config",
    "vehicle_count",
]

VEHICLE_TYPES: tuple[str, ...] = ("car_small", "car_medium", "car_large", "truck", "motorcycle")
"""Vehicle type names; ``TrafficState.kind`` indexes this tuple."""
TYPE_LENGTH = np.array([[3.6, 4.2], [4.3, 4.9], [4.9, 5.5], [10.0, 16.0], [2.0, 2.3]])
"""Uniform length range per type (m)."""
TYPE_WIDTH = np.array([[1.6, 1.75], [1.75, 1.9], [1.9, 2.05], [2.4, 2.55], [0.7, 0.9]])
"""Uniform width range per type (m)."""
TYPE_MAX_SPEED = np.array([np.inf, np.inf, np.inf, 90.0 / 3.6, np.inf])
"""Cap on the preferred speed per type (m/s): trucks 90 km/h."""
TRUCK = VEHICLE_TYPES.index("truck")


def shared_traffic_config() -> dict[str, Any]:
    """The ``traffic`` config keys every backend reads (units in comments); backends add their own keys to it."""
    return {
        "vehicles_count": None,  # vehicles in the window; when set, overrides vehicles_density
        "vehicles_density": 10.0,  # veh/km/lane (used when vehicles_count is None)
        "window_behind": 250.0,  # m
        "window_ahead": 450.0,  # m
        "vehicle_mix": {"car_small": 0.3, "car_medium": 0.35, "car_large": 0.1, "truck": 0.15, "motorcycle": 0.1},
        "truck_lanes": [0, 1],
        "spawn_gap": 20.0,  # m of free space (bumper to bumper) required at spawn
        "speed_factor_mean": 1.0,  # preferred speed = lane upper limit x N(mean, std), clipped to the lane's range
        "speed_factor_std": 0.1,
        "warmup_time": 20.0,  # s of traffic simulated before the episode starts (no start-up transient)
        "lane_change_duration": [3.0, 5.0],  # s, uniform
    }


TRAFFIC_CONFIG_TYPES: dict[str, Any] = {"vehicles_count": Nullable(int), "vehicles_density": Nullable(float)}
"""Declared types of the nullable keys of :func:`shared_traffic_config` (``edsac_envs.config.merge_config``'s ``types``)."""


def vehicle_count(config: Mapping[str, Any], n_lanes: int) -> int:
    """Number of vehicles in the window: ``vehicles_count``, else ``vehicles_density`` (veh/km/lane) x window x lanes.

    :param config: the ``traffic`` section (types validated by the env's config)
    :param n_lanes: lanes of the road
    :raises ValueError: both keys ``None``, or a negative count
    """
    count, density = config["vehicles_count"], config["vehicles_density"]
    if count is not None:
        n = int(count)
    elif density is None:
        raise ValueError("traffic.vehicles_count and traffic.vehicles_density are both None: set one of them")
    else:
        window_km = (float(config["window_behind"]) + float(config["window_ahead"])) / 1000.0
        n = round(float(density) * window_km * n_lanes)
    if n < 0:
        raise ValueError(f"traffic.vehicles_count must be >= 0, got {n}")
    return n


class Population:
    """Draws of new vehicles (type, size, preferred speed) from a ``traffic`` config section.

    :param config: the ``traffic`` section; reads ``vehicle_mix`` (weights per type name), ``truck_lanes``,
        ``speed_factor_mean`` and ``speed_factor_std`` (dimensionless)
    :raises KeyError: for an unknown type name in ``vehicle_mix``
    :raises ValueError: for negative weights, an all-zero mix or a negative speed-factor std
    """

    mix: np.ndarray
    mix_cdf: np.ndarray
    truck_lanes: tuple[int, ...]
    speed_factor_mean: float
    speed_factor_std: float

    def __init__(self, config: Mapping[str, Any]) -> None:
        mix = config["vehicle_mix"]
        unknown = set(mix) - set(VEHICLE_TYPES)
        if unknown:
            raise KeyError(f"unknown vehicle type(s) in traffic.vehicle_mix: {sorted(unknown)} (known: {VEHICLE_TYPES})")
        p = np.array([float(mix.get(t, 0.0)) for t in VEHICLE_TYPES])
        if np.any(p < 0) or p.sum() <= 0:
            raise ValueError(f"traffic.vehicle_mix weights must be >= 0 with a positive sum, got {dict(mix)}")
        self.mix = p / p.sum()
        self.mix_cdf = np.cumsum(self.mix)
        self.mix_cdf /= self.mix_cdf[-1]
        self.truck_lanes = tuple(int(v) for v in config["truck_lanes"])
        self.speed_factor_mean = float(config["speed_factor_mean"])
        self.speed_factor_std = float(config["speed_factor_std"])
        if self.speed_factor_std < 0.0 or self.speed_factor_mean <= 0.0:
            raise ValueError(
                "traffic.speed_factor_mean must be > 0 and traffic.speed_factor_std >= 0, got "
                f"{self.speed_factor_mean} and {self.speed_factor_std}"
            )

    def draw_kind(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """Types of ``k`` new vehicles (indices into ``VEHICLE_TYPES``), drawn from the mix.

        :param rng: the episode's generator
        :param k: number of vehicles
        """
        return self.mix_cdf.searchsorted(rng.random(k), side="right").astype(np.int64)

    def truck_lane_mask(self, n_lanes: int) -> np.ndarray:
        """(n_lanes,) bool: the lanes trucks may use.

        :param n_lanes: lanes of the road
        """
        ok = np.zeros(n_lanes, dtype=bool)
        ok[[lane for lane in self.truck_lanes if 0 <= lane < n_lanes]] = True
        return ok

    def draw(
        self, rng: np.random.Generator, kind: np.ndarray, lane: np.ndarray, speed_lower: np.ndarray, speed_upper: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length (m), width (m) and preferred speed (m/s) of new vehicles of type ``kind`` entering ``lane``.

        Preferred speed = ``clip(upper[lane] * f, lower[lane], min(upper[lane], type cap))`` with
        ``f ~ N(speed_factor_mean, speed_factor_std)`` (SUMO's speedFactor/speedDev).

        :param rng: the episode's generator
        :param kind: type indices (k,)
        :param lane: lane indices (k,)
        :param speed_lower: lower speed limit per lane (m/s)
        :param speed_upper: upper speed limit per lane (m/s)
        """
        k = kind.shape[0]
        u = rng.random((2, k))
        length = TYPE_LENGTH[kind, 0] + u[0] * (TYPE_LENGTH[kind, 1] - TYPE_LENGTH[kind, 0])
        width = TYPE_WIDTH[kind, 0] + u[1] * (TYPE_WIDTH[kind, 1] - TYPE_WIDTH[kind, 0])
        factor = self.speed_factor_mean + self.speed_factor_std * rng.standard_normal(k)
        lo = speed_lower[lane]
        hi = np.maximum(np.minimum(speed_upper[lane], TYPE_MAX_SPEED[kind]), lo)
        return length, width, np.minimum(np.maximum(speed_upper[lane] * factor, lo), hi)


def draw_initial_vehicles(
    population: Population,
    config: Mapping[str, Any],
    road: Road,
    s_center: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The episode's initial vehicles: :func:`vehicle_count` of them on a jittered slot grid around ``s_center``.

    Slots every ``spawn_gap + 6`` m in every lane of ``[s_center - window_behind, s_center + window_ahead]`` (within
    the road), types drawn from the mix, trucks in random free slots of ``truck_lanes``, the others in random free
    slots, each jittered by up to +-(3 m) along the road; then sizes and preferred speeds (:meth:`Population.draw`).
    Draw order (the RNG stream both backends share): types, slot permutation, jitter, sizes, speed factors.

    :param population: the draws of new vehicles
    :param config: the ``traffic`` section (``vehicles_count`` / ``vehicles_density``, ``window_behind``,
        ``window_ahead`` (m), ``spawn_gap`` (m), ``truck_lanes``)
    :param road: the episode's road
    :param s_center: arc length the window is centred on (m), the ego's
    :param rng: the episode's generator
    :return: centre arc length s (m), lane, kind, length (m), width (m), preferred speed (m/s), one entry per vehicle
    :raises ValueError: the vehicles do not fit in the window's slots
    """
    n = vehicle_count(config, road.n_lanes)
    behind, ahead = float(config["window_behind"]), float(config["window_ahead"])
    spacing = float(config["spawn_gap"]) + 6.0
    n_slots = max(int((behind + ahead) // spacing), 1)
    slot_s = s_center - behind + (np.arange(n_slots) + 0.5) * spacing
    lanes = np.repeat(np.arange(road.n_lanes), n_slots)
    s_all = np.tile(slot_s, road.n_lanes)
    free = np.flatnonzero((s_all > 0.0) & (s_all < road.length))
    kind = population.draw_kind(rng, n)
    order = rng.permutation(free)
    truck_lanes = np.isin(lanes[order], np.asarray(config["truck_lanes"], dtype=np.int64))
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
    s = s_all[slots] + (rng.random(n) - 0.5) * (spacing - float(config["spawn_gap"]))
    length, width, v_pref = population.draw(rng, kind, lane, road.speed_lower, road.speed_upper)
    return s, lane, kind, length, width, v_pref
