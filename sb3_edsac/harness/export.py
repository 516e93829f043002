"""Deployable decision module (paper Sec. V: "the feature NN and the policy NN" run on the vehicle's industrial PC).

:func:`build_deployable` turns a trained DSAC / E-DSAC / E-SAC / E-TD3 / E-DDPG model (any SB3 SAC-, TD3- or
DDPG-style actor over a set observation) into a self-contained, deterministic ``torch.nn.Module``::

    actions = module(vehicles, mask, ego)   # (B, N_max, d1), (B, N_max), (B, d2) float32 -> (B, 2) physical actions

i.e. the encoder (ESC, fixed permutation, or any dict extractor), the actor's mean head, ``tanh`` and SB3's rescaling
``low + (a + 1) (high - low) / 2`` (``model.predict`` unscales squashed actions the same way), so the output is in the
env's action units ([dxi rad/step, acc_x_exp m/s^2] for the highway task). Inputs are the env's observation arrays as
they are (already scaled by the env).

:func:`export_torchscript` (``torch.jit.trace``) and :func:`export_onnx` write it; :func:`parity_check` compares an
exported file with ``model.predict(obs, deterministic=True)`` and reports the max absolute difference (must be
<= ``tol`` = 1e-5). ``sb3_edsac/deploy_runner.py`` runs the files with torch/numpy (or onnxruntime) only.

Why the encoders are re-expressed: the training ESC runs h on the real rows only (``nonzero`` + ``index_add``) and
nearest-k / fixed-permutation selection uses stable sorts, which the ONNX exporter does not support. The deployable
encoders compute the same function with export-friendly dense ops: h on every row, masked pooling, and the canonical
nearest-first order (:func:`sb3_edsac.encoders.sets.canonical_order`) as pairwise lexicographic ranks (ties by row
index, as the stable sorts), one-hot gathers for U_FP; the ESC sum is accumulated row by row in index order, as
``index_add`` does. The TorchScript module therefore reproduces ``model.predict`` bit for bit (max diff 0.0 in the tests
and the main job). ONNX Runtime computes with its own float32 kernels, so its difference sits at the model's own
float32 rounding error (:func:`float32_noise`, reported alongside; ~1e-6 for freshly initialised nets, ~1e-5 measured for
the main job's trained E-DSAC), and can exceed the 1e-5 bound for models with large weights.

CLI: ``sb3-edsac export MODEL.zip --out DIR [--format torchscript onnx] [--algo NAME] [--env ID]``.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from torch import nn

__all__ = [
    "OBS_KEYS",
    "DeployablePolicy",
    "ExportReport",
    "build_deployable",
    "collect_observations",
    "export_model",
    "export_onnx",
    "export_torchscript",
    "float32_noise",
    "main",
    "parity_check",
]

OBS_KEYS: tuple[str, str, str] = ("vehicles", "mask", "ego")
"""Input order of the exported module (the set-observation contract of :mod:`sb3_edsac.encoders.sets`)."""
DEFAULT_TOL = 1e-5


def canonical_ranks(rows: th.Tensor, real: th.Tensor, distance_columns: tuple[int, int],
                    distance_scale: tuple[float, float] = (1.0, 1.0)) -> th.Tensor:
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


class DenseESC(nn.Module):
    """ESC (paper eq. of U_ESC) with dense masked ops: ``[pool_{x in X} h(x), x_else]``.

    :param extractor: a trained :class:`sb3_edsac.encoders.ESCExtractor` (its feature net is copied)
    """

    def __init__(self, extractor: nn.Module) -> None:
        super().__init__()
        self.h = copy.deepcopy(extractor.h)
        self.pooling = str(extractor.pooling)
        self.nearest_k = -1 if extractor.nearest_k is None else int(extractor.nearest_k)
        self.distance_columns = tuple(int(c) for c in extractor.distance_columns)
        self.distance_scale = tuple(float(w) for w in getattr(extractor, "distance_scale", (1.0, 1.0)))

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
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

    def __init__(self, extractor: nn.Module) -> None:
        super().__init__()
        self.k = int(extractor.k)
        self.distance_columns = tuple(int(c) for c in extractor.distance_columns)
        self.distance_scale = tuple(float(w) for w in extractor.distance_scale)
        self.register_buffer("virtual_vehicle", extractor.virtual_vehicle.detach().clone())

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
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

    :param extractor: the trained extractor
    :param keys: observation keys in :data:`OBS_KEYS` order
    """

    def __init__(self, extractor: nn.Module, keys: Sequence[str] = OBS_KEYS) -> None:
        super().__init__()
        self.extractor = copy.deepcopy(extractor)
        self.keys = tuple(keys)

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        return self.extractor({self.keys[0]: vehicles, self.keys[1]: mask, self.keys[2]: ego})


