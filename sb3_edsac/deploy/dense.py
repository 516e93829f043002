"""Export-friendly copies of the trained set encoders: the same function with dense ops the ONNX exporter supports.

Why the encoders are re-expressed: the training ESC runs h on the real rows only (``nonzero`` + ``index_add``) and
nearest-k / fixed-permutation selection uses stable sorts, which the ONNX exporter does not support. The dense
encoders compute the same function with export-friendly ops: h on every row, masked pooling, and the canonical
nearest-first order (:func:`sb3_edsac.encoders.sets.canonical_order`) as pairwise lexicographic ranks (ties by row
index, as the stable sorts), one-hot gathers for U_FP; the ESC sum is accumulated row by row in index order, as
``index_add`` does, so a traced module reproduces ``model.predict`` bit for bit.

Every encoder maps ``(vehicles, mask, ego) -> features``; :func:`dense_encoder` picks the copy for a trained extractor.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import torch as th
from torch import nn

from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor

__all__ = ["DenseESC", "DenseFixedPermutation", "DictExtractor", "canonical_ranks", "dense_encoder"]


def canonical_ranks(
    rows: th.Tensor, real: th.Tensor, distance_columns: tuple[int, int], distance_scale: tuple[float, float] = (1.0, 1.0)
) -> th.Tensor:
    """Position of every row in the canonical order, via pairwise lexicographic comparison (no sort, ONNX-friendly).

    Same order as :func:`sb3_edsac.encoders.sets.canonical_order`: real rows first, then squared distance over the
    ``distance_columns``, then columns 0..d1-1, then the original index (what the stable sorts keep).

    :param rows: ``(B, N, d1)`` rows with padded rows already zeroed
    :param real: ``(B, N)`` bool
    :param distance_columns: the two distance columns
    :param distance_scale: factors turning the two columns into metres (as in ``canonical_order``)
    :return: ``(B, N)`` long ranks (a permutation of 0..N-1 per batch row)
    """
    n = rows.shape[1]
    c0, c1 = distance_columns
    w0, w1 = distance_scale
    dist2 = (rows[..., c0] * w0).square() + (rows[..., c1] * w1).square()
    keys = [(~real).to(rows.dtype), dist2] + [rows[..., c] for c in range(rows.shape[2])]  # most significant first
    idx = th.arange(n, device=rows.device)
    before = (idx.unsqueeze(1) < idx.unsqueeze(0)).unsqueeze(0)  # before[b, j, i]: j precedes i; ties -> index
    for key in reversed(keys):  # least significant first
        kj, ki = key.unsqueeze(2), key.unsqueeze(1)
        before = (kj < ki) | ((kj == ki) & before)
    return before.to(th.long).sum(dim=1)


def _pair(values: Sequence[float]) -> tuple[float, float]:
    """Two floats from a two-element sequence.

    :param values: the two values
    :return: them as a tuple of floats
    """
    first, second = values
    return float(first), float(second)


class DenseESC(nn.Module):
    """ESC (paper eq. of U_ESC) with dense masked ops: ``[pool_{x in X} h(x), x_else]``.

    :param extractor: a trained :class:`sb3_edsac.encoders.ESCExtractor` (its feature net is copied)
    """

    h: nn.Module

    def __init__(self, extractor: ESCExtractor) -> None:
        super().__init__()
        self.h = copy.deepcopy(extractor.h)
        self.pooling = str(extractor.pooling)
        self.nearest_k = -1 if extractor.nearest_k is None else int(extractor.nearest_k)
        c0, c1 = extractor.distance_columns
        self.distance_columns = (int(c0), int(c1))
        # extractors saved before distance_scale existed rank by the raw columns
        self.distance_scale = _pair(getattr(extractor, "distance_scale", (1.0, 1.0)))

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        """Features ``(B, d3 + d2)`` of a batch of set observations.

        :param vehicles: ``(B, N_max, d1)`` rows
        :param mask: ``(B, N_max)``, a row is real iff > 0.5
        :param ego: ``(B, d2)`` ego/road vector
        :return: ``[pooled h(x), ego]``
        """
        real = mask > 0.5
        rows = th.where(real.unsqueeze(-1), vehicles, th.zeros_like(vehicles))
        if self.nearest_k > 0:  # E-DSAC (M = k): pooling is order-free, so only the set of the k nearest matters
            real = real & (canonical_ranks(rows, real, self.distance_columns, self.distance_scale) < self.nearest_k)
        enc = self.h(rows)  # (B, N, d3)
        keep = real.unsqueeze(-1)
        if self.pooling == "max":
            pooled = th.where(keep, enc, th.full_like(enc, -th.inf)).amax(dim=1)
            x_set = th.where(real.any(dim=1, keepdim=True), pooled, th.zeros_like(pooled))
        else:
            # x_set = sum_x h(x; phi), accumulated row by row in index order like the training ESC's index_add (padded
            # rows add exact zeros), so the float rounding matches it instead of a tree reduction's.
            masked = th.where(keep, enc, th.zeros_like(enc))
            x_set = masked[:, 0]
            for j in range(1, masked.shape[1]):
                x_set = x_set + masked[:, j]
            if self.pooling == "mean":
                x_set = x_set / real.sum(dim=1, keepdim=True).clamp(min=1).to(x_set.dtype)
        return th.cat([x_set, ego], dim=1)


class DenseFixedPermutation(nn.Module):
    """U_FP (paper eq. of U_FP) with ranks and a one-hot gather instead of sorts.

    :param extractor: a :class:`sb3_edsac.encoders.FixedPermutationExtractor`
    """

    virtual_vehicle: th.Tensor

    def __init__(self, extractor: FixedPermutationExtractor) -> None:
        super().__init__()
        self.k = int(extractor.k)
        c0, c1 = extractor.distance_columns
        self.distance_columns = (int(c0), int(c1))
        self.distance_scale = _pair(extractor.distance_scale)
        self.register_buffer("virtual_vehicle", extractor.virtual_vehicle.detach().clone())

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        """Features ``(B, k d1 + d2)``: the k nearest rows in canonical order (virtual rows fill the rest), then ego.

        :param vehicles: ``(B, N_max, d1)`` rows
        :param mask: ``(B, N_max)``, a row is real iff > 0.5
        :param ego: ``(B, d2)`` ego/road vector
        :return: ``[x_1, ..., x_k, ego]`` flattened
        """
        real = mask > 0.5
        rows = th.where(real.unsqueeze(-1), vehicles, th.zeros_like(vehicles))
        ranks = canonical_ranks(rows, real, self.distance_columns, self.distance_scale)  # (B, N)
        slots = th.arange(self.k, device=rows.device)
        onehot = (ranks.unsqueeze(1) == slots.view(1, -1, 1)) & real.unsqueeze(1)  # (B, k, N)
        taken = onehot.any(dim=2, keepdim=True)  # (B, k, 1): slot filled by a real row
        picked = th.matmul(onehot.to(rows.dtype), rows)  # exactly one nonzero term per filled slot
        out = th.where(taken, picked, self.virtual_vehicle.to(rows.dtype).expand_as(picked))
        return th.cat([out.flatten(1), ego], dim=1)


class DictExtractor(nn.Module):
    """Any other extractor that reads the observation dict (e.g. SB3's CombinedExtractor); traced as it is.

    :param extractor: the trained extractor (copied)
    :param keys: observation keys of the ``vehicles``, ``mask`` and ``ego`` inputs, in that order
    """

    extractor: nn.Module

    def __init__(self, extractor: nn.Module, keys: Sequence[str]) -> None:
        super().__init__()
        self.extractor = copy.deepcopy(extractor)
        self.keys = tuple(keys)

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        """The extractor's features of the observation dict built from the three inputs.

        :param vehicles: ``(B, N_max, d1)`` rows
        :param mask: ``(B, N_max)`` mask
        :param ego: ``(B, d2)`` ego/road vector
        :return: the extractor's output
        """
        return self.extractor({self.keys[0]: vehicles, self.keys[1]: mask, self.keys[2]: ego})


def dense_encoder(extractor: nn.Module, keys: Sequence[str]) -> nn.Module:
    """The export-friendly copy of a trained features extractor.

    :param extractor: the actor's features extractor
    :param keys: observation keys of the ``vehicles``, ``mask`` and ``ego`` inputs (used by :class:`DictExtractor`)
    :return: :class:`DenseESC`, :class:`DenseFixedPermutation` or :class:`DictExtractor`
    """
    if isinstance(extractor, ESCExtractor):
        return DenseESC(extractor)
    if isinstance(extractor, FixedPermutationExtractor):
        return DenseFixedPermutation(extractor)
    return DictExtractor(extractor, keys)
