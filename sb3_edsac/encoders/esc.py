"""Encoding Sum and Concatenation (ESC), the permutation-invariant state of E-DSAC (paper Sec. III-A).

U_ESC(O; phi) = [sum_{x in X} h(x; phi)^T, x_else^T]^T  (paper eq. of U_ESC, with x_set = sum_x h(x; phi)).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_edsac import fast_path
from sb3_edsac.encoders.sets import (
    canonical_order,
    check_distance_columns,
    check_row_scale,
    check_set_space,
    gather_rows,
    real_mask,
)

__all__ = ["PAPER_NET_ARCH", "ESCExtractor", "InjectivityWarning", "feature_net"]

#: Value, policy and feature NNs of the paper (Sec. V, Table II): 5 hidden layers of 128 GELU units (docs/task.md).
#: The one declaration; the E-DSAC policy, the E-SAC/E-TD3/E-DDPG presets and the zoo configs use it.
PAPER_NET_ARCH: tuple[int, ...] = (128, 128, 128, 128, 128)

POOLINGS = ("sum", "mean", "max")

# Configurations (encoding_dim, set size, d1) already warned about: warn once per configuration and process,
# not once per extractor (an SB3 policy builds up to four of them).
_WARNED: set[tuple[int, int, int]] = set()


class InjectivityWarning(UserWarning):
    """``encoding_dim`` is below the paper's bound N * d1 + 1, so injectivity of ESC is not guaranteed."""


def feature_net(in_dim: int, out_dim: int, net_arch: Sequence[int], activation_fn: type[nn.Module]) -> nn.Sequential:
    """MLP with a linear output layer (the paper's feature NN h: 5 hidden x 128 GELU, linear output d3).

    :param in_dim: input size (d1)
    :param out_dim: output size (d3)
    :param net_arch: hidden layer sizes
    :param activation_fn: activation class for the hidden layers
    :return: the network; it applies to any leading batch dimensions
    """
    layers: list[nn.Module] = []
    last = in_dim
    for width in net_arch:
        layers += [nn.Linear(last, int(width)), activation_fn()]
        last = int(width)
    layers.append(nn.Linear(last, out_dim))  # linear output, as Lemma 1 (injectivity of ESC) requires
    return nn.Sequential(*layers)


