"""The traffic-backend interface of the task core: what every simulator behind the driving task exchanges with it.

The task core (``edsac_envs.core``) knows nothing about where the surrounding traffic comes from: it consumes a
:class:`TrafficState` (plain arrays, one entry per vehicle) and hands the ego pose (:class:`EgoPose`) back to the
backend so traffic can react to it. The interface lives in the core, so the layers are one-way: the traffic backends
(``edsac_envs.traffic``: the vectorised numpy IDM + MOBIL model in ``idm_mobil``, SUMO through libsumo in ``sumo``)
import it and the core imports nothing of theirs.

Units: metres, seconds, radians, m/s. World frame: x east, y north, heading counter-clockwise from +x.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np
from edsac_envs.core.road import Road

__all__ = ["EgoPose", "TrafficBackend", "TrafficState"]


@dataclass
class TrafficState:
    """Surrounding vehicles as arrays of equal length ``n`` (the ego is not included).

    :param x: world x of each vehicle's geometric centre (m)
    :param y: world y of each vehicle's geometric centre (m)
    :param heading: world heading (rad, counter-clockwise from +x)
    :param speed: longitudinal speed (m/s)
    :param length: body length (m)
    :param width: body width (m)
    :param ids: stable integer id per vehicle (for tracking across steps; recycled vehicles get new ids)
    :param kind: vehicle type index per vehicle (backend-defined, see the backend's ``VEHICLE_TYPES``)
    :param s: optional Frenet arc length of each centre along the road reference line (m); backends that simulate in
        Frenet coordinates pass it so the task core skips the projection, others leave it ``None``
    :param d: optional Frenet lateral offset of each centre (m, positive to the left); ``None`` together with ``s``
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    s: np.ndarray | None = None
    d: np.ndarray | None = None

    def __len__(self) -> int:
        """Number of vehicles ``n``."""
        return int(self.x.shape[0])

    @classmethod
    def empty(cls) -> TrafficState:
        """A state with no vehicle (all arrays of length 0, no Frenet arrays)."""
        z = np.zeros(0, dtype=np.float64)
        return cls(z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64))


@dataclass
class EgoPose:
    """What a backend needs to know about the ego to let traffic react to it.

    :param x: world x of the ego's geometric centre (m)
    :param y: world y of the ego's geometric centre (m)
    :param heading: world heading (rad)
    :param speed: longitudinal speed (m/s)
    :param length: body length (m)
    :param width: body width (m)
    :param s: arc length of the ego along the road reference line (m)
    :param d: signed lateral offset from the reference line (m, positive to the left)
    """

    x: float
    y: float
    heading: float
    speed: float
    length: float
    width: float
    s: float
    d: float


class TrafficBackend(abc.ABC):
    """A simulator of the vehicles around the ego.

    Life cycle: ``reset`` once per episode, then ``step`` once per env step, ``close`` at the end.
    All randomness must come from the generator passed to ``reset`` so that a seed fixes an episode.
    """

    @abc.abstractmethod
    def reset(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> TrafficState:
        """Start a new episode around the ego and return the initial traffic.

        :param road: the episode's road (Frenet frame of every position)
        :param ego: the ego's requested initial pose
        :param rng: the env's generator; every random draw of the traffic must come from it
        """

    @abc.abstractmethod
    def step(self, ego: EgoPose, dt: float) -> TrafficState:
        """Advance the traffic by ``dt`` seconds given the ego's new pose and return the new traffic.

        :param ego: the ego's pose after its own step
        :param dt: time step (s)
        """

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release simulator resources (processes, files)."""