class DeployablePolicy(nn.Module):
    """Encoder + deterministic actor head + rescaling to physical actions.

    :param encoder: module ``(vehicles, mask, ego) -> features``
    :param head: module ``features -> squashed action in [-1, 1]``
    :param low: action lower bounds (physical units)
    :param high: action upper bounds (physical units)
    """

    low: th.Tensor
    high: th.Tensor

    def __init__(self, encoder: nn.Module, head: nn.Module, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__()
        self.encoder = encoder
        self.head = head
        # copies: th.as_tensor would share memory with the action space's arrays
        self.register_buffer("low", th.tensor(np.array(low, dtype=np.float32)))
        self.register_buffer("high", th.tensor(np.array(high, dtype=np.float32)))

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        """Physical actions ``(B, action_dim)`` for a batch of observations."""
        squashed = self.head(self.encoder(vehicles, mask, ego))
        # SB3 BasePolicy.unscale_action: low + 0.5 (a + 1) (high - low)
        return self.low + 0.5 * (squashed + 1.0) * (self.high - self.low)


class _SquashedMean(nn.Module):
    """SAC/DSAC deterministic action: tanh(mu(latent_pi(features)))."""

    def __init__(self, latent_pi: nn.Module, mu: nn.Module) -> None:
        super().__init__()
        self.latent_pi, self.mu = copy.deepcopy(latent_pi), copy.deepcopy(mu)

    def forward(self, features: th.Tensor) -> th.Tensor:
        return th.tanh(self.mu(self.latent_pi(features)))


def _encoder_for(extractor: nn.Module, obs_keys: Sequence[str]) -> nn.Module:
    from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor

    if isinstance(extractor, ESCExtractor):
        return DenseESC(extractor)
    if isinstance(extractor, FixedPermutationExtractor):
        return DenseFixedPermutation(extractor)
    return DictExtractor(extractor, obs_keys)


def build_deployable(model: Any) -> DeployablePolicy:
    """The deterministic decision module of a trained model (CPU, eval mode, no gradients).

    :param model: a DSAC, EDSAC, SAC / TD3 / DDPG (incl. E-SAC / E-TD3 / E-DDPG) model, or its policy
    :return: the module ``forward(vehicles, mask, ego) -> physical actions``
    :raises TypeError: unsupported policy or observation space (names what was found)
    """
    from gymnasium import spaces
    from stable_baselines3.sac.policies import Actor as SACActor
    from stable_baselines3.td3.policies import Actor as TD3Actor

    policy = getattr(model, "policy", model)
    actor = getattr(policy, "actor", None)
    obs_space, act_space = policy.observation_space, policy.action_space
    if not isinstance(obs_space, spaces.Dict) or set(obs_space.spaces) != set(OBS_KEYS):
        raise TypeError(f"export needs a Dict observation space with keys {OBS_KEYS}, got {obs_space!r}")
    if not isinstance(act_space, spaces.Box):
        raise TypeError(f"export needs a Box action space, got {act_space!r}")
    if isinstance(actor, SACActor):  # SAC, DSAC (DSACActor subclasses it), TQC
        if getattr(actor, "use_sde", False):
            raise TypeError("export of gSDE actors is not supported (use_sde=True)")
        head: nn.Module = _SquashedMean(actor.latent_pi, actor.mu)
    elif isinstance(actor, TD3Actor):  # TD3, DDPG: mu ends with Tanh (squash_output=True)
        head = copy.deepcopy(actor.mu)
    else:
        raise TypeError(f"unsupported policy {type(policy).__name__} (actor {type(actor).__name__}): expected a SAC-, "
                        "DSAC-, TD3- or DDPG-style actor")
    if not getattr(policy, "squash_output", True):
        raise TypeError("export expects a policy with squashed outputs (SB3 SAC/TD3/DDPG/DSAC)")
    module = DeployablePolicy(_encoder_for(actor.features_extractor, OBS_KEYS), head, act_space.low, act_space.high)
    module = module.to("cpu").eval()
    for p in module.parameters():
        p.requires_grad_(False)
    return module


def _example_inputs(model: Any) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Example inputs for tracing: 2 observations of random rows, one with a half-filled mask, one full."""
    space = getattr(model, "policy", model).observation_space
    gen = th.Generator().manual_seed(0)
    n, d1 = space["vehicles"].shape
    vehicles = th.randn((2, n, d1), generator=gen)
    mask = (th.arange(n).unsqueeze(0) < th.tensor([[max(n // 2, 1)], [n]])).to(th.float32)
    ego = th.randn((2, space["ego"].shape[0]), generator=gen)
    return vehicles, mask, ego


def _metadata(model: Any, fmt: str) -> dict[str, Any]:
    policy = getattr(model, "policy", model)
    act = policy.action_space
    return {
        "format": fmt,
        "inputs": {k: [None, *policy.observation_space[k].shape] for k in OBS_KEYS},
        "output": "actions (batch, action_dim) in the env's physical units",
        "action_low": np.asarray(act.low, dtype=float).tolist(),
        "action_high": np.asarray(act.high, dtype=float).tolist(),
        "algo": type(model).__name__ if hasattr(model, "policy") else type(policy).__name__,
        "extractor": type(policy.actor.features_extractor).__name__,
    }


def export_torchscript(model: Any, path: str | Path) -> Path:
    """Trace the deployable module to TorchScript (``torch.jit.load``-able; metadata in the ``meta.json`` extra file).

    :param model: the trained model
    :param path: output file (``.pt``)
    :return: the path written
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module = build_deployable(model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch.jit deprecation notices; tracing is still supported in torch 2.x
        traced = th.jit.trace(module, _example_inputs(model), check_trace=False)
        th.jit.save(traced, str(path), _extra_files={"meta.json": json.dumps(_metadata(model, "torchscript"))})
    return path


def export_onnx(model: Any, path: str | Path, opset: int = 17) -> Path:
    """Export the deployable module to ONNX (dynamic batch; inputs ``vehicles``, ``mask``, ``ego``; output ``actions``).

    :param model: the trained model
    :param path: output file (``.onnx``)
    :param opset: ONNX opset version
    :return: the path written
    :raises ImportError: when ``onnx`` is not installed
    """
    import onnx

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module = build_deployable(model)
    dyn = {k: {0: "batch"} for k in (*OBS_KEYS, "actions")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th.onnx.export(module, _example_inputs(model), str(path), input_names=list(OBS_KEYS), output_names=["actions"],
                       dynamic_axes=dyn, opset_version=opset, dynamo=False)
    proto = onnx.load(str(path))
    for key, value in _metadata(model, "onnx").items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value)
    onnx.save(proto, str(path))
    return path


def collect_observations(env_id: str = "edsac/Highway-v0", n: int = 256, seed: int = 0,
                         env_config: dict | None = None) -> dict[str, np.ndarray]:
    """Real observations for parity checks: random-action rollouts (reset on termination), stacked into a batch.

    :param env_id: gymnasium id (``import edsac_envs`` registers the E-DSAC ids)
    :param n: number of observations
    :param seed: seed of the env and of the actions
    :param env_config: env config overrides
    :return: dict of arrays with leading dimension ``n``
    """
    import edsac_envs  # noqa: F401  (registers the ids)
    import gymnasium as gym

    env = gym.make(env_id, config=env_config or {})
    try:
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out: list[dict[str, np.ndarray]] = []
        episode = 0
        while len(out) < n:
            out.append(obs)
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset(seed=seed + episode)
    finally:
        env.close()
    return {k: np.stack([o[k] for o in out]).astype(np.float32) for k in OBS_KEYS}


def _load_exported(path: str | Path) -> Any:
    path = Path(path)
    if path.suffix == ".onnx":
        import onnxruntime as ort

        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return lambda v, m, e: sess.run(["actions"], {"vehicles": v, "mask": m, "ego": e})[0]
    mod = th.jit.load(str(path), map_location="cpu")
    return lambda v, m, e: mod(th.as_tensor(v), th.as_tensor(m), th.as_tensor(e)).numpy()


def parity_check(model: Any, exported: str | Path | nn.Module, observations: dict[str, np.ndarray]) -> float:
    """Max absolute difference between the exported module and ``model.predict(obs, deterministic=True)``.

    :param model: the SB3 model
    :param exported: a ``.pt`` / ``.onnx`` file or a module ``(vehicles, mask, ego) -> actions``
    :param observations: a batch of observations (dict of arrays, leading batch dimension)
    :return: the max abs difference over the batch and action dims (physical units)
    """
    obs = {k: np.asarray(observations[k], dtype=np.float32) for k in OBS_KEYS}
    expected, _ = model.predict(obs, deterministic=True)
    if isinstance(exported, nn.Module):
        with th.no_grad():
            got = exported(*(th.as_tensor(obs[k]) for k in OBS_KEYS)).numpy()
    else:
        got = _load_exported(exported)(*(obs[k] for k in OBS_KEYS))
    return float(np.max(np.abs(np.asarray(got, dtype=np.float64) - np.asarray(expected, dtype=np.float64))))


def float32_noise(model: Any, observations: dict[str, np.ndarray]) -> float:
    """Max |model.predict(obs) - the deployable network evaluated in float64| (physical action units).

    The float32 model's own rounding error: an exported float32 module computed by another library (different GEMM
    blocking, erf implementation) can be expected to differ from ``model.predict`` by about this much.

    :param model: the SB3 model
    :param observations: a batch of observations
    :return: the max abs difference
    """
    obs = {k: np.asarray(observations[k], dtype=np.float32) for k in OBS_KEYS}
    expected, _ = model.predict(obs, deterministic=True)
    module = build_deployable(model).double()
    with th.no_grad():
        exact = module(*(th.as_tensor(obs[k]).double() for k in OBS_KEYS)).numpy()
    return float(np.max(np.abs(exact - np.asarray(expected, dtype=np.float64))))


@dataclass
class ExportReport:
    """What :func:`export_model` wrote and measured.

    :param files: exported files by format
    :param max_abs_diff: parity result by format (physical action units)
    :param n_observations: observations used for the parity check
    :param tol: the required bound
    :param float32_noise: max |model.predict - the same network evaluated in float64| (physical units): the model's own
        float32 rounding error, i.e. what an independent float32 runtime (ONNX Runtime) can differ by at best
    """

    files: dict[str, str] = field(default_factory=dict)
    max_abs_diff: dict[str, float] = field(default_factory=dict)
    n_observations: int = 0
    tol: float = DEFAULT_TOL
    float32_noise: float = float("nan")

    @property
    def ok(self) -> bool:
        """True when every format is within ``tol``."""
        return all(v <= self.tol for v in self.max_abs_diff.values())

    def format_ok(self, fmt: str) -> bool:
        """True when ``fmt`` was exported and is within ``tol``."""
        return fmt in self.max_abs_diff and self.max_abs_diff[fmt] <= self.tol


def export_model(model: Any, out_dir: str | Path, name: str = "policy", formats: Sequence[str] = ("torchscript", "onnx"),
                 observations: dict[str, np.ndarray] | None = None, env_id: str = "edsac/Highway-v0",
                 n_check: int = 256, seed: int = 0, tol: float = DEFAULT_TOL) -> ExportReport:
    """Export ``model`` in ``formats`` and parity-check every file (writes ``<name>.export.json`` with the report).

    :param model: the trained model
    :param out_dir: output folder
    :param name: file stem
    :param formats: any of ``"torchscript"`` (``.pt``) and ``"onnx"``
    :param observations: parity batch; default :func:`collect_observations` on ``env_id``
    :param env_id: env for the default parity batch
    :param n_check: size of the default parity batch
    :param seed: seed of the default parity batch
    :param tol: required max abs difference
    :return: the report (check ``report.ok``)
    """
    unknown = set(formats) - {"torchscript", "onnx"}
    if unknown:
        raise ValueError(f"unknown export format(s) {sorted(unknown)}; expected 'torchscript' and/or 'onnx'")
    out_dir = Path(out_dir)
    if observations is None:
        observations = collect_observations(env_id, n_check, seed)
    report = ExportReport(n_observations=int(observations["ego"].shape[0]), tol=tol,
                          float32_noise=float32_noise(model, observations))
    for fmt in formats:
        path = out_dir / f"{name}.{'pt' if fmt == 'torchscript' else 'onnx'}"
        (export_torchscript if fmt == "torchscript" else export_onnx)(model, path)
        report.files[fmt] = str(path)
        report.max_abs_diff[fmt] = parity_check(model, path, observations)
    (out_dir / f"{name}.export.json").write_text(json.dumps({**asdict(report), "ok": report.ok}, indent=2))
    return report


def main(argv: list[str] | None = None) -> int:
    """``sb3-edsac export``: export a saved model and check parity; exit 0 if every format is within ``--tol``.

    :param argv: command-line arguments (without the program name)
    :return: exit status (0 ok, 1 parity failure)
    """
    parser = argparse.ArgumentParser(prog="sb3-edsac export", description=__doc__.split("\n")[0])
    parser.add_argument("model", help="saved SB3 model (.zip)")
    parser.add_argument("--out", default="exported", help="output folder (default: exported)")
    parser.add_argument("--name", default="policy", help="file stem (default: policy)")
    parser.add_argument("--format", nargs="+", default=["torchscript", "onnx"], choices=["torchscript", "onnx"])
    parser.add_argument("--algo", default=None, help="algorithm of the zip (default: detected)")
    parser.add_argument("--env", default="edsac/Highway-v0", help="env id for the parity observations")
    parser.add_argument("--n-check", type=int, default=256, help="parity observations (default 256)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tol", type=float, default=DEFAULT_TOL, help="max abs difference allowed (default 1e-5)")
    args = parser.parse_args(argv)
    from sb3_edsac.harness.evaluation.loading import load_model

    model = load_model(args.model, algo=args.algo)
    report = export_model(model, args.out, args.name, args.format, env_id=args.env, n_check=args.n_check,
                          seed=args.seed, tol=args.tol)
    for fmt, path in report.files.items():
        print(f"{fmt}: {path}  max|a_export - a_predict| = {report.max_abs_diff[fmt]:.3g} (tol {report.tol:g})")
    print(f"float32 noise of the model itself (predict vs float64 evaluation): {report.float32_noise:.3g}")
    if not report.ok:
        print("parity check FAILED", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
