"""Export with parity checks (harness side of :mod:`sb3_edsac.deploy`): env rollouts, parity, report, CLI.

:mod:`sb3_edsac.deploy` builds the deployable decision module of a trained model and writes it
(:func:`~sb3_edsac.deploy.export_torchscript`, :func:`~sb3_edsac.deploy.export_onnx`); this module checks the files:
:func:`collect_observations` draws real observations from the env, :func:`parity_check` compares an exported file
(loaded with :class:`sb3_edsac.deploy.runner.DeployedPolicy`, the one loader of exported files) with
``model.predict(obs, deterministic=True)`` and reports the max absolute difference (must be <= ``tol`` = 1e-5), and
:func:`export_model` does both for every format and writes the report.

The TorchScript module reproduces ``model.predict`` bit for bit (max diff 0.0 in the tests and the main job; see
:mod:`sb3_edsac.deploy.dense`). ONNX Runtime computes with its own float32 kernels, so its difference sits at the
model's own float32 rounding error (:func:`float32_noise`, reported alongside; ~1e-6 for freshly initialised nets,
~1e-5 measured for the main job's trained E-DSAC), and can exceed the 1e-5 bound for models with large weights.

CLI: ``sb3-edsac export MODEL.zip --out DIR [--format torchscript onnx] [--algo NAME] [--env ID]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
import torch as th
from torch import nn

from sb3_edsac.deploy.module import OBS_KEYS, build_deployable
from sb3_edsac.deploy.runner import DeployedPolicy
from sb3_edsac.deploy.writers import export_onnx, export_torchscript
from sb3_edsac.harness.evaluation.loading import load_model

__all__ = [
    "DEFAULT_TOL",
    "ExportReport",
    "collect_observations",
    "export_model",
    "float32_noise",
    "main",
    "parity_check",
]

DEFAULT_TOL = 1e-5


def collect_observations(env_id: str = "edsac/Highway-v0", n: int = 256, seed: int = 0,
                         env_config: dict | None = None) -> dict[str, np.ndarray]:
    """Real observations for parity checks: random-action rollouts (reset on termination), stacked into a batch.

    :param env_id: gymnasium id (``import edsac_envs`` registers the E-DSAC ids)
    :param n: number of observations
    :param seed: seed of the env and of the actions
    :param env_config: env config overrides
    :return: dict of arrays with leading dimension ``n``
    """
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
        got = DeployedPolicy(exported)(*(obs[k] for k in OBS_KEYS))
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
