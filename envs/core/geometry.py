"""Vectorised rotated-box geometry: corners and separating-axis (SAT) overlap tests (m, rad)."""

from __future__ import annotations

import numpy as np

_LON_SIGN = np.array([1.0, 1.0, -1.0, -1.0])
_LAT_SIGN = np.array([1.0, -1.0, -1.0, 1.0])


def box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Corners of rotated rectangles centred at (x, y) (m) with the given heading (rad), shape (n, 4, 2).

    Order: front-left, front-right, rear-right, rear-left.
    """
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    lon = (0.5 * length)[:, None] * _LON_SIGN
    lat = (0.5 * width)[:, None] * _LAT_SIGN
    out = np.empty((x.shape[0], 4, 2))
    out[..., 0] = x[:, None] + lon * c - lat * s
    out[..., 1] = y[:, None] + lon * s + lat * c
    return out


def boxes_overlap_one(
    x0: float,
    y0: float,
    h0: float,
    l0: float,
    w0: float,
    x: np.ndarray,
    y: np.ndarray,
    h: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:
    """Whether the box (x0, y0, h0, l0, w0) overlaps each of n boxes; SAT on the 4 face normals, vectorised.

    Touching boxes (zero-width separation) count as overlapping. Returns a bool array of shape (n,).
    """
    n = x.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    dx, dy = x - x0, y - y0
    # Axes: the reference box's two (shared by all) and each other box's two.
    c0, s0 = np.cos(h0), np.sin(h0)
    c, s = np.cos(h), np.sin(h)
    hl0, hw0 = 0.5 * l0, 0.5 * w0
    hl, hw = 0.5 * length, 0.5 * width
    # Relative angle terms for projecting half-extents of one box on the other's axes.
    cos_rel = np.abs(c * c0 + s * s0)
    sin_rel = np.abs(s * c0 - c * s0)
    # Axis 1, 2: reference box's longitudinal / lateral directions.
    t1 = np.abs(dx * c0 + dy * s0)
    r1 = hl0 + hl * cos_rel + hw * sin_rel
    t2 = np.abs(-dx * s0 + dy * c0)
    r2 = hw0 + hl * sin_rel + hw * cos_rel
    # Axis 3, 4: the other boxes' longitudinal / lateral directions.
    t3 = np.abs(dx * c + dy * s)
    r3 = hl + hl0 * cos_rel + hw0 * sin_rel
    t4 = np.abs(-dx * s + dy * c)
    r4 = hw + hl0 * sin_rel + hw0 * cos_rel
    return (t1 <= r1) & (t2 <= r2) & (t3 <= r3) & (t4 <= r4)
