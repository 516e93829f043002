"""Writers of the deployable module: TorchScript (``torch.jit.trace``) and ONNX, each with its metadata.

Both files take the inputs ``vehicles``, ``mask``, ``ego`` (dynamic batch) and return ``actions`` in physical units;
the metadata (input shapes, action bounds, algorithm, extractor) is the ``meta.json`` extra file of the TorchScript
archive and the ``metadata_props`` of the ONNX model. :class:`sb3_edsac.deploy.runner.DeployedPolicy` loads either.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_edsac.deploy.module import OBS_KEYS, build_deployable

__all__ = ["example_inputs", "export_metadata", "export_onnx", "export_torchscript"]


def example_inputs(model: Any) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Example inputs for tracing: 2 observations of random rows, one with a half-filled mask, one full.

    :param model: the trained model or its policy (its observation space gives the shapes)
    :return: ``(vehicles, mask, ego)`` with batch size 2
    """
    space = getattr(model, "policy", model).observation_space
    gen = th.Generator().manual_seed(0)
    n, d1 = space["vehicles"].shape
    vehicles = th.randn((2, n, d1), generator=gen)
    mask = (th.arange(n).unsqueeze(0) < th.tensor([[max(n // 2, 1)], [n]])).to(th.float32)
    ego = th.randn((2, space["ego"].shape[0]), generator=gen)
    return vehicles, mask, ego


def export_metadata(model: Any, fmt: str) -> dict[str, Any]:
    """What an exported file records about itself (JSON-serialisable).

    :param model: the trained model or its policy
    :param fmt: ``"torchscript"`` or ``"onnx"``
    :return: format, input shapes (batch ``None``), output, action bounds, algorithm and extractor class names
    """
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
        traced = th.jit.trace(module, example_inputs(model), check_trace=False)
        th.jit.save(traced, str(path), _extra_files={"meta.json": json.dumps(export_metadata(model, "torchscript"))})
    return path


def export_onnx(model: Any, path: str | Path, opset: int = 17) -> Path:
    """Export the deployable module to ONNX (dynamic batch; inputs ``vehicles``, ``mask``, ``ego``; output ``actions``).

    :param model: the trained model
    :param path: output file (``.onnx``)
    :param opset: ONNX opset version
    :return: the path written
    :raises ImportError: when ``onnx`` is not installed
    """
    import onnx  # optional extra ("eval"): only this writer needs it

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module = build_deployable(model)
    dyn = {k: {0: "batch"} for k in (*OBS_KEYS, "actions")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th.onnx.export(
            module,
            example_inputs(model),
            str(path),
            input_names=list(OBS_KEYS),
            output_names=["actions"],
            dynamic_axes=dyn,
            opset_version=opset,
            dynamo=False,
        )
    proto = onnx.load(str(path))
    for key, value in export_metadata(model, "onnx").items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value)
    onnx.save(proto, str(path))
    return path
