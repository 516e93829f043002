"""Who drove the warm-up: the driver's and the learner's env steps and failures in a run's training episodes.

A run with ``warmup_steps`` (``sb3-edsac train --warmup-driver idm``, :mod:`sb3_edsac.warmup`) mixes the driver's
transitions with the learner's. This script reads a run folder's ``0.monitor.csv`` (each training episode's length in
env steps, in order) and the warm-up settings of its saved ``config.yml``, and tells for each episode how many of its
steps the driver drove: with a block warm-up every step from ``warmup_start`` to ``warmup_steps``, with
``warmup_handover`` the first :func:`sb3_edsac.warmup.handover_horizon` steps of an episode that starts during the
warm-up. An episode shorter than
the training episode length ended in a failure; whoever drove its last step failed. Per run: the driver's and the
learner's env steps during the warm-up, the failures of each during the warm-up, and the learner's failures in the
rest of the run.

    python benchmarks/warmup_share.py benchmarks/results/zoo_te1_ho40k/edsac/*/ benchmarks/results/zoo_te1_wu20k/edsac/*/
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import load_results

from sb3_edsac.harness.evaluation.fixed_seed import EPISODE_STEPS
from sb3_edsac.harness.zoo.run_folders import saved_hyperparams
from sb3_edsac.harness.zoo.run_record import read_run_record
from sb3_edsac.warmup import handover_horizon


def episode_lengths(run_dir: Path) -> np.ndarray:
    """The training episodes' lengths (env steps, in order) from the run's Monitor file (SB3's reader)."""
    return load_results(str(run_dir))["l"].to_numpy(dtype=np.int64)


def warmup_settings(run_dir: Path) -> tuple[int, int, int]:
    """``(warmup_steps, warmup_handover, warmup_start)`` of a ``sb3-edsac train`` run (0 where not set)."""
    saved = saved_hyperparams(run_dir)
    if saved is None:
        raise FileNotFoundError(f"{run_dir}: no <EnvName>/config.yml (not a sb3-edsac train run folder)")
    hyper = saved[1]
    return int(hyper.get("warmup_steps", 0)), int(hyper.get("warmup_handover", 0)), int(hyper.get("warmup_start", 0))


def share(
    lengths: np.ndarray,
    warmup_steps: int,
    handover: int,
    episode_steps: int = EPISODE_STEPS,
    until: int | None = None,
    warmup_start: int = 0,
) -> dict[str, int]:
    """The driver's and the learner's steps and failures, from the episodes' lengths.

    :param lengths: training episode lengths in order (env steps); an unfinished last episode is not in the file
    :param warmup_steps: the run's warm-up length (env steps)
    :param handover: the run's ``warmup_handover`` (0 = block warm-up)
    :param episode_steps: the training episodes' full length (env steps); a shorter episode ended in a failure
    :param until: only the episodes that start before this env step (None: all)
    :param warmup_start: the env step from which the driver acts (before it SB3's own sampling: the learner's steps)
    :return: ``driver_steps``, ``learner_warmup_steps`` (the learner's steps before ``warmup_steps``),
        ``driver_failures``, ``learner_warmup_failures`` (episodes that start in the warm-up and end in a failure while
        the driver / the learner drives) and ``learner_failures_after`` (failures of episodes that start at or after
        ``warmup_steps``)
    """
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    if until is not None:
        keep = starts < until
        starts, lengths = starts[keep], np.asarray(lengths)[keep]
    ends = starts + lengths
    if handover > 0:  # a prefix of each episode: its horizon, cut where the warm-up ends (the learner acts from there)
        horizons = [handover_horizon(handover, int(t0), warmup_steps, warmup_start) for t0 in starts]
        driven = np.minimum(np.minimum(lengths, np.asarray(horizons, dtype=np.int64)), np.clip(warmup_steps - starts, 0, None))
        last_by_driver = driven >= lengths
    else:  # the block: the steps of each episode inside [warmup_start, warmup_steps)
        driven = np.clip(np.minimum(ends, warmup_steps) - np.maximum(starts, warmup_start), 0, None)
        last_by_driver = (ends - 1 >= warmup_start) & (ends - 1 < warmup_steps)
    failed = lengths < episode_steps
    in_warmup = starts < warmup_steps
    by_driver = failed & last_by_driver
    return {
        "driver_steps": int(driven.sum()),
        "learner_warmup_steps": int((np.minimum(ends, warmup_steps) - starts - driven)[in_warmup].sum()),
        "driver_failures": int((by_driver & in_warmup).sum()),
        "learner_warmup_failures": int((failed & ~by_driver & in_warmup).sum()),
        "learner_failures_after": int((failed & ~in_warmup).sum()),
    }


def row(run_dir: Path, until: int | None = None) -> dict[str, Any]:
    """One run folder's table row: its seed, warm-up settings and :func:`share` (episodes starting before ``until``)."""
    record = read_run_record(run_dir) or {}
    warmup_steps, handover, warmup_start = warmup_settings(run_dir)
    return {
        "run": f"{run_dir.parents[1].name}/{run_dir.name}",  # <study>/<algo>/<run>: the study and the run
        "seed": record.get("seed"),
        "warmup_start": warmup_start,
        "warmup_steps": warmup_steps,
        "handover": handover,
        **share(episode_lengths(run_dir), warmup_steps, handover, until=until, warmup_start=warmup_start),
    }


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`row` results."""
    head = [
        "run",
        "seed",
        "warm-up from (env step)",
        "warm-up to (env step)",
        "hand-over",
        "driver steps",
        "learner steps in the warm-up",
        "driver failures",
        "learner failures in the warm-up",
        "learner failures after it",
    ]
    keys = [
        "run",
        "seed",
        "warmup_start",
        "warmup_steps",
        "handover",
        "driver_steps",
        "learner_warmup_steps",
        "driver_failures",
        "learner_warmup_failures",
        "learner_failures_after",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="sb3-edsac train run folders")
    parser.add_argument("--until", type=int, default=None, help="only the episodes that start before this env step")
    parser.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    text = table([row(run, args.until) for run in args.runs])
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
