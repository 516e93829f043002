"""Unique run folders: the zoo picks ``<env>_<N>`` as 1 + the largest existing N, so two runs started together can
write into one folder; :func:`reserve_run_dir` takes the folder with an atomic ``mkdir`` instead, keeping the zoo
layout ``<log-folder>/<algo>/<env>_<N>/``."""

from __future__ import annotations

import os

__all__ = ["reserve_run_dir"]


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
