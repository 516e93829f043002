"""Loading saved SB3 models without knowing their class: the algorithm is read from the zip's ``data`` entry.

Used by the evaluation CLI and by :mod:`sb3_edsac.harness.export` (``sb3-edsac evaluate --policy model.zip``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

__all__ = ["ALGO_NAMES", "algo_class", "detect_algo", "load_model"]

#: Names accepted by ``--algo`` (case-insensitive). E-SAC / E-TD3 / E-DDPG are SB3's classes with ESC policy_kwargs,
#: so their zips load with those classes as well.
ALGO_NAMES: tuple[str, ...] = ("edsac", "dsac", "esac", "etd3", "eddpg", "sac", "td3", "ddpg", "tqc")


def algo_class(name: str) -> type:
    """The model class for an algorithm name.

    :param name: one of :data:`ALGO_NAMES` (case-insensitive)
    :return: the class (with a ``load`` classmethod)
    :raises ValueError: naming the unknown algorithm
    """
    key = name.lower().replace("-", "")
    if key == "edsac":
        from sb3_edsac.edsac import EDSAC

        return EDSAC
    if key == "dsac":
        from sb3_edsac.dsac import DSAC

        return DSAC
    if key in ("esac", "etd3", "eddpg"):
        from sb3_edsac import presets

        return {"esac": presets.ESAC, "etd3": presets.ETD3, "eddpg": presets.EDDPG}[key]
    if key in ("sac", "td3", "ddpg"):
        import stable_baselines3 as sb3

        return {"sac": sb3.SAC, "td3": sb3.TD3, "ddpg": sb3.DDPG}[key]
    if key == "tqc":
        from sb3_contrib import TQC

        return TQC
    raise ValueError(f"unknown algo {name!r}; expected one of {ALGO_NAMES}")


def detect_algo(path: str | Path) -> str:
    """Guess the algorithm of a saved SB3 zip from its policy class module (and TD3/DDPG from ``policy_delay``).

    :param path: the ``.zip`` saved by ``model.save``
    :return: an algorithm name of :data:`ALGO_NAMES`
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
    :param algo: algorithm name (default: :func:`detect_algo`)
    :param device: torch device (default CPU)
    :param kwargs: passed to ``cls.load``
    :return: the model
    :raises FileNotFoundError: when the file does not exist
    """
    p = Path(path)
    if not p.exists() and p.with_suffix(".zip").exists():
        p = p.with_suffix(".zip")
    if not p.exists():
        raise FileNotFoundError(f"model file not found: {path}")
    cls = algo_class(algo or detect_algo(p))
    return cls.load(p, device=device, **kwargs)
