"""Export a trained model in every format, parity-check each file and write the report (``<name>.export.json``)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sb3_edsac.deploy.writers import export_onnx, export_torchscript
from sb3_edsac.harness.export.observations import collect_observations
from sb3_edsac.harness.export.parity import DEFAULT_TOL, float32_noise, parity_check

__all__ = ["FORMATS", "ExportReport", "export_model"]

FORMATS: tuple[str, str] = ("torchscript", "onnx")
"""The export formats: TorchScript (``.pt``) and ONNX (``.onnx``)."""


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
        """True when ``fmt`` was exported and is within ``tol``.

        :param fmt: ``"torchscript"`` or ``"onnx"``
        :return: whether that file passed the parity check
        """
        return fmt in self.max_abs_diff and self.max_abs_diff[fmt] <= self.tol


def export_model(
    model: Any,
    out_dir: str | Path,
    name: str = "policy",
    formats: Sequence[str] = FORMATS,
    observations: dict[str, np.ndarray] | None = None,
    env_id: str = "edsac/Highway-v0",
    n_check: int = 256,
    seed: int = 0,
    tol: float = DEFAULT_TOL,
) -> ExportReport:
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
    unknown = set(formats) - set(FORMATS)
    if unknown:
        raise ValueError(f"unknown export format(s) {sorted(unknown)}; expected 'torchscript' and/or 'onnx'")
    out_dir = Path(out_dir)
    if observations is None:
        observations = collect_observations(env_id, n_check, seed)
    report = ExportReport(
        n_observations=int(observations["ego"].shape[0]), tol=tol, float32_noise=float32_noise(model, observations)
    )
    for fmt in formats:
        path = out_dir / f"{name}.{'pt' if fmt == 'torchscript' else 'onnx'}"
        (export_torchscript if fmt == "torchscript" else export_onnx)(model, path)
        report.files[fmt] = str(path)
        report.max_abs_diff[fmt] = parity_check(model, path, observations)
    (out_dir / f"{name}.export.json").write_text(json.dumps({**asdict(report), "ok": report.ok}, indent=2))
    return report
