"""Loading saved SB3 models without knowing their class: the algorithm is read from the zip's ``data`` entry.

Used by the evaluation CLI and by :mod:`sb3_edsac.harness.export` (``sb3-edsac evaluate --policy model.zip``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

from sb3_edsac.harness.registry import ALGO_KEYS, algo_class

__all__ = ["ALGO_NAMES", "algo_class", "detect_algo", "load_model"]

#: Names accepted by ``--algo`` (case-insensitive, hyphens ignored): the keys of :mod:`sb3_edsac.harness.registry`.
ALGO_NAMES: tuple[str, ...] = ALGO_KEYS


def detect_algo(path: str | Path) -> str:
    """Guess the algorithm of a saved SB3 zip from its policy class module (and TD3/DDPG from ``policy_delay``).

    :param path: the ``.zip`` saved by ``model.save``
    :return: a key of :data:`ALGO_NAMES` (``edsac`` for an E-DSAC zip, also one trained as ``edsac_m6``: the same class)
    :raises ValueError: when the zip has no SB3 ``data`` entry or an unknown policy class
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except (KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not an SB3 model zip (no readable 'data' entry): {exc}") from exc
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module.startswith("sb3_edsac.edsac"):
        return "edsac"
    if module.startswith("sb3_edsac.dsac"):
        return "dsac"
    if module.startswith("sb3_edsac.preset_policies"):
        # E-SAC has no policy delay; E-DDPG is E-TD3 with policy_delay=1 and no target smoothing (as in SB3).
        if "policy_delay" not in data:
            return "esac"
        return "eddpg" if data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0 else "etd3"
    if module.startswith("stable_baselines3.sac"):
        return "sac"
    if module.startswith("stable_baselines3.td3"):
        # SB3's DDPG is TD3 with policy_delay=1 and no target smoothing.
        return "ddpg" if data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0 else "td3"
    if module.startswith("sb3_contrib.tqc"):
        return "tqc"
    raise ValueError(f"{path}: cannot tell the algorithm from policy module {module!r}; pass algo= (one of {ALGO_NAMES})")


def load_model(path: str | Path, algo: str | None = None, device: str = "cpu", **kwargs: Any) -> Any:
    """Load a saved model on ``device``.

    :param path: the ``.zip`` (the suffix may be omitted, as with SB3)
    :param algo: algorithm name, a key of :data:`ALGO_NAMES` (default: :func:`detect_algo`)
    :param device: torch device (default CPU)
    :param kwargs: passed to ``cls.load``
    :return: the model (typed ``Any``: callers use the attributes of their algorithm's policy)
    :raises FileNotFoundError: when the file does not exist
    :raises ValueError: for an unknown ``algo`` or a zip whose algorithm cannot be detected
    """
    p = Path(path)
    if not p.exists() and p.with_suffix(".zip").exists():
        p = p.with_suffix(".zip")
    if not p.exists():
        raise FileNotFoundError(f"model file not found: {path}")
    cls = algo_class(algo or detect_algo(p))
    return cls.load(p, device=device, **kwargs)
