"""Sensor model: 360 deg lidar + forward camera, angular-interval occlusion, Gaussian feature noise (paper Sec. IV-B).

* A vehicle is *in range* when its centre lies within ``lidar_range`` of the sensor origin (any bearing), or within
  ``camera_range`` and inside the camera's horizontal field of view ``camera_fov_deg`` (centred on the ego heading).
* It is *observed* when in range and not **fully** occluded: its angular interval seen from the sensor origin (spanned
  by its 4 corners) is not covered by the union of the angular intervals of vehicles whose centres are nearer.
  Partially visible vehicles are observed. The sensor origin is the ego's geometric centre plus
  ``origin_offset`` metres forward along its heading (default 0).
* Noise: zero-mean Gaussian on the 6 features of each observed vehicle with standard deviations ``noise_std``
  (docs/interpretations.md reads the paper's diag(0.14, 0.14, 0.15, 1, 0.05, 0.05) as variances, the heading one in deg^2:
  std = 0.374 m, 0.374 m, 0.387 m/s, 1 deg, 0.224 m, 0.224 m), drawn from the env's seeded generator.

Everything is vectorised: no per-vehicle Python loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import overload

import numpy as np

_LON_SIGN = np.array([1.0, 1.0, -1.0, -1.0])  # box corners: front-left, front-right, rear-right, rear-left
_LAT_SIGN = np.array([1.0, -1.0, -1.0, 1.0])
DEFAULT_NOISE_STD: tuple[float, ...] = (
    math.sqrt(0.14),
    math.sqrt(0.14),
    math.sqrt(0.15),
    math.radians(1.0),
    math.sqrt(0.05),
    math.sqrt(0.05),
)


@overload
def wrap_angle(a: float) -> float: ...


@overload
def wrap_angle(a: np.ndarray) -> np.ndarray: ...


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi) (rad).

    :param a: angles (rad), an array or a scalar (the result has the same kind)
    """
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
        """Sensor origin in world coordinates (m).

        :param ex: ego centre x (m)
        :param ey: ego centre y (m)
        :param ephi: ego heading (rad)
        """
        off = self.config.origin_offset
        return ex + off * math.cos(ephi), ey + off * math.sin(ephi)

    def detect(
        self,
        ex: float,
        ey: float,
        ephi: float,
        x: np.ndarray,
        y: np.ndarray,
        heading: np.ndarray,
        length: np.ndarray,
        width: np.ndarray,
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
        # One cheap prefilter: everything below only sees the k vehicles within the largest range (k << n).
        near = (dist <= cfg.max_range).nonzero()[0]
        if near.size == 0:
            return near, dist
        # Nearest first now: the output order (a stable sort, so ties keep the index order), kept by the masks below.
        near = near[dist[near].argsort(kind="stable")]  # ndarray methods skip the np.* wrappers
        dn = dist[near]
        bearing = np.arctan2(dy[near], dx[near])
        in_range = dn <= cfg.lidar_range
        if cfg.camera_range > 0 and cfg.camera_fov_deg > 0:
            rel = np.abs(wrap_angle(bearing - ephi))
            in_range |= (dn <= cfg.camera_range) & (rel <= 0.5 * math.radians(cfg.camera_fov_deg))
        if cfg.occlusion and near.size > 1:
            in_range &= ~self._occluded(dn, bearing, heading[near], length[near], width[near])
        return near[in_range], dist

    @staticmethod
    def _occluded(
        dist: np.ndarray, bearing: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray
    ) -> np.ndarray:
        """For each of k vehicles: is its angular interval covered by the union of nearer vehicles' intervals?

        :param dist: centre distances from the sensor origin (m), shape (k,)
        :param bearing: centre bearings from the sensor origin (rad, world frame)
        :param heading: headings (rad)
        :param length: box lengths (m)
        :param width: box widths (m)
        """
        # Own interval [lo, hi] relative to the centre bearing, from the 4 corners in the bearing-aligned frame (the
        # centre at (dist, 0)): atan2 there is the corner's angle from the centre ray, so no wrapping is needed.
        alpha = heading - bearing
        ca, sa = np.cos(alpha)[:, None], np.sin(alpha)[:, None]
        lon = (0.5 * length)[:, None] * _LON_SIGN
        lat = (0.5 * width)[:, None] * _LAT_SIGN
        rel = np.arctan2(lon * sa + lat * ca, lon * ca - lat * sa + dist[:, None])
        rel.sort(axis=1)  # one call for min and max
        lo, hi = rel[:, 0], rel[:, -1]
        # Row j = target, column i = potential blocker; blocker interval in the target's bearing frame. Non-blockers
        # (not nearer, no overlap; the diagonal always) get the empty interval [+inf, -inf].
        off = wrap_angle(bearing[None, :] - bearing[:, None])
        blo = off + lo[None, :]
        bhi = off + hi[None, :]
        valid = (dist[None, :] < dist[:, None]) & (bhi > lo[:, None]) & (blo < hi[:, None])
        blo = np.where(valid, blo, np.inf)
        bhi = np.where(valid, bhi, -np.inf)
        # Union of the shadows per row: sort by start, scan the covered reach. A gap is an interval starting beyond the
        # reach while the reach is short of hi; the empty intervals sort last, so a row whose shadows end before hi
        # always shows a gap there (the diagonal guarantees at least one).
        k = dist.shape[0]
        flat = blo.argsort(axis=1) + np.arange(0, k * k, k)[:, None]
        blo = blo.ravel()[flat]
        cum = np.maximum.accumulate(bhi.ravel()[flat], axis=1)
        reach = np.empty_like(cum)
        reach[:, 0] = -np.inf
        reach[:, 1:] = cum[:, :-1]
        reach = np.maximum(reach, lo[:, None])  # covered up to here before interval k (if no earlier gap)
        return ~((blo > reach) & (reach < hi[:, None])).any(axis=1)
