"""Tiny runner for an exported decision module: needs numpy and torch (``.pt``) or onnxruntime (``.onnx``), not SB3.

It is the one loader of the exported files (:class:`DeployedPolicy`; the harness's parity checks use it too) and
imports nothing from ``sb3_edsac``. Run it as a file, so that the ``sb3_edsac`` package (which imports
Stable-Baselines3) is never imported::

    python sb3_edsac/deploy/runner.py policy.pt --obs observations.npz --out actions.npz
    python sb3_edsac/deploy/runner.py policy.onnx --demo 4          # random inputs of the right shapes

``observations.npz`` holds ``vehicles`` (B, N_max, 6), ``mask`` (B, N_max) and ``ego`` (B, 20) float32 arrays, as
the env returns them (already scaled); the output holds ``actions`` (B, 2) in physical units
([steering-wheel increment rad/step, expected acceleration m/s^2]). Copy this one file next to the exported model on
the target machine (e.g. as ``deploy_runner.py``: ``python deploy_runner.py policy.pt --obs obs.npz --out actions.npz``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

KEYS: tuple[str, str, str] = ("vehicles", "mask", "ego")
"""Input names and order of the exported files (``sb3_edsac.deploy.module.OBS_KEYS``; kept here so the file stands alone)."""


class DeployedPolicy:
    """An exported module loaded for inference.

    :param path: ``.pt`` (TorchScript) or ``.onnx`` file written by ``sb3_edsac.deploy.writers``
    :raises FileNotFoundError: when ``path`` does not exist
    """

    meta: dict[str, Any]
    _run: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"exported model not found: {path}")
        if path.suffix == ".onnx":
            import onnxruntime as ort  # optional: only .onnx files need it (a target may have torch only)

            sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
            props = sess.get_modelmeta().custom_metadata_map
            self.meta = {k: json.loads(v) for k, v in props.items()}
            self._run = lambda v, m, e: np.asarray(sess.run(["actions"], {"vehicles": v, "mask": m, "ego": e})[0])
        else:
            import torch  # optional: only .pt files need it (a target may have onnxruntime only)

            extra = {"meta.json": ""}
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
            self.meta = json.loads(extra["meta.json"] or "{}")

            def run(v: np.ndarray, m: np.ndarray, e: np.ndarray) -> np.ndarray:
                with torch.no_grad():
                    return module(torch.from_numpy(v), torch.from_numpy(m), torch.from_numpy(e)).numpy()

            self._run = run

    def __call__(self, vehicles: np.ndarray, mask: np.ndarray, ego: np.ndarray) -> np.ndarray:
        """Physical actions (B, action_dim) for a batch (a single observation without batch axis is accepted too).

        :param vehicles: ``(B, N_max, d1)`` rows (or ``(N_max, d1)``)
        :param mask: ``(B, N_max)`` mask (or ``(N_max,)``)
        :param ego: ``(B, d2)`` ego/road vector (or ``(d2,)``)
        :return: ``(B, action_dim)`` actions (``(action_dim,)`` for a single observation)
        """
        arrays = [np.ascontiguousarray(a, dtype=np.float32) for a in (vehicles, mask, ego)]
        single = arrays[2].ndim == 1
        if single:
            arrays = [a[None] for a in arrays]
        out = self._run(*arrays)
        return out[0] if single else out


def demo_inputs(meta: dict[str, Any], batch: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Random inputs with the shapes stored in the export metadata (masks with a random number of real rows).

    :param meta: the exported file's metadata (:attr:`DeployedPolicy.meta`)
    :param batch: number of observations
    :param seed: seed of the random generator
    :return: ``vehicles``, ``mask`` and ``ego`` arrays (float32)
    """
    rng = np.random.default_rng(seed)
    n, d1 = meta["inputs"]["vehicles"][1:]
    d2 = meta["inputs"]["ego"][1]
    counts = rng.integers(0, n + 1, size=batch)
    mask = (np.arange(n)[None] < counts[:, None]).astype(np.float32)
    vehicles = (rng.standard_normal((batch, n, d1)) * mask[..., None]).astype(np.float32)
    return {"vehicles": vehicles, "mask": mask, "ego": rng.standard_normal((batch, d2)).astype(np.float32)}


def main(argv: list[str] | None = None) -> int:
    """Load an exported model, run it on ``--obs`` (or ``--demo`` random inputs), print / save the actions.

    :param argv: command-line arguments (without the program name)
    :return: exit status
    """
    parser = argparse.ArgumentParser(description="Run an exported sb3-edsac decision module (no SB3 needed).")
    parser.add_argument("model", help=".pt (TorchScript) or .onnx file")
    parser.add_argument("--obs", default=None, help=".npz with vehicles, mask, ego arrays")
    parser.add_argument("--demo", type=int, default=0, help="run on this many random observations instead")
    parser.add_argument("--out", default=None, help="write actions to this .npz")
    args = parser.parse_args(argv)
    policy = DeployedPolicy(args.model)
    if args.obs:
        data = np.load(args.obs)
        missing = [k for k in KEYS if k not in data]
        if missing:
            print(f"{args.obs} lacks array(s) {missing} (needs {list(KEYS)})", file=sys.stderr)
            return 2
        obs = {k: data[k] for k in KEYS}
    else:
        obs = demo_inputs(policy.meta, max(args.demo, 1))
    actions = policy(obs["vehicles"], obs["mask"], obs["ego"])
    if args.out:
        np.savez(args.out, actions=actions)
    print(
        json.dumps(
            {
                "n": int(np.atleast_2d(actions).shape[0]),
                "actions": np.atleast_2d(actions)[:4].tolist(),
                "sb3_imported": "stable_baselines3" in sys.modules,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
