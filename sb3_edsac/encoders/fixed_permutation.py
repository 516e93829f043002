"""Fixed-permutation state U_FP, the paper's DSAC baseline (Sec. II-C, eq. of U_FP, and Sec. V: nearest 6 vehicles).

U_FP(O) = [x_o(1)^T, ..., x_o(k)^T, x_else^T]^T with o the sorting rule "increasing distance to the ego".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_edsac.encoders.sets import (
    canonical_order,
    check_distance_columns,
    check_row_scale,
    check_set_space,
    gather_rows,
    real_mask,
)

__all__ = ["DEFAULT_VIRTUAL_DISTANCE", "FixedPermutationExtractor", "default_virtual_vehicle"]

# Where the default virtual vehicle sits (m, along distance_columns[0] = D_long): the paper's farthest perception
# range (camera, 100 m ahead), so it is never closer than a real, observed vehicle.
DEFAULT_VIRTUAL_DISTANCE = 100.0


def default_virtual_vehicle(d1: int, distance_columns: Sequence[int] = (0, 1)) -> np.ndarray:
    """The default virtual-vehicle row used to fill missing slots of U_FP.

    The paper fills a fixed-size state "by adding virtual vehicles" (Sec. I) without giving one; we read it as a
    vehicle that does not interact with the ego: ``DEFAULT_VIRTUAL_DISTANCE`` = 100 m straight ahead
    (D_long = 100, D_lat = 0), at the ego's speed (v_other - v_ego = 0), aligned with its lane (Phi = 0) and, for
    the paper's layout, zero length and width (which also marks the row as virtual). In general: zeros everywhere
    except ``distance_columns[0]`` = 100.

    :param d1: features per row
    :param distance_columns: the distance columns; the first one gets the distance
    :return: ``(d1,)`` float32 row
    """
    row = np.zeros(d1, dtype=np.float32)
    row[int(distance_columns[0])] = DEFAULT_VIRTUAL_DISTANCE
    return row


class FixedPermutationExtractor(BaseFeaturesExtractor):
    """U_FP: the k nearest real rows sorted by increasing distance, flattened, then ``ego``.

    Sorting happens in torch on the batch (:func:`sb3_edsac.encoders.sets.canonical_order`): increasing Euclidean
    distance over ``distance_columns``, ties broken lexicographically by the row contents (column 0 first). Two rows
    tied on every key are identical, so the output depends only on the set of real rows: it is exactly invariant to
    the row order, to where the padding sits and to the contents of padded rows. Slots beyond the number of real
    rows are filled with ``virtual_vehicle`` (default :func:`default_virtual_vehicle`).

    Observations that divide the row features by constants (``edsac_envs``: ``VEHICLE_SCALE``, D_long by 50 m and
    D_lat by 3.75 m) pass those divisors as ``row_scale``: the distance is then computed in metres and the virtual
    vehicle (given in physical units) is divided by them, so it sits 100 m ahead and not 5 km away.

    Output: ``(B, k * d1 + d2)`` = ``[x_o(1), ..., x_o(k), x_else]``.

    :param observation_space: flat ``Dict`` set observation space
    :param k: number of vehicles in the state (paper: 6); may exceed N_max (the extra slots are virtual)
    :param distance_columns: the two row columns (m) the distance is computed over (paper: D_long, D_lat)
    :param virtual_vehicle: ``d1`` values of the fill row in physical units (rows times ``row_scale``); None for
        :func:`default_virtual_vehicle`
    :param row_scale: the ``d1`` divisors the observation applied to each row column (None: the rows are physical)
    :param vehicles_key: observation key of the rows
    :param mask_key: observation key of the mask
    :param ego_key: observation key of the ego/road vector
    """

    n_max: int
    d1: int
    d2: int
    k: int
    distance_columns: tuple[int, int]
    vehicles_key: str
    mask_key: str
    ego_key: str
    virtual_vehicle: th.Tensor
    distance_scale: tuple[float, float]

    def __init__(
        self,
        observation_space: spaces.Dict,
        k: int = 6,
        distance_columns: Sequence[int] = (0, 1),
        virtual_vehicle: Sequence[float] | np.ndarray | None = None,
        row_scale: Sequence[float] | np.ndarray | None = None,
        vehicles_key: str = "vehicles",
        mask_key: str = "mask",
        ego_key: str = "ego",
    ) -> None:
        info = check_set_space(observation_space, vehicles_key, mask_key, ego_key)
        if isinstance(k, bool) or int(k) != k or k < 1:
            raise ValueError(f"k must be a positive int, got {k!r}")
        k = int(k)
        super().__init__(observation_space, features_dim=k * info.d1 + info.d2)
        self.n_max, self.d1, self.d2, self.k = info.n_max, info.d1, info.d2, k
        self.distance_columns = check_distance_columns(distance_columns, info.d1)
        self.vehicles_key, self.mask_key, self.ego_key = vehicles_key, mask_key, ego_key
        if virtual_vehicle is None:
            row = default_virtual_vehicle(info.d1, self.distance_columns)
        else:
            row = np.asarray(virtual_vehicle, dtype=np.float32)
            if row.shape != (info.d1,) or not np.all(np.isfinite(row)):
                raise ValueError(f"virtual_vehicle must be {info.d1} finite values (one row), got {virtual_vehicle!r}")
        scale = check_row_scale(row_scale, info.d1)
        self.distance_scale = (float(scale[self.distance_columns[0]]), float(scale[self.distance_columns[1]]))
        # A buffer (in observation units), so it follows .to(device) and is saved with the policy.
        self.register_buffer("virtual_vehicle", th.as_tensor(row / scale))

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        """Compute U_FP.

        :param observations: ``vehicles`` ``(B, N_max, d1)``, ``mask`` ``(B, N_max)``, ``ego`` ``(B, d2)``
        :return: ``(B, k * d1 + d2)`` features
        """
        real = real_mask(observations[self.mask_key])
        rows = th.where(real.unsqueeze(-1), observations[self.vehicles_key], 0.0)
        take = min(self.k, self.n_max)
        # Sorting rule o: nearest first (in metres).
        idx = canonical_order(rows, real, self.distance_columns, self.distance_scale)[:, :take]
        rows, real = gather_rows(rows, idx), real.gather(1, idx)
        rows = th.where(real.unsqueeze(-1), rows, self.virtual_vehicle.to(rows.dtype))
        if take < self.k:  # more slots than rows: the rest are virtual
            pad = self.virtual_vehicle.to(rows.dtype).expand(rows.shape[0], self.k - take, self.d1)
            rows = th.cat([rows, pad], dim=1)
        return th.cat([rows.flatten(1), observations[self.ego_key]], dim=1)  # U_FP = [x_o(1), ..., x_o(k), x_else]
