"""The run record: ``sb3_edsac_run.json`` in each zoo run folder, written by ``sb3-edsac train``, read by the grid and
the analysis. This module is its one definition: the file name, the writer and the readers.

Fields (JSON object; every write merges into what is there):

- at the start: ``algo``, ``env``, ``seed``, ``run_key`` (the grid point, or ``null``), ``tag`` (hyper-parameter
  override label, ``""`` for none), ``status`` = ``"running"``, ``n_timesteps`` = ``null``, ``started`` (Unix time, s),
  ``pid``, ``argv`` (the zoo command line), ``resumed_from`` (checkpoint zip, or ``null``);
- at the end: ``status`` = ``"done"`` (the ``-n`` budget was reached) or ``"interrupted"`` (Ctrl-C or SIGTERM; the run
  folder then has a checkpoint at ``num_timesteps``, :mod:`~sb3_edsac.harness.zoo.interruption`), ``n_timesteps`` (the steps
  the zoo was asked for), ``num_timesteps`` (the model's step counter), ``finished`` (Unix time, s);
- on an exception: ``status`` = ``"failed"``, ``error`` (type and message, at most 2000 characters).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["RUN_RECORD", "iter_run_records", "read_run_record", "record_path", "write_run_record"]

#: File name of the run record inside a run folder.
RUN_RECORD = "sb3_edsac_run.json"


def record_path(run_dir: str | Path) -> Path:
    """The run record file of a run folder.

    :param run_dir: a zoo run folder (``<log-folder>/<algo>/<env>_<N>``)
    :return: ``run_dir / RUN_RECORD`` (it may not exist)
    """
    return Path(run_dir) / RUN_RECORD


def read_run_record(run_dir: str | Path) -> dict[str, Any] | None:
    """The run record of a run folder.

    :param run_dir: a zoo run folder
    :return: the record, or ``None`` when the folder has none (a plain rl_zoo3 run)
    :raises ValueError: when the file is not a JSON object (``json.JSONDecodeError`` is a ``ValueError``)
    """
    path = record_path(run_dir)
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if not isinstance(record, dict):
        raise ValueError(f"{path}: a run record must be a JSON object, got {type(record).__name__}")
    return record


def write_run_record(run_dir: str | Path, **fields: Any) -> None:
    """Merge ``fields`` into the run record of ``run_dir`` (temp file, then rename: readers never see half a record).

    :param run_dir: the run folder (must exist)
    :param fields: JSON-serialisable values
    """
    path = record_path(run_dir)
    record = read_run_record(run_dir) or {}
    record.update(fields)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
    os.replace(tmp, path)


def iter_run_records(root: str | Path) -> Iterator[tuple[Path, dict[str, Any]]]:
    """The run records under a zoo log folder (layout ``<root>/<algo>/<run>/``), unreadable ones left out.

    :param root: the zoo's ``-f`` folder
    :return: ``(run folder, record)`` pairs in file-system order; a record that cannot be read or parsed (only a
        foreign file can be: writes are atomic) is skipped
    """
    for path in Path(root).glob(f"*/*/{RUN_RECORD}"):
        try:
            record = read_run_record(path.parent)
        except (OSError, ValueError):
            continue
        if record is not None:
            yield path.parent, record
