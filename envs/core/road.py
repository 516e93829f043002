"""Road geometry of the paper's task: a one-way multi-lane road around a curved reference line (docs/task.md).

The reference line is the road's **centre line** (so lane centres of the default 4 x 3.75 m road sit at
d = -5.625, -1.875, +1.875, +5.625 m, exactly where SUMO's ``netconvert`` puts them with ``spreadType="center"``).
It is a chain of constant-curvature pieces (straights and arcs), given as a curvature profile or generated from a seed.

Conventions (shared by every backend):

* world frame: x east, y north (m); headings counter-clockwise from +x (rad);
* Frenet frame: ``s`` arc length along the reference line from its start (m), ``d`` signed lateral offset,
  **positive to the left** of the driving direction (m);
* lane 0 is the rightmost lane (most negative d), lane ``n_lanes - 1`` the leftmost;
* speeds in m/s (lane speed ranges are given in km/h in the config and converted once here).

Geometry is exact for piecewise-constant curvature: positions are sampled every ``sample_spacing`` metres with the
exact arc formula, and points between samples are evaluated with the chord formula of the sample's curvature.
Piece lengths are rounded to whole samples so no sample interval straddles two pieces.
To keep the Frenet projection unique and cheap the heading may never turn by 90 deg or more from the initial heading
(x grows strictly with s), which any highway-like road satisfies; a profile that violates it raises ``ValueError``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

KMH = 1.0 / 3.6  # km/h -> m/s


def _chord(theta: np.ndarray, kappa: np.ndarray, ds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacement along an arc of curvature ``kappa`` (1/m) and length ``ds`` (m) starting at heading ``theta`` (rad).

    Chord length 2 sin(kappa ds / 2) / kappa = ds sinc(kappa ds / (2 pi)) in numpy's normalised sinc, direction
    theta + kappa ds / 2; well conditioned for kappa -> 0 (straights).
    """
    half = 0.5 * kappa * ds
    chord = ds * np.sinc(half / np.pi)
    direction = theta + half
    return chord * np.cos(direction), chord * np.sin(direction)


