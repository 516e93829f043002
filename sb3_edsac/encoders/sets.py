"""Shared helpers for set observations: space validation and the canonical nearest-first row order.

The set-observation contract (E-DSAC paper, Sec. II-C: O = {X, x_else}) is a flat ``gymnasium.spaces.Dict`` with

- ``"vehicles"``: ``Box(-inf, inf, (N_max, d1), float32)``, one row per observed vehicle x_i, padded rows zeros;
- ``"mask"``: ``Box(0, 1, (N_max,), float32)``, 1.0 for a real row, 0.0 for padding (a row is real iff mask > 0.5);
- ``"ego"``: ``Box(-inf, inf, (d2,), float32)``, the ego/road vector x_else.

The key names are arguments of every extractor. The canonical order used for nearest-k selection (ESC with
``nearest_k``) and for the fixed-permutation state U_FP (paper eq. of U_FP, the sorting rule o) is lexicographic:

1. real rows before padding;
2. increasing Euclidean distance over the two ``distance_columns`` (default D_long, D_lat, in m);
3. ties broken by the row contents, column 0 first, then column 1, ... (increasing).

Two rows that tie on every key are identical, so the selected/sorted rows depend only on the *set* of real rows:
the result is exactly (bit for bit) invariant to the row order and to where the padding sits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch as th
from gymnasium import spaces

__all__ = ["SetSpaceInfo", "canonical_order", "check_distance_columns", "check_set_space", "gather_rows", "real_mask"]


@dataclass(frozen=True)
class SetSpaceInfo:
    """Sizes read from a set observation space.

    :param n_max: maximum number of rows N_max (vehicles)
    :param d1: features per row (paper: 6)
    :param d2: size of the ego/road vector x_else (paper: 20)
    """

    n_max: int
    d1: int
    d2: int


def _box(observation_space: spaces.Dict, key: str, rank: int, what: str) -> spaces.Box:
    if key not in observation_space.spaces:
        raise ValueError(
            f"Set observation space has no key {key!r} ({what}); keys are {list(observation_space.spaces)}. "
            "Pass the key name to the extractor (vehicles_key / mask_key / ego_key) or wrap a Sequence "
            "observation with sb3_edsac.wrappers.PadSequence."
        )
    space = observation_space.spaces[key]
    if not isinstance(space, spaces.Box):
        raise ValueError(f"Observation key {key!r} ({what}) must be a gymnasium.spaces.Box, got {space!r}")
    if len(space.shape) != rank:
        raise ValueError(f"Observation key {key!r} ({what}) must have rank {rank}, got shape {space.shape}")
    if not np.issubdtype(space.dtype, np.floating):
        raise ValueError(f"Observation key {key!r} ({what}) must have a float dtype, got {space.dtype}")
    return space


def check_set_space(
    observation_space: spaces.Space,
    vehicles_key: str = "vehicles",
    mask_key: str = "mask",
    ego_key: str = "ego",
) -> SetSpaceInfo:
    """Validate a set observation space and return its sizes.

    :param observation_space: the (flat) ``Dict`` observation space
    :param vehicles_key: key of the ``(N_max, d1)`` rows
    :param mask_key: key of the ``(N_max,)`` mask
    :param ego_key: key of the ``(d2,)`` ego/road vector
    :return: the sizes N_max, d1, d2
    :raises ValueError: naming the key and shape when the space breaks the contract
    """
    if not isinstance(observation_space, spaces.Dict):
        raise ValueError(
            f"Set extractors need a gymnasium.spaces.Dict observation space with keys "
            f"{[vehicles_key, mask_key, ego_key]}, got {observation_space!r}"
        )
    keys = (vehicles_key, mask_key, ego_key)
    if len(set(keys)) != 3:
        raise ValueError(f"vehicles_key, mask_key and ego_key must differ, got {keys}")
    extra = [k for k in observation_space.spaces if k not in keys]
    if extra:
        raise ValueError(
            f"Set observation space has unexpected keys {extra}: the extractor reads only {list(keys)}. "
            "Merge extra vectors into the ego key or drop them."
        )
    vehicles = _box(observation_space, vehicles_key, 2, "rows (N_max, d1)")
    mask = _box(observation_space, mask_key, 1, "mask (N_max,)")
    ego = _box(observation_space, ego_key, 1, "ego vector (d2,)")
    n_max, d1 = vehicles.shape
    if mask.shape[0] != n_max:
        raise ValueError(
            f"Observation key {mask_key!r} has shape {mask.shape} but {vehicles_key!r} has shape {vehicles.shape}: "
            f"the mask needs one entry per row, i.e. shape ({n_max},)"
        )
    if n_max < 1 or d1 < 1:
        raise ValueError(f"Observation key {vehicles_key!r} must have a non-empty shape (N_max, d1), got {vehicles.shape}")
    return SetSpaceInfo(n_max=int(n_max), d1=int(d1), d2=int(ego.shape[0]))


def check_distance_columns(distance_columns: Sequence[int], d1: int) -> tuple[int, int]:
    """Validate the two row columns the distance is computed over.

    :param distance_columns: two distinct column indices in ``[0, d1)`` (paper: D_long = 0, D_lat = 1)
    :param d1: features per row
    :return: the columns as a tuple of ints
    """
    cols = tuple(int(c) for c in distance_columns)
    if len(cols) != 2 or cols[0] == cols[1] or not all(0 <= c < d1 for c in cols):
        raise ValueError(f"distance_columns must be two distinct column indices in [0, {d1}), got {tuple(distance_columns)}")
    return cols


def real_mask(mask: th.Tensor) -> th.Tensor:
    """Boolean mask of real rows.

    :param mask: ``(B, N)`` float mask (1 real, 0 padding)
    :return: ``(B, N)`` bool, True where ``mask > 0.5``
    """
    return mask > 0.5


def check_row_scale(row_scale: Sequence[float] | np.ndarray | None, d1: int) -> np.ndarray:
    """The per-column divisors an env applied to the rows (``None`` = physical rows: all ones), validated.

    :param row_scale: ``d1`` positive finite divisors (units of each column, e.g. m, m, m/s, rad, m, m)
    :param d1: features per row
    :raises ValueError: wrong length, non-finite or non-positive entries
    """
    if row_scale is None:
        return np.ones(d1, dtype=np.float32)
    scale = np.asarray(row_scale, dtype=np.float32)
    if scale.shape != (d1,) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ValueError(f"row_scale must be {d1} positive finite divisors (one per row column), got {row_scale!r}")
    return scale


def canonical_order(
    vehicles: th.Tensor, real: th.Tensor, distance_columns: tuple[int, int], distance_scale: tuple[float, float] = (1.0, 1.0)
) -> th.Tensor:
    """Row permutation into the canonical nearest-first order (see the module docstring).

    Implemented as stable sorts from the least to the most significant key (one ``argsort`` per key, on the whole
    batch; d1 + 2 sorts of length N, no per-row loops).

    :param vehicles: ``(B, N, d1)`` rows; padded rows must already be replaced by a fixed value (e.g. zeros)
    :param real: ``(B, N)`` bool, True for real rows
    :param distance_columns: the two columns the Euclidean distance is computed over
    :param distance_scale: factors that turn the two columns into metres (the env's divisors), so the distance is
        physical even when the observation scales D_long and D_lat differently
    :return: ``(B, N)`` long indices: ``vehicles.gather(1, idx)`` is sorted, real rows first
    """
    batch, n, d1 = vehicles.shape
    order = th.arange(n, device=vehicles.device).expand(batch, n)
    c0, c1 = distance_columns
    # Squared Euclidean distance over (D_long, D_lat): same order as the distance, no sqrt needed.
    w0, w1 = (float(w) for w in distance_scale)
    dist2 = (vehicles[..., c0] * w0).square() + (vehicles[..., c1] * w1).square()
    keys = [vehicles[..., c] for c in range(d1 - 1, -1, -1)] + [dist2, (~real).to(vehicles.dtype)]
    for key in keys:  # least significant first; stable sorts make the result lexicographic
        idx = th.argsort(key.gather(1, order), dim=1, stable=True)
        order = order.gather(1, idx)
    return order


def gather_rows(rows: th.Tensor, idx: th.Tensor) -> th.Tensor:
    """Gather rows along dim 1.

    :param rows: ``(B, N, d)``
    :param idx: ``(B, k)`` long row indices
    :return: ``(B, k, d)``
    """
    return rows.gather(1, idx.unsqueeze(-1).expand(-1, -1, rows.shape[-1]))
