"""Hinted Frenet projection onto the task core's road: exact, and cheaper than :meth:`Road.to_frenet` when each point's
arc length is roughly known (a tracked vehicle's last ``s``). Used by traffic backends that only know world poses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ArcProjector"]


class ArcProjector:
    """Exact vectorised Frenet projection onto a :class:`~edsac_envs.core.road.Road` from a nearby arc-length hint.

    The reference line has piecewise-constant curvature on whole sample intervals, so within one run of equal
    curvature it *is* a circle (or a line) through any of its samples. A point is projected in closed form onto the
    circle of the sample at its hint: with ``(a, l)`` its offset in that sample's tangent frame and ``k`` the
    curvature, ``s = s_i + atan2(k a, 1 - k l) / k`` (``a`` on straights) and
    ``d = (2 l - k (a^2 + l^2)) / (1 + sqrt((1 - k l)^2 + (k a)^2))`` (the rationalised ``1/k - |centre - point|``,
    no cancellation as ``k -> 0``). The result is exact when the foot lies in the hint's curvature run; feet in
    another run (a vehicle crossing a curvature change) get a second closed-form pass from the first foot, and the
    rare ones still inconsistent fall back to :meth:`Road.to_frenet`. Agrees with ``Road.to_frenet`` to ~1e-10 m at
    about a fifth of its cost (a handful of numpy calls instead of four ``to_world`` evaluations plus Newton steps).

    :param road: the road (its samples are read, not copied)
    """

    def __init__(self, road: Any) -> None:
        self.road = road
        self.spacing = float(road.sample_spacing)
        self.last = int(road.s_samples.shape[0]) - 1  # Road._interval clips to [0, last]: the ends extrapolate
        k = road.kappa_samples
        self.kappa = k
        self.inv_kappa = np.where(k != 0.0, 1.0 / np.where(k != 0.0, k, 1.0), 0.0)
        self.s0, self.x0, self.y0 = road.s_samples, road.x_samples, road.y_samples
        self.cos0, self.sin0 = np.cos(road.heading_samples), np.sin(road.heading_samples)
        self.run = np.concatenate(([0], np.cumsum(k[1:] != k[:-1])))  # curvature-run id per sample

    def _index(self, s: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum((s / self.spacing).astype(np.int64), 0), self.last)

    def _circle(self, i: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = self.kappa[i]
        ex, ey = x - self.x0[i], y - self.y0[i]
        c, sn = self.cos0[i], self.sin0[i]
        a = ex * c + ey * sn
        lat = ey * c - ex * sn
        ka, ml = k * a, 1.0 - k * lat
        d = (lat + lat - k * (lat * lat + a * a)) / (1.0 + np.sqrt(ml * ml + ka * ka))
        s = self.s0[i] + np.where(k != 0.0, np.arctan2(ka, ml) * self.inv_kappa[i], a)
        return s, d

    def project(self, x: np.ndarray, y: np.ndarray, hint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` (m) -> Frenet ``(s, d)`` (m), given arc lengths ``hint`` (m) near each point's foot.

        :param x: world x (m), shape (n,)
        :param y: world y (m), shape (n,)
        :param hint: arc lengths (m) near the feet (any finite value works; near ones need a single pass)
        """
        i = self._index(hint)
        s, d = self._circle(i, x, y)
        j = self._index(s)
        bad = (self.run[j] != self.run[i]).nonzero()[0]
        if bad.size:  # the foot lies in another curvature run: project again from there
            jb = j[bad]
            sb, db = self._circle(jb, x[bad], y[bad])
            s[bad], d[bad] = sb, db
            still = bad[self.run[self._index(sb)] != self.run[jb]]
            if still.size:
                s[still], d[still] = self.road.to_frenet(x[still], y[still])
        return s, d
