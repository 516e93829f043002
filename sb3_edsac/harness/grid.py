"""``sb3-edsac grid``: algorithms x envs x seeds (x hyper-parameter overrides) as independent zoo runs on Ray.

Each grid point is one ``sb3-edsac train`` command run in a subprocess by a Ray task (``num_cpus`` per run), so a
crash, a seed or the zoo's global state never leaks between runs and a point is exactly what a user would run by
hand. All runs write into one zoo log folder (``-f``, default ``logs``) in the zoo layout ``<algo>/<env>_<N>/``;
:mod:`sb3_edsac.harness.zoo` reserves each folder atomically and writes a run record
(:mod:`~sb3_edsac.harness.zoo.run_record`) with the point's key and status.

- **Local** by default: ``ray.init(num_cpus=--num-cpus)`` on this machine; ``--address auto`` / ``ray://host:10001``
  joins a cluster (the log folder must then be on a filesystem every node sees, and each node needs this package).
- **Resumable**: points whose record says ``done`` are skipped; the others run again in a new folder
  (``--skip-failed`` reports them instead). A point whose newest attempt was stopped (``interrupted``: Ctrl-C or
  SIGTERM, which write a checkpoint where they stopped) or killed (its record still says ``running``: the machine
  went down) continues from that attempt's newest checkpoint with its replay buffer (``sb3-edsac train --resume``;
  the new folder's evaluations start with the carried ones, so its curve is the whole run's); a ``failed`` attempt,
  or one without a resumable checkpoint, starts from scratch. Run records of earlier attempts stay for debugging;
  :func:`sb3_edsac.harness.analysis.load_runs` ignores unfinished runs.
- **Results**: ``<folder>/grid_status.csv`` (one row per point: status, attempts, the folder it resumed from, exit
  code, run folder, log file) and ``<folder>/grid_results.csv``, the tidy table (algo, env, seed, tag, run, step,
  eval_return, eval_return_std, episode_length, n_episodes) of the grid's finished runs. Each run's output is in
  ``<folder>/grid_logs/``.
- **Progress**: while runs execute, ``[grid] runs done <d> / running <r> / failed <f> of <n>, elapsed <t> s`` on
  stderr every ``--progress-every`` seconds (default 5), one at the start and one at the end (``--quiet``: none; the
  per-run results and the summary still print). ``running`` counts the runs whose log file was written since this
  grid submitted them (Ray queues the rest until CPUs are free).

Usage::

    sb3-edsac grid --algos edsac edsac_m6 dsac --envs edsac/Highway-v0 --seeds 0 1 2 3 4 -f logs --num-cpus 8
    sb3-edsac grid --algos edsac --envs Pendulum-v1 --seeds 0 1 \\
        --override small batch_size:64 "policy_kwargs:dict(net_arch=[64, 64])" -- -n 5000 --eval-freq 1000

``--conf-dir DIR`` gives each point ``--conf-file DIR/<algo>.yml`` (e.g. the reduced-budget settings of the learning
benchmark for every algorithm: ``--conf-dir zoo_configs/reduced_budget -- --fixed-seed-eval 5000``).

Arguments after ``--`` go to every ``sb3-edsac train`` (``-params`` there is merged with ``--override``'s, the
override winning). Hyper-parameter search stays on rl_zoo3's Optuna path (see the README)::

    sb3-edsac train --algo edsac --env edsac/Highway-v0 -optimize --storage logs/edsac.log --study-name e1 \\
        --n-trials 20 --n-jobs 1        # start this same command on as many workers as you like
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sb3_edsac.harness.analysis.loading import TIDY_COLUMNS, load_run
from sb3_edsac.harness.zoo.argv import has_flag
from sb3_edsac.harness.zoo.resume import ZOO_EVALUATIONS, latest_checkpoint
from sb3_edsac.harness.zoo.run_record import iter_run_records

__all__ = [
    "RESUMABLE_STATUSES",
    "GridPoint",
    "build_points",
    "grid_progress_line",
    "main",
    "point_command",
    "resume_source",
    "run_grid",
    "scan_records",
]

RESUMABLE_STATUSES = ("interrupted", "running")
"""Run-record statuses of an attempt that the grid continues from its checkpoint: stopped by a signal, or killed
(a record still ``running`` when the grid starts belongs to a process that died, as the grid runs each point once).
A ``failed`` attempt raised an error, which its checkpoint may carry (a NaN, a bad setting), so it starts over."""

_PARAMS_FLAGS = ("-params", "--hyperparams")


@dataclass(frozen=True)
class GridPoint:
    """One zoo run of the grid.

    :param algo: zoo algorithm key
    :param env: gymnasium env id
    :param seed: training seed
    :param tag: override name ("" for none)
    :param params: zoo ``-params`` entries of the override (``key:value`` strings)
    """

    algo: str
    env: str
    seed: int
    tag: str = ""
    params: tuple[str, ...] = field(default=())

    @property
    def key(self) -> str:
        """Unique key stored in the run record: ``algo|env|seed|tag``."""
        return f"{self.algo}|{self.env}|{self.seed}|{self.tag}"

    @property
    def slug(self) -> str:
        """File-name-safe form of :attr:`key`."""
        return "".join(c if c.isalnum() or c in "-_." else "_" for c in self.key.replace("|", "__"))


def build_points(
    algos: Sequence[str], envs: Sequence[str], seeds: Sequence[int], overrides: Sequence[Sequence[str]] = ()
) -> list[GridPoint]:
    """The full grid, algo-major.

    :param algos: zoo algorithm keys
    :param envs: env ids
    :param seeds: seeds
    :param overrides: each ``[tag, key:value, ...]``; without any, one untagged point per (algo, env, seed)
    :return: the points
    :raises ValueError: for an empty axis, a malformed or duplicate override
    """
    for name, axis in (("algos", algos), ("envs", envs), ("seeds", seeds)):
        if not axis:
            raise ValueError(f"{name}: the grid needs at least one value")
    variants: list[tuple[str, tuple[str, ...]]] = [("", ())]
    if overrides:
        variants = []
        for override in overrides:
            tag, *params = override
            if not tag or ":" in tag or "|" in tag:
                raise ValueError(
                    f"--override {override!r}: the first value is a tag name (no ':' or '|'), then key:value entries"
                )
            bad = [p for p in params if ":" not in p]
            if bad:
                raise ValueError(f"--override {tag}: entries must be key:value, got {bad}")
            variants.append((tag, tuple(params)))
        tags = [t for t, _ in variants]
        if len(set(tags)) != len(tags):
            raise ValueError(f"--override tags must be unique, got {tags}")
    return [GridPoint(a, e, int(s), t, p) for a in algos for e in envs for t, p in variants for s in seeds]


def _split_params(extra: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split ``-params a:b c:d`` out of the pass-through arguments (the zoo keeps only the last ``-params``).

    :param extra: the arguments given after ``--``
    :return: ``(the other arguments, the -params entries)``
    """
    rest: list[str] = []
    params: list[str] = []
    i = 0
    while i < len(extra):
        if extra[i] in _PARAMS_FLAGS:
            i += 1
            while i < len(extra) and not (extra[i].startswith("-") and extra[i][1:2].isalpha()):
                params.append(extra[i])
                i += 1
            continue
        rest.append(extra[i])
        i += 1
    return rest, params


