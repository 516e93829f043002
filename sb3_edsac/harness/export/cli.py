"""``sb3-edsac export``: write a saved model's deployable decision module (TorchScript, ONNX) and check its parity.

Usage: ``sb3-edsac export MODEL.zip --out DIR [--format torchscript onnx] [--algo NAME] [--env ID]``; the algorithm
of the zip is detected (:func:`sb3_edsac.harness.evaluation.loading.load_model`) unless ``--algo`` names it.
"""

from __future__ import annotations

import argparse
import sys

from sb3_edsac.harness.evaluation.loading import load_model
from sb3_edsac.harness.export.parity import DEFAULT_TOL
from sb3_edsac.harness.export.report import FORMATS, export_model

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``sb3-edsac export``: export a saved model and check parity; exit 0 if every format is within ``--tol``.

    :param argv: command-line arguments (without the program name)
    :return: exit status (0 ok, 1 parity failure)
    """
    parser = argparse.ArgumentParser(prog="sb3-edsac export", description=__doc__.split("\n")[0])
    parser.add_argument("model", help="saved SB3 model (.zip)")
    parser.add_argument("--out", default="exported", help="output folder (default: exported)")
    parser.add_argument("--name", default="policy", help="file stem (default: policy)")
    parser.add_argument("--format", nargs="+", default=list(FORMATS), choices=list(FORMATS))
    parser.add_argument("--algo", default=None, help="algorithm of the zip (default: detected)")
    parser.add_argument("--env", default="edsac/Highway-v0", help="env id for the parity observations")
    parser.add_argument("--n-check", type=int, default=256, help="parity observations (default 256)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tol", type=float, default=DEFAULT_TOL, help="max abs difference allowed (default 1e-5)")
    args = parser.parse_args(argv)
    model = load_model(args.model, algo=args.algo)
    report = export_model(
        model, args.out, args.name, args.format, env_id=args.env, n_check=args.n_check, seed=args.seed, tol=args.tol
    )
    for fmt, path in report.files.items():
        print(f"{fmt}: {path}  max|a_export - a_predict| = {report.max_abs_diff[fmt]:.3g} (tol {report.tol:g})")
    print(f"float32 noise of the model itself (predict vs float64 evaluation): {report.float32_noise:.3g}")
    if not report.ok:
        print("parity check FAILED", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
