"""Where our zoo YAML files are: ``zoo_configs/<algo>.yml`` (one entry per env id, the zoo's format)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["CONFIGS_ENV_VAR", "find_config", "zoo_configs_dir"]

#: Environment variable that overrides the configs folder.
CONFIGS_ENV_VAR = "SB3_EDSAC_ZOO_CONFIGS"
#: The folder holding the ``sb3_edsac`` package in a checkout or an editable install (``<root>/sb3_edsac/harness/zoo/``).
_SOURCE_ROOT = Path(__file__).resolve().parents[3]


def zoo_configs_dir() -> Path:
    """Folder holding ``<algo>.yml``: ``$SB3_EDSAC_ZOO_CONFIGS``, else ``zoo_configs/`` next to the package source
    (a checkout or an editable install), else ``<prefix>/share/sb3-edsac/zoo_configs`` (a wheel install, see
    ``[options.data_files]`` in setup.cfg), else ``./zoo_configs``.

    :return: the folder (it may not exist when none of the candidates does; :func:`find_config` then finds nothing)
    """
    env = os.environ.get(CONFIGS_ENV_VAR)
    candidates = [Path(env)] if env else []
    candidates += [
        _SOURCE_ROOT / "zoo_configs",
        Path(sys.prefix) / "share" / "sb3-edsac" / "zoo_configs",
        Path.cwd() / "zoo_configs",
    ]
    for path in candidates:
        if path.is_dir():
            return path
    return candidates[0]


def find_config(algo: str) -> Path | None:
    """Our YAML for ``algo`` (``zoo_configs/<algo>.yml``), or ``None`` (the zoo then uses its own file).

    :param algo: zoo algorithm key, e.g. ``"edsac"`` or ``"sac"``
    :return: the path when it exists
    """
    path = zoo_configs_dir() / f"{algo}.yml"
    return path if path.is_file() else None
