"""Parity of an exported decision module with ``model.predict(obs, deterministic=True)``, and the model's own float32 noise.

Exported files are loaded with :class:`sb3_edsac.deploy.runner.DeployedPolicy`, the loader a target machine uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from torch import nn

from sb3_edsac.deploy.module import OBS_KEYS, build_deployable
from sb3_edsac.deploy.runner import DeployedPolicy

__all__ = ["DEFAULT_TOL", "float32_noise", "parity_check"]

DEFAULT_TOL = 1e-5
"""Required max abs difference between an exported module and ``model.predict`` (physical action units)."""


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