class Road:
    """A one-way multi-lane road around a piecewise-constant-curvature reference line (the road centre line).

    :param curvature_profile: sequence of ``(length_m, curvature_per_m)`` pieces; positive curvature turns left
    :param n_lanes: number of lanes
    :param lane_width: lane width (m)
    :param speed_ranges_kmh: per lane ``(lower, upper)`` speed limits in km/h, lane 0 (rightmost) first
    :param sample_spacing: spacing of the stored reference samples (m)
    :param origin: world ``(x, y)`` of the reference line's start (m)
    :param initial_heading: world heading at s = 0 (rad)
    """

    n_lanes: int
    lane_width: float
    length: float
    speed_lower: np.ndarray
    speed_upper: np.ndarray
    v_max: float
    sample_spacing: float
    s_samples: np.ndarray
    x_samples: np.ndarray
    y_samples: np.ndarray
    heading_samples: np.ndarray
    kappa_samples: np.ndarray
    curvature_profile: list[tuple[float, float]]

    def __init__(
        self,
        curvature_profile: Sequence[tuple[float, float]],
        n_lanes: int = 4,
        lane_width: float = 3.75,
        speed_ranges_kmh: Sequence[tuple[float, float]] = ((60, 100), (80, 100), (90, 120), (100, 120)),
        sample_spacing: float = 1.0,
        origin: tuple[float, float] = (0.0, 0.0),
        initial_heading: float = 0.0,
    ) -> None:
        if n_lanes < 1:
            raise ValueError(f"n_lanes must be >= 1, got {n_lanes}")
        if lane_width <= 0:
            raise ValueError(f"lane_width must be > 0, got {lane_width}")
        if len(speed_ranges_kmh) != n_lanes:
            raise ValueError(f"speed_ranges_kmh needs one (lower, upper) pair/lane ({n_lanes}), got {len(speed_ranges_kmh)}")
        ranges = np.asarray(speed_ranges_kmh, dtype=np.float64).reshape(n_lanes, 2)
        if np.any(ranges[:, 0] > ranges[:, 1]) or np.any(ranges < 0):
            raise ValueError(f"speed_ranges_kmh must be 0 <= lower <= upper per lane, got {ranges.tolist()}")
        if not curvature_profile:
            raise ValueError("curvature_profile is empty")
        self.n_lanes = int(n_lanes)
        self.lane_width = float(lane_width)
        self.speed_lower = ranges[:, 0] * KMH
        self.speed_upper = ranges[:, 1] * KMH
        self.v_max = float(self.speed_upper.max())
        self.sample_spacing = float(sample_spacing)

        # Round every piece to whole samples so each sample interval has one curvature (exact geometry).
        counts, kappas = [], []
        for length_m, kappa in curvature_profile:
            n = round(float(length_m) / self.sample_spacing)
            if n > 0:
                counts.append(n)
                kappas.append(float(kappa))
        if not counts:
            raise ValueError("curvature_profile has no piece longer than sample_spacing")
        self.curvature_profile = [(n * self.sample_spacing, k) for n, k in zip(counts, kappas)]
        kappa_int = np.repeat(np.asarray(kappas), counts)  # curvature of interval [s_i, s_i+1)
        n_int = kappa_int.shape[0]
        self.length = n_int * self.sample_spacing
        self.s_samples = np.arange(n_int + 1, dtype=np.float64) * self.sample_spacing
        theta = initial_heading + np.concatenate(([0.0], np.cumsum(kappa_int * self.sample_spacing)))
        if np.any(np.abs(theta - initial_heading) >= math.pi / 2 - 1e-6):
            raise ValueError("curvature_profile turns by 90 deg or more from the initial heading; not supported (see Road)")
        dx, dy = _chord(theta[:-1], kappa_int, np.full(n_int, self.sample_spacing))
        self.x_samples = origin[0] + np.concatenate(([0.0], np.cumsum(dx)))
        self.y_samples = origin[1] + np.concatenate(([0.0], np.cumsum(dy)))
        self.heading_samples = theta
        self.kappa_samples = np.concatenate((kappa_int, kappa_int[-1:]))  # last sample extrapolates the last piece
        # Frenet projection seeds: x along the heading-rotated frame grows strictly with s (|theta - theta0| < 90 deg).
        self._c0, self._s0 = math.cos(initial_heading), math.sin(initial_heading)
        self._xi_samples = (self.x_samples - origin[0]) * self._c0 + (self.y_samples - origin[1]) * self._s0
        self._origin = (float(origin[0]), float(origin[1]))
        # Python-float copies for the scalar per-step projection (frenet_one): list indexing beats numpy scalar access.
        self._samples_py = (
            self.x_samples.tolist(),
            self.y_samples.tolist(),
            self.heading_samples.tolist(),
            self.kappa_samples.tolist(),
        )
        # Largest |kappa ds / 2| of any sample interval: below 1e-3 the chord's sinc is its 2-term Taylor series
        # (error < half^4 / 120 < 1e-14 relative, far below the rounding of world coordinates), cheaper than np.sinc.
        self._small_turn = 0.5 * float(np.abs(kappa_int).max()) * self.sample_spacing < 1e-3

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def generate(
        cls,
        rng: np.random.Generator,
        length: float = 32000.0,
        min_radius: float = 1500.0,
        max_radius: float = 6000.0,
        straight_range: tuple[float, float] = (500.0, 3000.0),
        arc_range: tuple[float, float] = (300.0, 1500.0),
        max_heading_change: float = math.radians(45.0),
        **kwargs: Any,
    ) -> Road:
        """Random highway: alternating straights and arcs (radius in [min_radius, max_radius] m), from ``rng``.

        Arcs that would turn the road more than ``max_heading_change`` (rad) from the initial heading are mirrored,
        so the road never loops back. Remaining keyword arguments go to :class:`Road`.

        :param rng: random generator (the env's seeded ``np_random``)
        :param length: total length (m)
        :param min_radius: smallest arc radius (m), the paper's road has gentle curves (>= 1500 m)
        :param max_radius: largest arc radius (m)
        :param straight_range: uniform range of straight lengths (m)
        :param arc_range: uniform range of arc lengths (m)
        :param max_heading_change: bound on the heading excursion (rad)
        """
        if min_radius <= 0 or max_radius < min_radius:
            raise ValueError(f"need 0 < min_radius <= max_radius, got {min_radius}, {max_radius}")
        profile: list[tuple[float, float]] = []
        total, heading = 0.0, 0.0
        straight = True
        while total < length:
            if straight:
                seg = float(rng.uniform(*straight_range))
                kappa = 0.0
            else:
                seg = float(rng.uniform(*arc_range))
                kappa = float(rng.choice([-1.0, 1.0])) / float(rng.uniform(min_radius, max_radius))
                if abs(heading + kappa * seg) > max_heading_change:
                    kappa = -kappa
                if abs(heading + kappa * seg) > max_heading_change:  # still too much: shorten the arc
                    seg = max(1.0, (max_heading_change - abs(heading)) / abs(kappa))
            seg = min(seg, length - total)
            profile.append((seg, kappa))
            heading += kappa * seg
            total += seg
            straight = not straight
        return cls(profile, **kwargs)

    # ------------------------------------------------------------------ lanes
    @property
    def half_width(self) -> float:
        """Distance from the centre line to either outer road edge (m)."""
        return 0.5 * self.n_lanes * self.lane_width

    def lane_center(self, lane: np.ndarray | int) -> np.ndarray | float:
        """Lateral offset d (m) of the centre of lane ``lane`` (0 = rightmost)."""
        if isinstance(lane, int):  # scalar fast path (per-step ego queries): same arithmetic without numpy overhead
            return (float(lane) - 0.5 * (self.n_lanes - 1)) * self.lane_width
        c = (np.asarray(lane, dtype=np.float64) - 0.5 * (self.n_lanes - 1)) * self.lane_width
        return float(c) if c.ndim == 0 else c

    def lane_index(self, d: np.ndarray | float) -> np.ndarray | int:
        """Lane containing lateral offset ``d`` (m), clipped to [0, n_lanes - 1]."""
        if isinstance(d, float):  # scalar fast path (also numpy float64): same arithmetic without numpy overhead
            return min(max(math.floor(d / self.lane_width + 0.5 * self.n_lanes), 0), self.n_lanes - 1)
        idx = np.floor(np.asarray(d) / self.lane_width + 0.5 * self.n_lanes)
        idx = np.minimum(np.maximum(idx, 0), self.n_lanes - 1).astype(np.int64)
        return int(idx) if idx.ndim == 0 else idx

    # ------------------------------------------------------------------ reference line
    def _interval(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # np.minimum/maximum instead of np.clip: the clip wrapper costs ~6 us per call on this hot path.
        i = np.minimum(np.maximum((s / self.sample_spacing).astype(np.int64), 0), self.s_samples.shape[0] - 1)
        return i, s - self.s_samples[i]

    def heading_at(self, s: np.ndarray | float) -> np.ndarray:
        """World heading of the reference line at arc length ``s`` (rad); extrapolated beyond both ends."""
        s = np.asarray(s, dtype=np.float64)
        i, ds = self._interval(s)
        return self.heading_samples[i] + self.kappa_samples[i] * ds

    def headings_py(self, s_values: Sequence[float]) -> list[float]:
        """:meth:`heading_at` for a few Python floats (rad), in plain Python: numpy's per-call cost dominates there."""
        hs, sp = self._samples_py[2], self.sample_spacing
        ks, last = self._samples_py[3], len(hs) - 1
        out = []
        for s in s_values:
            i = min(max(int(s / sp), 0), last)
            out.append(hs[i] + ks[i] * (s - i * sp))
        return out

    def curvature_at(self, s: np.ndarray | float) -> np.ndarray:
        """Curvature of the reference line at ``s`` (1/m, positive = turning left)."""
        i, _ = self._interval(np.asarray(s, dtype=np.float64))
        return self.kappa_samples[i]

    def to_world(self, s: np.ndarray | float, d: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frenet ``(s, d)`` (m) -> world ``(x, y, heading)`` (m, m, rad); heading is the reference line's at ``s``.

        Vectorised over broadcastable arrays; exact for the piecewise-constant curvature line.
        """
        s = np.asarray(s, dtype=np.float64)
        d = np.asarray(d, dtype=np.float64)
        i, ds = self._interval(s)
        th0 = self.heading_samples[i]
        k = self.kappa_samples[i]
        if self._small_turn:
            half = 0.5 * k * ds
            chord = ds * (1.0 - half * half / 6.0)  # = ds sinc(half / pi) to rounding, see __init__
            direction = th0 + half
            dx, dy = chord * np.cos(direction), chord * np.sin(direction)
        else:
            dx, dy = _chord(th0, k, ds)
        th = th0 + k * ds
        x = self.x_samples[i] + dx - d * np.sin(th)
        y = self.y_samples[i] + dy + d * np.cos(th)
        return x, y, th

    def to_frenet(self, x: np.ndarray | float, y: np.ndarray | float, iterations: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` (m) -> Frenet ``(s, d)`` (m), vectorised.

        Seeds s from the monotone along-road coordinate (binary search), then refines by projecting onto the tangent
        (Newton steps on the curve); converges to sub-micrometre for points within tens of metres of a gentle road.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        xi = (x - self._origin[0]) * self._c0 + (y - self._origin[1]) * self._s0
        j = np.clip(np.searchsorted(self._xi_samples, xi), 1, self._xi_samples.shape[0] - 1)
        s = self.s_samples[j - 1]
        for _ in range(iterations):
            rx, ry, th = self.to_world(s, 0.0)
            ex, ey = x - rx, y - ry
            c, sn = np.cos(th), np.sin(th)
            along = ex * c + ey * sn
            lat = -ex * sn + ey * c
            # Projection onto the osculating circle: ds = along / (1 - kappa lat) to first order.
            s = s + along / (1.0 - self.curvature_at(s) * lat)
        rx, ry, th = self.to_world(s, 0.0)
        d = -(x - rx) * np.sin(th) + (y - ry) * np.cos(th)
        return s, d

    def reference_points(self, spacing_m: float = 10.0) -> np.ndarray:
        """World xy (m) of the reference line every ``spacing_m`` metres, end included; shape (N, 2)."""
        if spacing_m <= 0:
            raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
        s = np.arange(0.0, self.length, spacing_m)
        s = np.append(s, self.length) if s[-1] < self.length - 1e-9 else s
        x, y, _ = self.to_world(s, 0.0)
        return np.stack([x, y], axis=1)

    def speed_range(self, lane: int) -> tuple[float, float]:
        """(lower, upper) speed limits of ``lane`` in m/s."""
        return float(self.speed_lower[lane]), float(self.speed_upper[lane])

    def frenet_one(self, x: float, y: float, s_hint: float, iterations: int = 2) -> tuple[float, float, float]:
        """Scalar Frenet projection near a known arc length ``s_hint`` (m): returns (s, d, road heading at s).

        Pure-Python math for the ego's per-step projection (numpy call overhead dominates for one point).
        """
        s = s_hint
        sp = self.sample_spacing
        xs, ys, hs, ks = self._samples_py
        last = len(xs) - 1
        for it in range(iterations + 1):
            i = min(max(int(s / sp), 0), last)
            ds = s - i * sp
            th0 = hs[i]
            k = ks[i]
            half = 0.5 * k * ds
            chord = ds * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
            rx = xs[i] + chord * math.cos(th0 + half)
            ry = ys[i] + chord * math.sin(th0 + half)
            th = th0 + k * ds
            c, sn = math.cos(th), math.sin(th)
            ex, ey = x - rx, y - ry
            lat = -ex * sn + ey * c
            if it == iterations:
                return s, lat, th
            s = s + (ex * c + ey * sn) / (1.0 - k * lat)
        raise AssertionError("unreachable")
