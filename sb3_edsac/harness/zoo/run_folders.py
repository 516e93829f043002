"""Unique run folders: the zoo picks ``<env>_<N>`` as 1 + the largest existing N, so two runs started together can
write into one folder; :func:`reserve_run_dir` takes the folder with an atomic ``mkdir`` instead, keeping the zoo
layout ``<log-folder>/<algo>/<env>_<N>/``. :func:`saved_hyperparams` reads the hyper-parameters the zoo saves in a
run folder (``<EnvName>/config.yml``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

__all__ = ["reserve_run_dir", "saved_hyperparams"]


def saved_hyperparams(run_dir: str | Path) -> tuple[Path, dict[str, Any]] | None:
    """The hyper-parameters a zoo run saved (``<run_dir>/<EnvName>/config.yml``, the first by name).

    :param run_dir: a zoo run folder (``<log-folder>/<algo>/<env>_<N>``)
    :return: ``(path of config.yml, {key: value})``, or ``None`` when the folder has no such file
    """
    config = next(iter(sorted(Path(run_dir).glob("*/config.yml"))), None)
    if config is None:
        return None
    # the zoo dumps an OrderedDict of [key, value] pairs: needs the unsafe loader (our own files only)
    return config, dict(yaml.load(config.read_text(), Loader=yaml.UnsafeLoader))


def reserve_run_dir(log_path: str, env_name: str, suffix: str = "") -> str:
    """Create ``<log_path>/<env_name>_<N><suffix>`` with the smallest free ``N`` above the latest, atomically.

    ``os.mkdir`` fails when the folder exists, so two processes can never get the same folder.

    :param log_path: ``<log-folder>/<algo>/``
    :param env_name: the zoo's env name (``/`` replaced by ``-``)
    :param suffix: the zoo's ``-uuid`` suffix, if any
    :return: the created folder
    """
    from rl_zoo3.utils import get_latest_run_id  # optional extra (zoo): the zoo's own numbering of run folders

    os.makedirs(log_path, exist_ok=True)
    run_id = get_latest_run_id(log_path, env_name) + 1
    while True:
        path = os.path.join(log_path, f"{env_name}_{run_id}{suffix}")
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            run_id += 1
