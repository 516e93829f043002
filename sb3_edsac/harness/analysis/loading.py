"""Load RL-Zoo run folders into one tidy table (one row per run and evaluation).

Layout read (the zoo's, see :mod:`sb3_edsac.harness.zoo`): ``<root>/<algo>/<EnvName>_<N>[_uuid]/evaluations.npz`` with
``timesteps (n_eval,)``, ``results (n_eval, n_episodes)``, ``ep_lengths (n_eval, n_episodes)``. The env id and the
seed come from the run record (:mod:`sb3_edsac.harness.zoo.run_record`) written by ``sb3-edsac train`` or, for plain
zoo runs, from ``<run>/<EnvName>/args.yml``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from sb3_edsac.harness.evaluation.fixed_seed import EVALUATIONS_FILE, RUN_CONFIG_FILE, read_evaluations
from sb3_edsac.harness.zoo.resume import ZOO_EVALUATIONS
from sb3_edsac.harness.zoo.run_record import read_run_record

__all__ = ["TIDY_COLUMNS", "final_returns", "find_runs", "load_fixed_seed_study", "load_run", "load_runs", "load_study"]

#: Columns of the tidy table. ``eval_return`` / ``episode_length`` are means over the evaluation episodes at ``step``
#: (returns are sums of env rewards, unitless; lengths in env steps); ``eval_return_std`` is their spread.
TIDY_COLUMNS: list[str] = [
    "algo",
    "env",
    "seed",
    "tag",
    "run",
    "step",
    "eval_return",
    "eval_return_std",
    "episode_length",
    "n_episodes",
]


def _run_meta(run_dir: Path) -> dict[str, Any]:
    """algo, env, seed, tag, status of one run folder (run record first, else the zoo's args.yml).

    :param run_dir: a zoo run folder
    :return: ``{"algo", "env", "seed", "tag", "status"}`` (``None`` where neither file says)
    :raises ValueError: for a run record that is not a JSON object
    """
    meta: dict[str, Any] = {"algo": run_dir.parent.name, "env": None, "seed": None, "tag": "", "status": None}
    data = read_run_record(run_dir)
    if data is not None:
        meta.update({k: data.get(k) for k in ("algo", "env", "seed", "status")})
        meta["tag"] = data.get("tag") or ""
    if meta["env"] is None or meta["seed"] is None:
        for args_file in run_dir.glob("*/args.yml"):
            # the zoo dumps an OrderedDict of [key, value] pairs: needs the unsafe loader (our own files only)
            args = yaml.load(args_file.read_text(), Loader=yaml.UnsafeLoader)
            args = dict(args) if not isinstance(args, dict) else args
            meta["env"] = meta["env"] or str(args.get("env"))
            meta["seed"] = meta["seed"] if meta["seed"] is not None else args.get("seed")
            break
    return meta


def find_runs(root: str | Path) -> list[Path]:
    """Run folders under a zoo log root that hold ``evaluations.npz``.

    :param root: the zoo's ``-f`` folder (``<root>/<algo>/<env>_<N>/``)
    :return: sorted run folders
    """
    return sorted(p.parent for p in Path(root).glob(f"*/*/{ZOO_EVALUATIONS}"))


def load_run(run_dir: str | Path) -> pd.DataFrame:
    """One run's evaluations as tidy rows.

    :param run_dir: a zoo run folder
    :return: a frame with :data:`TIDY_COLUMNS` (empty when the run has no evaluation yet)
    """
    run_dir = Path(run_dir)
    meta = _run_meta(run_dir)
    with np.load(run_dir / ZOO_EVALUATIONS) as data:
        steps = np.asarray(data["timesteps"], dtype=np.int64)
        results = np.asarray(data["results"], dtype=float).reshape(len(steps), -1)
        lengths = np.asarray(data["ep_lengths"], dtype=float).reshape(len(steps), -1)
    return pd.DataFrame(
        {
            "algo": meta["algo"],
            "env": meta["env"],
            "seed": pd.array([meta["seed"]] * len(steps), dtype="Int64"),
            "tag": meta["tag"],
            "run": str(run_dir),
            "step": steps,
            "eval_return": results.mean(axis=1) if results.size else np.full(len(steps), np.nan),
            "eval_return_std": results.std(axis=1) if results.size else np.full(len(steps), np.nan),
            "episode_length": lengths.mean(axis=1) if lengths.size else np.full(len(steps), np.nan),
            "n_episodes": results.shape[1],
        },
        columns=TIDY_COLUMNS,
    )


def load_runs(
    roots: str | Path | Iterable[str | Path],
    algos: Iterable[str] | None = None,
    envs: Iterable[str] | None = None,
    include_unfinished: bool = False,
) -> pd.DataFrame:
    """All runs under one or more zoo log roots as one tidy table (:data:`TIDY_COLUMNS`).

    Runs whose record says ``failed`` / ``running`` / ``interrupted`` are left out unless ``include_unfinished``
    (a grid retry would otherwise count one seed twice). Plain zoo runs (no record) are kept.

    :param roots: zoo ``-f`` folders
    :param algos: keep only these algorithm keys
    :param envs: keep only these env ids (e.g. ``"edsac/Highway-v0"``)
    :param include_unfinished: keep runs that did not finish
    :return: the tidy table, sorted by algo, env, seed, step
    """
    if isinstance(roots, str | Path):
        roots = [roots]
    keep_algos = set(algos) if algos is not None else None
    keep_envs = set(envs) if envs is not None else None
    frames = []
    for root in roots:
        for run_dir in find_runs(root):
            meta = _run_meta(run_dir)
            if keep_algos is not None and meta["algo"] not in keep_algos:
                continue
            if keep_envs is not None and meta["env"] not in keep_envs:
                continue
            if not include_unfinished and meta["status"] not in (None, "done"):
                continue
            frame = load_run(run_dir)
            if len(frame):
                frames.append(frame)
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in TIDY_COLUMNS})
    table = pd.concat(frames, ignore_index=True)
    return table.sort_values(["algo", "env", "seed", "step"], kind="stable").reset_index(drop=True)


def final_returns(table: pd.DataFrame, last_k: int = 1) -> pd.DataFrame:
    """Final return per run: the mean of its last ``last_k`` evaluations.

    :param table: a tidy table from :func:`load_runs`
    :param last_k: number of final evaluations averaged per run
    :return: one row per run: algo, env, tag, seed, run, step (of the last evaluation), final_return
    :raises ValueError: for ``last_k < 1``
    """
    if last_k < 1:
        raise ValueError(f"last_k={last_k!r}: expected >= 1")
    rows = []
    for (algo, env, tag, seed, run), group in table.groupby(["algo", "env", "tag", "seed", "run"], sort=True, dropna=False):
        group = group.sort_values("step")
        tail = group.tail(last_k)
        rows.append(
            {
                "algo": algo,
                "env": env,
                "tag": tag,
                "seed": seed,
                "run": run,
                "step": int(tail["step"].iloc[-1]),
                "final_return": float(tail["eval_return"].mean()),
            }
        )
    return pd.DataFrame(rows, columns=["algo", "env", "tag", "seed", "run", "step", "final_return"])


def _fixed_seed_runs(folder: Path, include_unfinished: bool) -> list[tuple[Path, dict[str, Any]]]:
    """The run folders with fixed-seed evaluations under ``folder``, each with its algo, env and seed.

    :param folder: a learning-benchmark study folder (``seed_<k>/``), a zoo log root (``<algo>/<run>/``), one algorithm's
        folder of a zoo log root (``<run>/``) or one run folder
    :param include_unfinished: keep zoo runs whose record says ``failed`` / ``running`` / ``interrupted``
    :return: ``(run folder, {"algo", "env", "seed"})`` pairs, sorted by folder
    """
    runs = []
    logs = {log for pattern in ("", "*/", "*/*/") for log in folder.glob(pattern + EVALUATIONS_FILE)}
    for log in sorted(logs):
        run_dir = log.parent
        config_file = run_dir / RUN_CONFIG_FILE
        if config_file.is_file():  # benchmarks/learning.py run (evaluates on edsac/Highway-v0)
            config = json.loads(config_file.read_text())
            runs.append((run_dir, {"algo": str(config["algo"]), "env": "edsac/Highway-v0", "seed": int(config["seed"])}))
        elif read_run_record(run_dir) is not None:  # sb3-edsac train --fixed-seed-eval (on its training env)
            meta = _run_meta(run_dir)
            if include_unfinished or meta["status"] in (None, "done"):
                runs.append((run_dir, {"algo": meta["algo"], "env": meta["env"], "seed": meta["seed"]}))
    return runs


def load_fixed_seed_study(folder: str | Path, tag: str = "", include_unfinished: bool = False) -> pd.DataFrame:
    """Fixed-seed evaluations (``evaluations.jsonl``) of a study as tidy rows.

    Two kinds of run folder are read: the learning benchmark's (``<folder>/seed_<k>/`` with ``config.json``, written
    by ``benchmarks/learning.py run``) and ``sb3-edsac train --fixed-seed-eval`` runs (the zoo layout
    ``<folder>/<algo>/<run>/`` with a run record, e.g. a grid's log folder). Each evaluation line holds the per-episode
    ``returns`` of the fixed-seed episodes at ``steps``; the algorithm key and seed come from ``config.json`` or the
    run record, so E-DSAC, DSAC and the presets land in the same comparisons.

    :param folder: the study folder (the ``--out`` of ``benchmarks/learning.py run``), a zoo log root, one algorithm's
        folder in it, or one run folder
    :param tag: label that tells runs of one algorithm apart (e.g. ``"n5"``); ``""`` for none
    :param include_unfinished: keep zoo runs that did not finish (a grid retry would otherwise count one seed twice)
    :return: a frame with :data:`TIDY_COLUMNS`
    :raises FileNotFoundError: when no run folder has evaluations
    """
    folder = Path(folder)
    frames = []
    for run_dir, meta in _fixed_seed_runs(folder, include_unfinished):
        records = read_evaluations(run_dir)
        if not records:
            continue
        returns = [np.asarray(r["returns"], dtype=float) for r in records]
        frames.append(
            pd.DataFrame(
                {
                    "algo": meta["algo"],
                    "env": meta["env"],
                    "seed": pd.array([meta["seed"]] * len(records), dtype="Int64"),
                    "tag": tag,
                    "run": str(run_dir),
                    "step": np.asarray([int(r["steps"]) for r in records], dtype=np.int64),
                    "eval_return": [float(x.mean()) for x in returns],
                    "eval_return_std": [float(x.std()) for x in returns],
                    "episode_length": [float(np.mean(r["lengths"])) for r in records],
                    "n_episodes": [len(x) for x in returns],
                },
                columns=TIDY_COLUMNS,
            )
        )
    if not frames:
        raise FileNotFoundError(
            f"{folder}: no {EVALUATIONS_FILE} in seed_*/ or zoo run folders "
            "(run benchmarks/learning.py run or sb3-edsac train --fixed-seed-eval first)"
        )
    return pd.concat(frames, ignore_index=True)


def load_study(spec_file: str | Path) -> dict[str, pd.DataFrame]:
    """The comparisons of a study file: each one's learning-benchmark runs, cut at its env-step budget.

    The file (e.g. ``studies/paper_reproduction/runs.json``) reads
    ``{"comparisons": {name: {"max_step": int, "studies": {algo: folder}}}}``, folders relative to the file.

    :param spec_file: the study file
    :return: comparison name -> tidy table (:data:`TIDY_COLUMNS`) of its runs with ``step <= max_step``
    :raises ValueError: when a comparison lacks ``max_step`` / ``studies`` or a folder holds another algorithm
    """
    spec_file = Path(spec_file)
    comparisons = json.loads(spec_file.read_text()).get("comparisons")
    if not isinstance(comparisons, dict) or not comparisons:
        raise ValueError(f"{spec_file}: expected a non-empty 'comparisons' object")
    tables = {}
    for name, comparison in comparisons.items():
        missing = {"max_step", "studies"} - set(comparison)
        if missing:
            raise ValueError(f"{spec_file}: comparison {name!r} lacks {sorted(missing)}")
        frames = []
        for algo, folder in comparison["studies"].items():
            frame = load_fixed_seed_study(spec_file.parent / folder)
            if set(frame["algo"]) != {algo}:
                raise ValueError(f"{spec_file}: {name}.studies.{algo} = {folder!r} holds runs of {sorted(set(frame['algo']))}")
            frames.append(frame)
        table = pd.concat(frames, ignore_index=True)
        tables[name] = table[table["step"] <= int(comparison["max_step"])].reset_index(drop=True)
    return tables
