"""Vehicle types and the draws of new vehicles, shared by every traffic backend (numpy IDM + MOBIL and SUMO).

One place for the facts both simulators must agree on, so a seed gives the same population on both:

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

__all__ = [
    "TRUCK",
    "TYPE_LENGTH",
    "TYPE_MAX_SPEED",
    "TYPE_WIDTH",
    "VEHICLE_TYPES",
    "Population",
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
        """Types of ``k`` new vehicles (indices into ``VEHICLE_TYPES``), drawn from the mix."""
        return self.mix_cdf.searchsorted(rng.random(k), side="right").astype(np.int64)

    def truck_lane_mask(self, n_lanes: int) -> np.ndarray:
        """(n_lanes,) bool: the lanes trucks may use."""
        ok = np.zeros(n_lanes, dtype=bool)
        ok[[lane for lane in self.truck_lanes if 0 <= lane < n_lanes]] = True
        return ok

    def draw(self, rng: np.random.Generator, kind: np.ndarray, lane: np.ndarray, speed_lower: np.ndarray,
             speed_upper: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
