"""The start of an episode's traffic, shared by every backend: what to insert, and where the ego fits in.

* :class:`Placement`: the initial vehicles (Frenet ``s`` and lane, type, size, preferred speed) and the ego's fitted
  start ``(s, speed)``; a backend that simulates elsewhere (SUMO) inserts exactly these.
* :class:`TrafficPlacer`: anything that makes a :class:`Placement` for a road, a requested ego pose and the episode's
  generator. The numpy IDM + MOBIL backend is one (its slot grid, 20 s of IDM + MOBIL warm-up, then the ego fit: the
  gymnasium envs hand it to the SUMO backend so a seed gives both envs the same start); :class:`GridPlacer` is the
  simulator-free one (the slot grid and the ego fit, no warm-up).
* :func:`start_lane_probabilities`: the ego's start-lane distribution from the config's relative weights.
* :func:`fit_ego`: the traffic's safe-gap rule for the ego's start, built on IDM's desired gap
  (:func:`~edsac_envs.traffic.idm.idm_desired_gap`).

Units: m, m/s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from edsac_envs.core.road import Road
from edsac_envs.core.traffic_interface import EgoPose

from .idm import IDMParameters, default_idm_config, idm_desired_gap
from .population import Population, draw_initial_vehicles, shared_traffic_config

__all__ = ["GridPlacer", "Placement", "TrafficPlacer", "fit_ego", "start_lane_probabilities"]

_CLEAR_RADIUS = 60.0
"""Half length of the stretch of a jammed lane cleared for the ego when no gap fits (m)."""
_MARGIN = 10.0
"""Largest margin kept inside a fitting gap on both sides of the ego's start (m)."""
_SPEED_STEP = 0.5
"""Step of the start speeds tried, from the wanted one down (m/s)."""
_DISTANCE_COST = 20.0
"""Start score: speed (m/s) minus the distance from the hint over this length (m)."""


@dataclass
class Placement:
    """The initial traffic of an episode (one entry per vehicle) and the ego's start.

    :param s: centre arc lengths along the road (m)
    :param lane: lane indices (0 = rightmost)
    :param kind: type indices into ``VEHICLE_TYPES``
    :param length: body lengths (m)
    :param width: body widths (m)
    :param v_pref: preferred (desired) speeds (m/s)
    :param ego_start: ``(s (m), speed (m/s))`` at which the ego fits in, or ``None`` for the requested pose
    """

    s: np.ndarray
    lane: np.ndarray
    kind: np.ndarray
    length: np.ndarray
    width: np.ndarray
    v_pref: np.ndarray
    ego_start: tuple[float, float] | None = None

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.s.shape[0])