def point_command(
    point: GridPoint,
    folder: str | Path,
    extra: Sequence[str] = (),
    python: str | None = None,
    num_threads: int = 1,
    conf_dir: str | Path | None = None,
    resume: str | Path | None = None,
) -> list[str]:
    """The ``sb3-edsac train`` command of one point.

    :param point: the grid point
    :param folder: the zoo log folder (``-f``)
    :param extra: arguments for every run (``-params`` merged with the override's)
    :param python: interpreter (default: this one)
    :param num_threads: torch threads of the run (``--num-threads``) unless ``extra`` sets it
    :param conf_dir: folder of ``<algo>.yml`` files: each point gets ``--conf-file <conf_dir>/<algo>.yml`` (e.g.
        ``zoo_configs/reduced_budget``); ``None``: the zoo's default lookup (``zoo_configs/<algo>.yml``)
    :param resume: run folder of an earlier attempt to continue (``--resume``, :func:`resume_source`), else ``None``
    :return: the argument vector
    """
    rest, params = _split_params(extra)
    cmd = [
        python or sys.executable,
        "-m",
        "sb3_edsac",
        "train",
        "--algo",
        point.algo,
        "--env",
        point.env,
        "--seed",
        str(point.seed),
        "-f",
        str(folder),
        "--run-key",
        point.key,
        "--run-tag",
        point.tag,
        *rest,
    ]
    if conf_dir is not None:
        cmd += ["--conf-file", str(Path(conf_dir).resolve() / f"{point.algo}.yml")]
    if "--num-threads" not in rest:
        cmd += ["--num-threads", str(num_threads)]
    if resume is not None:
        cmd += ["--resume", str(resume)]
    params = params + list(point.params)
    if params:
        cmd += ["-params", *params]
    return cmd