class ESCExtractor(BaseFeaturesExtractor):
    """ESC features extractor: a shared feature net h on every row, masked pooling, concatenation with ``ego``.

    Input (see :mod:`sb3_edsac.encoders.sets`): ``vehicles`` ``(B, N_max, d1)``, ``mask`` ``(B, N_max)``,
    ``ego`` ``(B, d2)``. Output: ``(B, encoding_dim + d2)`` = ``[x_set, x_else]`` (paper eq. of U_ESC).

    - h runs on the real rows of the whole batch in one call (``(R, d1)`` through the MLP, R = number of real
      rows in the batch): padding costs no encoder work.
    - Padded rows are masked explicitly, before h (inputs set to zero, so inf/NaN padding cannot leak into
      gradients) and after it (their encodings are excluded from the pooling): the output does not depend on
      the contents of padded rows.
    - ``pooling="sum"`` is the paper's x_set = sum_x h(x). It is permutation invariant up to the order of the
      float additions (differences ~1e-6 relative in float32). ``"mean"`` divides by the number of real rows,
      ``"max"`` takes the elementwise max over real rows; an empty set pools to zeros for all three.
    - ``nearest_k=k`` encodes only the k nearest real rows (Euclidean distance over ``distance_columns``),
      which is E-DSAC (M = 6) in the paper. The k rows are taken in the canonical order of
      :func:`sb3_edsac.encoders.sets.canonical_order`, so in this mode the output is bit-for-bit invariant to
      row order and padding position.

    Lemma 1 of the paper (injectivity of ESC): if h is over-parameterised with a linear output layer and its output
    size d3 >= N * d1 + 1 (N the largest set size), some parameters make U_ESC injective. An
    :class:`InjectivityWarning` is raised once per configuration when ``encoding_dim`` is smaller
    (N = ``min(nearest_k, N_max)`` with ``nearest_k``, else N_max).

    Precision (:mod:`sb3_edsac.fast_path`): with ``precision="auto"`` (default) or ``"bf16"``, h runs under bf16
    autocast inside a training update (``DSAC.train`` / ``EDSAC.train``, or any code in
    :func:`sb3_edsac.fast_path.update_scope`) where the device computes bf16 natively (AMX / AVX512-BF16 CPUs,
    CUDA); its weights stay float32 and its output is cast to float32 before the pooling, so the pooled state, the
    heads and the losses are float32. Inference (``predict``, export) always runs float32. bf16 rounds h's activations
    to 8 significant bits (relative error ~4e-3 per value); ``precision="fp32"`` is the reference path.

    :param observation_space: flat ``Dict`` set observation space
    :param encoding_dim: output size d3 of h; default ``N_max * d1 + 1`` (121 for the paper's N = 20, d1 = 6)
    :param net_arch: hidden layer sizes of h (paper: 5 x 128)
    :param activation_fn: hidden activation of h (paper: GELU)
    :param pooling: ``"sum"`` (paper), ``"mean"`` or ``"max"``
    :param nearest_k: encode only the k nearest real rows (None: all rows)
    :param distance_columns: the two row columns the distance for ``nearest_k`` is computed over
    :param row_scale: the ``d1`` divisors the observation applied to each row column (``edsac_envs``:
        ``VEHICLE_SCALE``), so ``nearest_k`` ranks by metres; None: the rows are physical
    :param vehicles_key: observation key of the rows
    :param mask_key: observation key of the mask
    :param ego_key: observation key of the ego/road vector
    :param precision: ``"auto"`` (bf16 where native, else float32), ``"bf16"`` (float32 with a
        :class:`~sb3_edsac.fast_path.FastPathWarning` where bf16 is not native) or ``"fp32"``
    """

    n_max: int
    d1: int
    d2: int
    encoding_dim: int
    pooling: str
    nearest_k: int | None
    distance_columns: tuple[int, int]
    distance_scale: tuple[float, float]
    vehicles_key: str
    mask_key: str
    ego_key: str
    precision: str
    h: nn.Sequential

    def __init__(
        self,
        observation_space: spaces.Dict,
        encoding_dim: int | None = None,
        net_arch: Sequence[int] = PAPER_NET_ARCH,
        activation_fn: type[nn.Module] = nn.GELU,
        pooling: str = "sum",
        nearest_k: int | None = None,
        distance_columns: Sequence[int] = (0, 1),
        row_scale: Sequence[float] | None = None,
        vehicles_key: str = "vehicles",
        mask_key: str = "mask",
        ego_key: str = "ego",
        precision: str = "auto",
    ) -> None:
        info = check_set_space(observation_space, vehicles_key, mask_key, ego_key)
        fast_path.check_precision(precision)
        if pooling not in POOLINGS:
            raise ValueError(f"pooling must be one of {POOLINGS}, got {pooling!r}")
        if nearest_k is not None and (isinstance(nearest_k, bool) or int(nearest_k) != nearest_k or nearest_k < 1):
            raise ValueError(f"nearest_k must be None or a positive int, got {nearest_k!r}")
        set_size = info.n_max if nearest_k is None else min(int(nearest_k), info.n_max)
        if encoding_dim is None:
            encoding_dim = info.n_max * info.d1 + 1
        if int(encoding_dim) != encoding_dim or encoding_dim < 1:
            raise ValueError(f"encoding_dim must be a positive int, got {encoding_dim!r}")
        encoding_dim = int(encoding_dim)
        super().__init__(observation_space, features_dim=encoding_dim + info.d2)
        self.n_max, self.d1, self.d2 = info.n_max, info.d1, info.d2
        self.encoding_dim = encoding_dim
        self.pooling = pooling
        self.nearest_k = None if nearest_k is None else int(nearest_k)
        self.distance_columns = check_distance_columns(distance_columns, info.d1)
        scale = check_row_scale(row_scale, info.d1)
        # nearest_k ranks by metres: the env may scale D_long and D_lat differently (edsac_envs: 50 m and 3.75 m).
        self.distance_scale = (float(scale[self.distance_columns[0]]), float(scale[self.distance_columns[1]]))
        self.vehicles_key, self.mask_key, self.ego_key = vehicles_key, mask_key, ego_key
        self.h = feature_net(info.d1, encoding_dim, net_arch, activation_fn)
        self.precision = precision
        self._resolved: dict[str, str] = {}  # device type -> "bf16" / "fp32", resolved on first use

        bound = set_size * info.d1 + 1
        config = (encoding_dim, set_size, info.d1)
        if encoding_dim < bound and config not in _WARNED:
            _WARNED.add(config)
            warnings.warn(
                f"ESCExtractor: encoding_dim={encoding_dim} < N*d1+1 = {set_size}*{info.d1}+1 = {bound}. "
                "Lemma 1 of the E-DSAC paper (injectivity of ESC) needs an over-parameterised feature net with a "
                "linear output of size d3 >= N*d1+1; below it the sum encoding may map different vehicle sets "
                "to the same state.",
                InjectivityWarning,
                stacklevel=2,
            )

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        """Compute U_ESC.

        :param observations: ``vehicles`` ``(B, N_max, d1)``, ``mask`` ``(B, N_max)``, ``ego`` ``(B, d2)``
        :return: ``(B, encoding_dim + d2)`` features ``[x_set, x_else]``
        """
        real = real_mask(observations[self.mask_key])
        # Explicit masking: padded contents never reach h (and no NaN gradients from inf padding).
        rows = th.where(real.unsqueeze(-1), observations[self.vehicles_key], 0.0)
        if self.nearest_k is not None:
            k = min(self.nearest_k, self.n_max)
            idx = canonical_order(rows, real, self.distance_columns, self.distance_scale)[:, :k]  # E-DSAC (M = k)
            rows, real = gather_rows(rows, idx), real.gather(1, idx)
        # h(x; phi) on the real rows only, all of them in one batched call: padded rows cost nothing, so the
        # encoder's cost follows the number of observed vehicles, not N_max.
        batch_idx, row_idx = real.nonzero(as_tuple=True)
        enc = self.encode_rows(rows[batch_idx, row_idx])  # (R, d3) float32
        batch = rows.shape[0]
        if self.pooling == "max":
            index = batch_idx.unsqueeze(-1).expand(-1, self.encoding_dim)
            pooled = enc.new_full((batch, self.encoding_dim), -th.inf).scatter_reduce(0, index, enc, "amax")
            x_set = th.where(real.any(dim=1, keepdim=True), pooled, 0.0)  # empty set -> zeros, not -inf
        else:
            # x_set = sum_{x in X} h(x; phi)  (paper eq. of x_set)
            x_set = enc.new_zeros((batch, self.encoding_dim)).index_add(0, batch_idx, enc)
            if self.pooling == "mean":
                x_set = x_set / real.sum(dim=1, keepdim=True).clamp(min=1).to(x_set.dtype)
        return th.cat([x_set, observations[self.ego_key]], dim=1)  # s = [x_set^T, x_else^T]^T

    def resolved_precision(self, device_type: str) -> str:
        """The precision h runs in during training updates on ``device_type`` (see :mod:`sb3_edsac.fast_path`).

        :param device_type: torch device type (``"cpu"``, ``"cuda"``)
        :return: ``"bf16"`` or ``"fp32"``
        """
        if device_type not in self._resolved:
            self._resolved[device_type] = fast_path.resolve_precision(self.precision, device_type)
        return self._resolved[device_type]

    def use_bf16(self, device_type: str) -> bool:
        """Whether the next pass of h runs in bf16: inside a training update (:func:`sb3_edsac.fast_path.update_scope`)
        with bf16 resolved for ``device_type``.

        :param device_type: torch device type of the rows
        :return: True for bf16 autocast
        """
        return self.precision != "fp32" and fast_path.in_update() and self.resolved_precision(device_type) == "bf16"

    def encode_rows(self, x: th.Tensor) -> th.Tensor:
        """h on a flat batch of rows, in bf16 autocast inside training updates where it is native (see :meth:`use_bf16`).

        :param x: ``(R, d1)`` float32 rows
        :return: ``(R, d3)`` float32 encodings
        """
        device_type = x.device.type
        if not self.use_bf16(device_type):
            return self.h(x)
        n = x.shape[0]
        if device_type == "cpu":
            # oneDNN builds a bf16 kernel per shape: a few row counts instead of a new one every batch. The zero rows'
            # outputs are dropped below, so they get no gradient and change nothing.
            padded = fast_path.bucket_rows(n)
            if padded > n:
                x = th.cat([x, x.new_zeros(padded - n, x.shape[1])])
        with fast_path.autocast(device_type):
            enc = self.h(x)
        return enc[:n].float()