def start_lane_probabilities(weights: Any, n_lanes: int) -> np.ndarray:
    """Start-lane probabilities from the relative ``start_lane_weights`` (lane 0 = rightmost first).

    :param weights: one non-negative weight per lane, not all zero (any scale: ``[2, 1, 1, 1]`` starts twice as often
        in the rightmost lane as in each other lane)
    :param n_lanes: the road's lane count
    :raises ValueError: naming ``start_lane_weights`` when the length, a sign or the sum is wrong
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n_lanes,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(
            f"start_lane_weights must be {n_lanes} finite non-negative weights (lane 0 first), not all zero; got {weights!r}"
        )
    return w / w.sum()


class TrafficPlacer(Protocol):
    """Makes the initial traffic of an episode (see the module docstring)."""

    def place(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> Placement:
        """The initial vehicles around ``ego`` and the ego's fitted start.

        :param road: the episode's road
        :param ego: the requested ego pose (its lane ``d``, wanted speed, size; ``s`` is the window centre)
        :param rng: the episode's generator; every draw comes from it
        """
        ...


def _fit_in_gaps(
    s_o: np.ndarray,
    v_o: np.ndarray,
    l_o: np.ndarray,
    s_hint: float,
    v_grid: np.ndarray,
    ego_length: float,
    idm: IDMParameters,
    search: float,
) -> tuple[float, float] | None:
    """The best start ``(s, speed)`` among the gaps between the vehicles ``s_o`` (sorted by s), or ``None``.

    :param s_o: the lane's vehicles' arc lengths, sorted (m)
    :param v_o: their speeds (m/s)
    :param l_o: their lengths (m)
    :param s_hint: preferred ego arc length (m)
    :param v_grid: start speeds to try, best first (m/s)
    :param ego_length: the ego's length (m)
    :param idm: the IDM parameters
    :param search: half width of the searched stretch (m)
    """
    acc_max, decel, time_gap, jam, _ = idm
    # Gap j lies between vehicle j - 1 (follower) and vehicle j (leader); the ends are open.
    fs = np.concatenate(([-np.inf], s_o + 0.5 * l_o))  # follower front bumpers
    fv = np.concatenate(([0.0], v_o))
    ls = np.concatenate((s_o - 0.5 * l_o, [np.inf]))  # leader rear bumpers
    lv = np.concatenate((v_o, [0.0]))
    v = v_grid[:, None]
    req_f = idm_desired_gap(v, np.maximum(v - lv[None, :], 0.0), 0.0, acc_max, decel, time_gap, jam)  # (K, gaps)
    req_b = idm_desired_gap(fv, np.maximum(fv[None, :] - v, 0.0), 0.0, acc_max, decel, time_gap, jam)
    lo = fs[None, :] + req_b + 0.5 * ego_length
    hi = ls[None, :] - req_f - 0.5 * ego_length
    lo_w, hi_w = np.maximum(lo, s_hint - search), np.minimum(hi, s_hint + search)
    ok = hi_w >= lo_w
    if not ok.any():
        return None
    margin = np.minimum(_MARGIN, 0.5 * (hi_w - lo_w))
    with np.errstate(invalid="ignore"):
        pos = np.clip(s_hint, lo_w + margin, hi_w - margin)
    score = np.where(ok, v - np.abs(pos - s_hint) / _DISTANCE_COST, -np.inf)
    k, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return float(pos[k, j]), float(v_grid[k])


def fit_ego(
    s: np.ndarray,
    speed: np.ndarray,
    length: np.ndarray,
    s_hint: float,
    v_wanted: float,
    ego_length: float,
    idm: IDMParameters,
    search: float = 100.0,
) -> tuple[float, float, np.ndarray]:
    """A safe start ``(s, speed)`` (m, m/s) for an ego of ``ego_length`` m among the vehicles of its lane near ``s_hint``.

    The traffic's safe-gap rule (IDM's desired gap ``d*(v, dv) = s0 + v T + v max(dv, 0) / (2 sqrt(a b))``, so
    neither the ego nor its new follower starts in IDM's braking regime): the ego's bumper gap to its leader is at
    least ``d*(v, v - v_leader)`` and the follower's gap to the ego at least ``d*(v_f, v_f - v)``. Among the gaps of
    the lane within ``search`` m of ``s_hint``, the start maximises ``v - |s - s_hint| / 20 m`` with ``v`` at most
    ``v_wanted`` (in 0.5 m/s steps), keeping up to 10 m of margin on both sides. If no gap fits (a jammed lane), the
    lane's vehicles within 60 m of ``s_hint`` are to be removed (returned as ``cleared``) and the fit is repeated
    without them; if that fails too, the start is ``(s_hint, 0)``.

    :param s: centre arc lengths of the vehicles in the ego's lane (m), any order
    :param speed: their speeds (m/s)
    :param length: their body lengths (m)
    :param s_hint: preferred centre arc length of the ego (m)
    :param v_wanted: the largest start speed wanted (m/s)
    :param ego_length: the ego's body length (m)
    :param idm: the traffic's IDM parameters (A, B, T, s0; delta unused)
    :param search: half width of the searched stretch of road (m)
    :return: ``(s, speed, cleared)``: the start and the indices into ``s`` of the vehicles the caller must remove
        (empty unless the lane was jammed)
    """
    v_grid = np.arange(max(float(v_wanted), 0.0), -1e-9, -_SPEED_STEP)  # (K,) wanted speed first
    near = np.flatnonzero(np.abs(s - s_hint) < search + 200.0)
    near = near[np.argsort(s[near])]
    cleared = np.zeros(0, dtype=np.int64)
    for attempt in range(2):
        fit = _fit_in_gaps(s[near], speed[near], length[near], s_hint, v_grid, ego_length, idm, search)
        if fit is not None:
            return fit[0], fit[1], cleared
        if attempt == 0:
            jam = np.abs(s[near] - s_hint) < _CLEAR_RADIUS
            cleared, near = near[jam], near[~jam]
    return float(s_hint), 0.0, cleared


class GridPlacer:
    """The simulator-free :class:`TrafficPlacer`: the slot-grid draw, then the ego fitted in with :func:`fit_ego`.

    No warm-up: the vehicles start where the grid put them, at ``min(preferred speed, lane upper limit)``. The fit
    reads these speeds; vehicles it clears from a jammed lane are left out of the placement.

    :param config: the ``traffic`` section (missing keys take :func:`~edsac_envs.traffic.population.shared_traffic_config`'s
        defaults; an ``idm`` section, if any, sets the safe-gap rule's parameters, else the IDM defaults)
    """

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        self.config: dict[str, Any] = {**shared_traffic_config(), **dict(config or {})}
        self.population = Population(self.config)
        self.idm = IDMParameters.from_config({**default_idm_config(), **dict(self.config.get("idm") or {})})

    def place(self, road: Road, ego: EgoPose, rng: np.random.Generator) -> Placement:
        """The slot-grid vehicles around ``ego.s`` and the ego's start in the lane of ``ego.d`` (see the class).

        :param road: the episode's road
        :param ego: the requested ego pose (lane from ``d``, wanted speed, length; ``s`` the window centre)
        :param rng: the episode's generator
        """
        s, lane, kind, length, width, v_pref = draw_initial_vehicles(self.population, self.config, road, ego.s, rng)
        speed = np.minimum(v_pref, road.speed_upper[lane])
        own = np.flatnonzero(lane == int(road.lane_index(ego.d)))
        s_e, v_e, cleared = fit_ego(s[own], speed[own], length[own], ego.s, ego.speed, ego.length, self.idm)
        keep = np.ones(s.shape[0], dtype=bool)
        keep[own[cleared]] = False
        return Placement(s[keep], lane[keep], kind[keep], length[keep], width[keep], v_pref[keep], (s_e, v_e))