def scan_records(folder: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Run records under a zoo log folder, by grid key (oldest attempt first).

    :param folder: zoo log folder
    :return: ``{key: [record + {"path": run folder}, ...]}`` for records that have a key
    """
    out: dict[str, list[dict[str, Any]]] = {}
    for run_dir, record in iter_run_records(folder):  # a record being written is skipped (only foreign files can be)
        key = record.get("run_key")
        if key:
            out.setdefault(key, []).append({**record, "path": str(run_dir)})
    for records in out.values():
        records.sort(key=lambda r: r.get("started") or 0.0)
    return out


def resume_source(attempts: Sequence[dict[str, Any]]) -> str | None:
    """The run folder a point continues from: its newest attempt's, if that attempt may resume and can.

    The newest attempt must have a :data:`RESUMABLE_STATUSES` status and a checkpoint with its replay buffer, in its
    own folder or, if it stopped before its first checkpoint, in the folder it had itself resumed from.

    :param attempts: the point's run records, oldest first (:func:`scan_records`)
    :return: the folder for ``--resume``, or ``None`` to start from scratch
    """
    if not attempts or attempts[-1].get("status") not in RESUMABLE_STATUSES:
        return None
    newest = attempts[-1]
    folders = [Path(newest["path"])]
    if newest.get("resumed_from"):
        folders.append(Path(newest["resumed_from"]).parent)
    for folder in folders:
        try:
            _, buffer, _ = latest_checkpoint(folder)
        except FileNotFoundError:
            continue
        if buffer is not None:
            return str(folder)
    return None


def _run_subprocess(cmd: list[str], log_file: str, cwd: str, threads: int) -> dict[str, Any]:
    """Body of the Ray task: run one zoo command, output to ``log_file``.

    :param cmd: the ``sb3-edsac train`` command (:func:`point_command`)
    :param log_file: file that receives the command line, then its stdout and stderr
    :param cwd: working directory of the run
    :param threads: ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS`` of the run
    :return: ``{"rc": exit code, "seconds": wall time (s)}``
    """
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads), MPLBACKEND="Agg")
    env.setdefault("SDL_VIDEODRIVER", "dummy")
    start = time.time()
    Path(log_file).parent.mkdir(parents=True, exist_ok=True)
    with open(log_file, "w") as log:
        log.write(" ".join(cmd) + "\n\n")
        log.flush()
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=cwd, env=env, check=False).returncode
    return {"rc": rc, "seconds": time.time() - start}


def grid_progress_line(done: int, running: int, failed: int, total: int, elapsed_s: float) -> str:
    """Format one progress line of the grid (a pure function of its arguments).

    :param done: runs finished successfully
    :param running: runs started and not yet finished
    :param failed: runs that failed
    :param total: runs this grid executes (points already done or not retried are not counted)
    :param elapsed_s: time since the runs were submitted (s)
    :return: ``"[grid] runs done 3 / running 2 / failed 1 of 8, elapsed 125 s"``
    """
    return f"[grid] runs done {done} / running {running} / failed {failed} of {total}, elapsed {elapsed_s:.0f} s"


def _mtime_ns(path: str) -> int | None:
    """Modification time of a file.

    :param path: the file
    :return: its ``st_mtime_ns`` (ns), ``None`` when it does not exist
    """
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return None


def _tail(path: str, n: int = 5) -> str:
    """The last lines of a log file, on one line.

    :param path: the file
    :param n: number of lines
    :return: the lines joined by ``" | "`` (``""`` when the file cannot be read)
    """
    try:
        return " | ".join(Path(path).read_text().strip().splitlines()[-n:])
    except OSError:
        return ""


def run_grid(
    points: Sequence[GridPoint],
    folder: str | Path = "logs",
    extra: Sequence[str] = (),
    num_cpus: int | None = None,
    address: str | None = None,
    cpus_per_run: float = 1.0,
    retry_failed: bool = True,
    python: str | None = None,
    verbose: bool = True,
    progress: bool | Callable[[str], None] = True,
    progress_every_s: float = 5.0,
    conf_dir: str | Path | None = None,
) -> tuple[Any, Any]:
    """Run the points that have not finished, on Ray, then gather the status and the tidy table.

    :param points: grid points (:func:`build_points`)
    :param folder: zoo log folder shared by all runs
    :param extra: arguments passed to every ``sb3-edsac train``
    :param num_cpus: CPUs of the local Ray instance (ignored with ``address``; default: all)
    :param address: Ray cluster address (``"auto"``, ``"ray://host:10001"``); ``None`` starts a local instance
    :param cpus_per_run: Ray CPUs reserved per run (also its torch thread count, rounded up)
    :param retry_failed: run failed / interrupted points again (else report them as failed)
    :param python: interpreter for the runs (default: this one; set it when cluster nodes differ)
    :param verbose: print each run's result and the summary
    :param progress: :func:`grid_progress_line` lines while runs execute (``True``: stderr, a callable: receives each
        line, ``False``: none)
    :param progress_every_s: seconds between two progress lines (s; also the period at which Ray is polled)
    :param conf_dir: folder of per-algorithm zoo configs (see :func:`point_command`)
    :return: ``(status, results)`` pandas frames, also written to ``grid_status.csv`` / ``grid_results.csv``
    """
    if not progress_every_s > 0:
        raise ValueError(f"progress_every_s must be > 0, got {progress_every_s}")
    emit = progress if callable(progress) else (lambda text: print(text, file=sys.stderr, flush=True)) if progress else None

    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    logs = folder / "grid_logs"
    threads = max(1, int(-(-cpus_per_run // 1)))
    records = scan_records(folder)
    status: dict[str, dict[str, Any]] = {}
    todo: list[GridPoint] = []
    for point in points:
        attempts = records.get(point.key, [])
        done = [r for r in attempts if r.get("status") == "done"]
        row = {
            "key": point.key,
            "algo": point.algo,
            "env": point.env,
            "seed": point.seed,
            "tag": point.tag,
            "attempts": len(attempts),
            "resumed_from": None,
            "rc": None,
            "log": str(logs / f"{point.slug}.log"),
        }
        if done:
            status[point.key] = {**row, "status": "skipped (done)", "run": done[-1]["path"]}
        elif attempts and not retry_failed:
            status[point.key] = {**row, "status": f"failed ({attempts[-1].get('status')})", "run": attempts[-1]["path"]}
        else:
            todo.append(point)
            status[point.key] = {**row, "status": "pending", "run": None, "resumed_from": resume_source(attempts)}
    if verbose:
        n_resumed = sum(status[p.key]["resumed_from"] is not None for p in todo)
        print(
            f"grid: {len(points)} points, {len(points) - len(todo)} already finished or not retried, {len(todo)} to run "
            f"({n_resumed} from a checkpoint)"
        )
    if todo:
        import ray  # optional extra (zoo): only a grid with points to run starts Ray

        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=cpus_per_run, max_retries=0)(_run_subprocess)
            stale = {p.key: _mtime_ns(status[p.key]["log"]) for p in todo}  # a started run rewrites its log
            n_done = n_failed = 0
            if emit is not None:
                emit(grid_progress_line(0, 0, 0, len(todo), 0.0))
            t0 = time.perf_counter()
            next_line = t0 + progress_every_s
            pending = {
                task.remote(
                    point_command(p, folder, extra, python, threads, conf_dir, status[p.key]["resumed_from"]),
                    status[p.key]["log"],
                    os.getcwd(),
                    threads,
                ): p
                for p in todo
            }

            def line() -> str:
                """:return: the progress line of now (a run counts as running once it rewrote its log file)"""
                running = sum(_mtime_ns(status[p.key]["log"]) not in (None, stale[p.key]) for p in pending.values())
                return grid_progress_line(n_done, running, n_failed, len(todo), time.perf_counter() - t0)

            while pending:
                timeout = max(0.0, next_line - time.perf_counter()) if emit is not None else None
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=timeout)
                if ready:
                    point = pending.pop(ready[0])
                    try:
                        result = ray.get(ready[0])
                        rc = int(result["rc"])
                    except Exception as exc:  # a worker died: report it as a failure of this point
                        rc, result = -1, {"error": repr(exc)}
                    latest = scan_records(folder).get(point.key, [])
                    ok = rc == 0 and bool(latest) and latest[-1].get("status") == "done"
                    status[point.key].update(
                        rc=rc,
                        attempts=len(latest),
                        run=latest[-1]["path"] if latest else None,
                        status="done" if ok else "failed",
                    )
                    n_done, n_failed = n_done + ok, n_failed + (not ok)
                    if verbose:
                        msg = "done" if ok else f"FAILED (exit {rc}; {_tail(status[point.key]['log'])})"
                        print(f"grid: {point.key}: {msg}", flush=True)
                if emit is not None and pending and time.perf_counter() >= next_line:
                    emit(line())
                    next_line = time.perf_counter() + progress_every_s
            if emit is not None:
                emit(line())
        finally:
            ray.shutdown()
    status_frame = pd.DataFrame(
        list(status.values()),
        columns=["key", "algo", "env", "seed", "tag", "status", "attempts", "resumed_from", "rc", "run", "log"],
    )
    status_frame.to_csv(folder / "grid_status.csv", index=False)
    finished = status_frame[status_frame["status"].isin(["done", "skipped (done)"])]
    frames = [load_run(r) for r in finished["run"] if (Path(r) / ZOO_EVALUATIONS).is_file()]
    frames = [f for f in frames if len(f)]
    results = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=TIDY_COLUMNS)
    results.to_csv(folder / "grid_results.csv", index=False)
    failed = status_frame[status_frame["status"].str.startswith("failed")]
    if verbose:
        print(
            f"grid: {len(status_frame) - len(failed)} finished, {len(failed)} failed; "
            f"status {folder / 'grid_status.csv'}, results {folder / 'grid_results.csv'}"
        )
        for row in failed.itertuples():
            print(f"grid: failed {row.key}: log {row.log} (rerun the same command to retry)")
    return status_frame, results


def main(argv: Sequence[str] | None = None) -> int:
    """``sb3-edsac grid``.

    :param argv: command-line arguments (see ``sb3-edsac grid --help``)
    :return: 0 when every point finished, 1 when some failed, 2 for bad arguments
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in args_list:
        i = args_list.index("--")
        args_list, extra = args_list[:i], args_list[i + 1 :]
    parser = argparse.ArgumentParser(
        prog="sb3-edsac grid", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algos", nargs="+", required=True, help="zoo algorithm keys (edsac, dsac, sac, ...)")
    parser.add_argument("--envs", nargs="+", required=True, help="env ids (edsac/Highway-v0, Pendulum-v1, ...)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], help="seeds (paper: five runs)")
    parser.add_argument(
        "--override",
        nargs="+",
        action="append",
        default=[],
        metavar="TAG_OR_KEY:VALUE",
        help="a tagged hyper-parameter override: TAG key:value ... (repeatable; each is a grid axis value)",
    )
    parser.add_argument("-f", "--folder", default="logs", help="zoo log folder shared by all runs")
    parser.add_argument(
        "--conf-dir",
        default=None,
        help="folder of <algo>.yml zoo configs, one per algorithm (e.g. zoo_configs/reduced_budget); default: zoo_configs/",
    )
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)")
    parser.add_argument("--address", default=None, help="Ray cluster address (auto, ray://host:10001); default: local")
    parser.add_argument("--cpus-per-run", type=float, default=1.0, help="Ray CPUs (and torch threads) per run")
    parser.add_argument("--skip-failed", action="store_true", help="do not retry points that failed before")
    parser.add_argument("--python", default=None, help="interpreter for the runs (default: this one)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    parser.add_argument("--quiet", action="store_true", help="no [grid] progress lines (results and summary still print)")
    parser.add_argument(
        "--progress-every", type=float, default=5.0, metavar="SECONDS", help="seconds between two [grid] progress lines (> 0)"
    )
    args = parser.parse_args(args_list)
    try:
        points = build_points(args.algos, args.envs, args.seeds, args.override)
    except ValueError as exc:
        parser.error(str(exc))
    if args.conf_dir is not None:
        if has_flag(extra, "--conf-file", "-conf"):
            parser.error("--conf-dir and a --conf-file after -- are exclusive")
        files = [Path(args.conf_dir) / f"{a}.yml" for a in args.algos]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            parser.error(f"--conf-dir {args.conf_dir}: no config for {', '.join(missing)}")
    if args.dry_run:
        folder = Path(args.folder).resolve()
        records = scan_records(folder) if folder.is_dir() else {}
        for p in points:
            resume = resume_source(records.get(p.key, []))
            print(" ".join(point_command(p, folder, extra, args.python, conf_dir=args.conf_dir, resume=resume)))
        return 0
    if not args.progress_every > 0:
        parser.error(f"--progress-every must be > 0, got {args.progress_every}")
    status, _ = run_grid(
        points,
        args.folder,
        extra,
        args.num_cpus,
        args.address,
        args.cpus_per_run,
        retry_failed=not args.skip_failed,
        python=args.python,
        progress=not args.quiet,
        progress_every_s=args.progress_every,
        conf_dir=args.conf_dir,
    )
    return 1 if status["status"].str.startswith("failed").any() else 0
