"""Export with parity checks (the harness side of :mod:`sb3_edsac.deploy`): env rollouts, parity, report, CLI.

:mod:`sb3_edsac.deploy` builds the deployable decision module of a trained model and writes it
(:func:`~sb3_edsac.deploy.export_torchscript`, :func:`~sb3_edsac.deploy.export_onnx`); this package checks the files:

- :mod:`~sb3_edsac.harness.export.observations`: :func:`collect_observations`, real observations from env rollouts;
- :mod:`~sb3_edsac.harness.export.parity`: :func:`parity_check` compares an exported file (loaded with
  :class:`sb3_edsac.deploy.runner.DeployedPolicy`, the one loader of exported files) or module with
  ``model.predict(obs, deterministic=True)`` and reports the max absolute difference (must be <= ``tol`` = 1e-5);
  :func:`float32_noise`, the model's own float32 rounding error;
- :mod:`~sb3_edsac.harness.export.report`: :func:`export_model` exports every format, checks each file and writes
  ``<name>.export.json`` (:class:`ExportReport`);
- :mod:`~sb3_edsac.harness.export.cli`: ``sb3-edsac export MODEL.zip --out DIR [--format torchscript onnx] [--algo
  NAME] [--env ID]``.

The TorchScript module reproduces ``model.predict`` bit for bit (max diff 0.0 in the tests and the main job; see
:mod:`sb3_edsac.deploy.dense`). ONNX Runtime computes with its own float32 kernels, so its difference sits at the
model's own float32 rounding error (:func:`float32_noise`, reported alongside; ~1e-6 for freshly initialised nets,
~1e-5 measured for the main job's trained E-DSAC), and can exceed the 1e-5 bound for models with large weights.
"""

# build_deployable lives in sb3_edsac.deploy; it stays importable from here for existing callers (tests/test_fast_path.py).
from sb3_edsac.deploy.module import build_deployable as build_deployable
from sb3_edsac.harness.export.cli import main
from sb3_edsac.harness.export.observations import collect_observations
from sb3_edsac.harness.export.parity import DEFAULT_TOL, float32_noise, parity_check
from sb3_edsac.harness.export.report import FORMATS, ExportReport, export_model

__all__ = [
    "DEFAULT_TOL",
    "FORMATS",
    "ExportReport",
    "collect_observations",
    "export_model",
    "float32_noise",
    "main",
    "parity_check",
]
