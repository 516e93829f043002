"""Sensor model: 360 deg lidar + forward camera, angular-interval occlusion, Gaussian feature noise (paper Sec. IV-B).

* A vehicle is *in range* when its centre lies within ``lidar_range`` of the sensor origin (any bearing), or within
  ``camera_range`` and inside the camera's horizontal field of view ``camera_fov_deg`` (centred on the ego heading).
* It is *observed* when in range and not **fully** occluded: its angular interval seen from the sensor origin (spanned
  by its 4 corners) is not covered by the union of the angular intervals of vehicles whose centres are nearer.
  Partially visible vehicles are observed. The sensor origin is the ego's geometric centre plus
  ``origin_offset`` metres forward along its heading (default 0).
* Noise: zero-mean Gaussian on the 6 features of each observed vehicle with standard deviations ``noise_std``
  (REFERENCE.md sec. 1 reads the paper's diag(0.14, 0.14, 0.15, 1, 0.05, 0.05) as variances, the heading one in deg^2:
  std = 0.374 m, 0.374 m, 0.387 m/s, 1 deg, 0.224 m, 0.224 m), drawn from the env's seeded generator.

Everything is vectorised: no per-vehicle Python loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from edsac_envs.core.geometry import box_corners

DEFAULT_NOISE_STD: tuple[float, ...] = (
    math.sqrt(0.14), math.sqrt(0.14), math.sqrt(0.15), math.radians(1.0), math.sqrt(0.05), math.sqrt(0.05),
)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi) (rad)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@dataclass
class SensorConfig:
    """Perception settings.

    :param lidar_range: lidar range (m), 360 deg
    :param camera_range: camera range (m)
    :param camera_fov_deg: camera horizontal field of view (deg), centred on the ego heading
    :param occlusion: whether nearer vehicles hide farther ones
    :param noise: whether Gaussian noise is added to the observed features
    :param noise_std: per-feature noise std (m, m, m/s, rad, m, m)
    :param origin_offset: sensor origin ahead of the ego's centre along its heading (m)
    """

    lidar_range: float = 80.0
    camera_range: float = 100.0
    camera_fov_deg: float = 38.0
    occlusion: bool = True
    noise: bool = True
    noise_std: tuple[float, ...] = field(default_factory=lambda: DEFAULT_NOISE_STD)
    origin_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.lidar_range < 0 or self.camera_range < 0:
            raise ValueError(f"sensor ranges must be >= 0, got lidar {self.lidar_range}, camera {self.camera_range}")
        if not 0 <= self.camera_fov_deg <= 360:
            raise ValueError(f"camera_fov_deg must be in [0, 360], got {self.camera_fov_deg}")
        if len(self.noise_std) != 6 or any(s < 0 for s in self.noise_std):
            raise ValueError(f"noise_std needs 6 non-negative values, got {self.noise_std}")

    @property
    def max_range(self) -> float:
        """Largest distance at which anything can be seen (m)."""
        return max(self.lidar_range, self.camera_range)


class SensorModel:
    """Which vehicles the ego perceives.

    :param config: perception settings
    """

    config: SensorConfig

    def __init__(self, config: SensorConfig | None = None) -> None:
        self.config = config or SensorConfig()

    def origin(self, ex: float, ey: float, ephi: float) -> tuple[float, float]:
        """Sensor origin in world coordinates (m)."""
        off = self.config.origin_offset
        return ex + off * math.cos(ephi), ey + off * math.sin(ephi)

    def detect(
        self,
        ex: float, ey: float, ephi: float,
        x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the observed vehicles and the distances of all vehicles from the sensor origin.

        :param ex: ego x (m)
        :param ey: ego y (m)
        :param ephi: ego heading (rad)
        :param x: vehicle centres x (m), shape (n,)
        :param y: vehicle centres y (m)
        :param heading: vehicle headings (rad)
        :param length: vehicle lengths (m)
        :param width: vehicle widths (m)
        :return: (observed indices into the n vehicles, sorted nearest first; distances (m) of all n)
        """
        cfg = self.config
        ox, oy = self.origin(ex, ey, ephi)
        dx, dy = x - ox, y - oy
        dist = np.hypot(dx, dy)
        near = np.flatnonzero(dist <= cfg.max_range)
        if near.size == 0:
            return near, dist
        dn = dist[near]
        bearing = np.arctan2(dy[near], dx[near])
        in_range = dn <= cfg.lidar_range
        if cfg.camera_range > 0 and cfg.camera_fov_deg > 0:
            rel = np.abs(wrap_angle(bearing - ephi))
            in_range |= (dn <= cfg.camera_range) & (rel <= 0.5 * math.radians(cfg.camera_fov_deg))
        if cfg.occlusion and near.size > 1:
            visible = ~self._occluded(ox, oy, dn, bearing, x[near], y[near], heading[near], length[near], width[near])
            in_range &= visible
        obs = near[in_range]
        return obs[np.argsort(dist[obs], kind="stable")], dist

    @staticmethod
    def _occluded(
        ox: float, oy: float, dist: np.ndarray, bearing: np.ndarray,
        x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray,
    ) -> np.ndarray:
        """For each of k vehicles: is its angular interval covered by the union of nearer vehicles' intervals?"""
        corners = box_corners(x, y, heading, length, width)  # (k, 4, 2)
        ang = np.arctan2(corners[..., 1] - oy, corners[..., 0] - ox)
        rel = wrap_angle(ang - bearing[:, None])
        lo, hi = rel.min(axis=1), rel.max(axis=1)  # own interval relative to own centre bearing
        # Row j = target, column i = potential blocker; blocker interval in the target's bearing frame.
        off = wrap_angle(bearing[None, :] - bearing[:, None])
        blo = off + lo[None, :]
        bhi = off + hi[None, :]
        valid = (dist[None, :] < dist[:, None]) & (bhi > lo[:, None]) & (blo < hi[:, None])
        occluded = np.zeros(dist.shape[0], dtype=bool)
        # Fast paths: no nearer overlapping vehicle -> visible; one nearer vehicle covering it all -> hidden.
        full = (valid & (blo <= lo[:, None]) & (bhi >= hi[:, None])).any(axis=1)
        occluded |= full
        rows = np.flatnonzero(~full & (valid.sum(axis=1) > 1))
        if rows.size == 0:
            return occluded
        # Remaining rows: union of several partial shadows (sort the intervals by their start, scan the reach).
        valid, blo, bhi, lo, hi = valid[rows], blo[rows], bhi[rows], lo[rows], hi[rows]
        blo = np.where(valid, blo, np.inf)
        bhi = np.where(valid, bhi, -np.inf)
        order = np.argsort(blo, axis=1)
        blo = np.take_along_axis(blo, order, axis=1)
        bhi = np.take_along_axis(bhi, order, axis=1)
        cum = np.maximum.accumulate(bhi, axis=1)
        prev = np.concatenate([np.full((cum.shape[0], 1), -np.inf), cum[:, :-1]], axis=1)
        reach = np.maximum(lo[:, None], prev)  # covered up to here before interval k (if no earlier gap)
        gap = np.isfinite(blo) & (blo > reach) & (reach < hi[:, None])
        occluded[rows] = ~gap.any(axis=1) & (np.maximum(lo, cum[:, -1]) >= hi)
        return occluded
