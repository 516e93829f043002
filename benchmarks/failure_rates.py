"""Failures per 100 s of driving, from the three places a run's policy drives, with exact 95% Poisson intervals.

A policy's safety is judged here three ways, and they disagree: its training episodes (stochastic actions, every
episode the run collected, the run's ``0.monitor.csv``), its fixed-seed evaluations (deterministic actions on the same
5 x 500-step episodes, seeds 1000-1004, every 5k env steps: ``evaluations.jsonl``, what the learning benchmark's
"competence" reads) and the behaviour protocol (deterministic, 100 x 100 s from the rightmost lane on seeds 0-99:
``episodes.csv`` of ``sb3-edsac evaluate``; ``FOLDER:POLICY`` for a folder of several policies). Episodes of
different lengths are compared by the rate of failures per 100 s driven (failures / driven time x 100 s; a failure
ends its episode, so the driven time of a failed episode is its length), which is what a constant per-step risk makes
comparable: at a rate r per 100 s a 100 s protocol episode fails with probability 1 - exp(-r), a 50 s episode with
1 - exp(-r / 2).

Per run folder, over a window of env steps (the training episodes that start in it, the evaluations recorded in it;
start it after any warm-up, whose episodes the driver drove), and, when given, the protocol folder of the model the
window ends with:

    python benchmarks/failure_rates.py --window 300000 400000 \\
        benchmarks/results/zoo_te1_wu20k_n3s_300k_ft_lr/edsac/edsac-Highway-v0_1=\\
studies/paper_reproduction/behaviour/highway_zoo_te1_wu20k_n3s_300k_ft_lr_s6

A training episode shorter than the training episode length ended in a failure (the task's episodes end early only
by a failure); an evaluation's ``failures`` entry names it (null: none); the protocol's ``failure`` column is ``none``
or its type.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from edsac_envs.highway_env import EDSACHighwayEnv
from stable_baselines3.common.monitor import load_results

from sb3_edsac.harness.evaluation.fixed_seed import EPISODE_STEPS, read_evaluations
from sb3_edsac.harness.evaluation.metrics import NO_FAILURE
from sb3_edsac.harness.evaluation.report import EPISODES_CSV
from sb3_edsac.harness.zoo.resume import checkpoint_steps
from sb3_edsac.harness.zoo.run_record import read_run_record

RATE_PER_S = 100.0
"""The rates are failures per this many seconds driven (the protocol's episode length)."""
STEP_S = 1.0 / float(EDSACHighwayEnv.default_config()["policy_frequency"])
"""Seconds per env step (the task's policy period)."""


@dataclass(frozen=True)
class Rate:
    """Failures over a driven time.

    :param episodes: episodes counted
    :param failures: episodes that ended in a failure
    :param steps: env steps driven over those episodes (simulated; times the task's policy period)
    """

    episodes: int
    failures: int
    steps: int

    @property
    def per_100s(self) -> float:
        """Failures per :data:`RATE_PER_S` s driven (NaN without driving)."""
        return self.failures / (self.steps * STEP_S) * RATE_PER_S if self.steps > 0 else math.nan

    def interval(self, level: float = 0.95) -> tuple[float, float]:
        """Exact (Garwood) interval of the rate per :data:`RATE_PER_S` s: Poisson counts over the driven time."""
        low, high = poisson_interval(self.failures, level)
        scale = RATE_PER_S / (self.steps * STEP_S) if self.steps > 0 else math.nan
        return low * scale, high * scale


def _poisson_cdf(k: int, mean: float) -> float:
    """P(X <= k) for X ~ Poisson(mean), summed in log space (k is a failure count: at most a few thousand)."""
    if mean <= 0.0:
        return 1.0
    terms = [i * math.log(mean) - mean - math.lgamma(i + 1) for i in range(k + 1)]
    top = max(terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in terms))


def _solve(f: Callable[[float], float], target: float, high: float) -> float:
    """The mean where the decreasing ``f`` crosses ``target``, by bisection on [0, high]."""
    low = 0.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        if f(mid) > target:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def poisson_interval(count: int, level: float = 0.95) -> tuple[float, float]:
    """Exact two-sided interval of a Poisson mean from one observed count (Garwood 1936).

    :param count: the observed count (>= 0)
    :param level: coverage (0 < level < 1)
    :return: ``(low, high)``: low solves P(X >= count) = (1 - level) / 2 (0 for a count of 0), high solves
        P(X <= count) = (1 - level) / 2
    """
    if count < 0 or not 0.0 < level < 1.0:
        raise ValueError(f"count must be >= 0 and level in (0, 1), got count={count}, level={level}")
    tail = 0.5 * (1.0 - level)
    bound = 10.0 * (count + 10.0)
    low = 0.0 if count == 0 else _solve(lambda m: _poisson_cdf(count - 1, m), 1.0 - tail, bound)
    high = _solve(lambda m: _poisson_cdf(count, m), tail, bound)
    return low, high


def training_rate(run_dir: Path, start: int, end: int, episode_steps: int = EPISODE_STEPS) -> Rate:
    """The training episodes that start in ``[start, end)`` env steps (the run's Monitor file, SB3's reader).

    :param run_dir: a ``sb3-edsac train`` run folder (its ``0.monitor.csv`` counts from the run's first env step; a
        resumed run's Monitor holds only its own episodes, so its steps count from the step it resumed at)
    :param start: first env step of the window
    :param end: end of the window (env steps, exclusive)
    :param episode_steps: the training episodes' full length (env steps); a shorter one ended in a failure
    """
    lengths = load_results(str(run_dir))["l"].to_numpy(dtype=np.int64)
    starts = resumed_at(run_dir) + np.concatenate([[0], np.cumsum(lengths)[:-1]])
    keep = (starts >= start) & (starts < end)
    return Rate(int(keep.sum()), int((lengths[keep] < episode_steps).sum()), int(lengths[keep].sum()))


def resumed_at(run_dir: Path) -> int:
    """The env step a run started from: 0, or the step of the checkpoint its run record says it resumed."""
    resumed_from = (read_run_record(run_dir) or {}).get("resumed_from")
    if not resumed_from:
        return 0
    steps = checkpoint_steps(resumed_from)
    if steps is None:
        raise ValueError(f"{run_dir}: resumed_from {resumed_from!r} is not an rl_model_<N>_steps.zip checkpoint")
    return steps


def evaluation_rate(run_dir: Path, start: int, end: int) -> Rate:
    """The fixed-seed evaluation episodes recorded at env steps in ``(start, end]`` (the evaluation at ``end`` scores
    the model the window ends with)."""
    records = [r for r in read_evaluations(run_dir) if start < int(r["steps"]) <= end]
    failures = sum(f is not None for r in records for f in r["failures"])
    return Rate(sum(len(r["lengths"]) for r in records), failures, sum(sum(r["lengths"]) for r in records))


def protocol_rate(folder: Path, policy: str | None = None) -> Rate:
    """The behaviour protocol's episodes of one policy (:data:`EPISODES_CSV` of ``sb3-edsac evaluate``).

    :param folder: the evaluation's output folder
    :param policy: the policy's name in a folder of several policies (None: the folder must hold one)
    :raises ValueError: naming the folder when it holds no episodes of the policy, or several policies and none is named
    """
    with open(folder / EPISODES_CSV, newline="") as handle:
        rows = list(csv.DictReader(handle))
    names = sorted({r["policy"] for r in rows})
    if policy is None and len(names) > 1:
        raise ValueError(f"{folder}: episodes of several policies {names}: name one as FOLDER:POLICY")
    rows = [r for r in rows if policy is None or r["policy"] == policy]
    if not rows:
        raise ValueError(f"{folder / EPISODES_CSV}: no episodes" + (f" of policy {policy!r} (has {names})" if policy else ""))
    return Rate(len(rows), sum(r["failure"] != NO_FAILURE for r in rows), sum(int(r["steps"]) for r in rows))


def _cell(rate: Rate | None) -> str:
    if rate is None:
        return "-"
    low, high = rate.interval()
    return f"{rate.failures} / {rate.episodes} ({rate.steps:,} steps): {rate.per_100s:.3f} [{low:.3f}, {high:.3f}]"


def table(rows: list[tuple[str, int | None, Rate, Rate, Rate | None]], start: int, end: int) -> str:
    """Markdown table: one row per run (label, seed, training, evaluations, protocol)."""
    lines = [
        f"Failures per {RATE_PER_S:.0f} s driven over env steps {start:,}-{end:,} [exact 95% Poisson interval]; "
        "cells: failures / episodes (env steps driven): rate.",
        "",
        "| run | seed | training episodes (stochastic) | fixed-seed evaluations (5 x 500 steps) | protocol of the last model "
        f"(100 x 100 s) | protocol failures predicted by the training rate (per {RATE_PER_S:.0f} s episode) |",
        "|---|---|---|---|---|---|",
    ]
    for label, seed, train, evals, protocol in rows:
        predicted = 1.0 - math.exp(-train.per_100s)  # a constant risk per step: P(failure within 100 s)
        lines.append(f"| {label} | {seed} | {_cell(train)} | {_cell(evals)} | {_cell(protocol)} | {predicted:.0%} |")
    measured = [(train, evals, protocol) for _, _, train, evals, protocol in rows if protocol is not None]
    if len(measured) >= 3:
        lines += ["", pooled(measured)]
    return "\n".join(lines)


def pooled(measured: list[tuple[Rate, Rate, Rate]]) -> str:
    """One paragraph over the runs with a protocol: each source's failures pooled over the runs (sums of failures and
    of env steps driven) and the Spearman rank correlation of the training and the evaluation rates with the protocol's."""
    sources = {name: [m[i] for m in measured] for i, name in enumerate(("training", "evaluations", "protocol"))}
    total = {name: Rate(sum(r.episodes for r in rs), sum(r.failures for r in rs), sum(r.steps for r in rs))
             for name, rs in sources.items()}  # fmt: skip
    # Spearman's rho: Pearson's r of the average ranks (pandas' own spearman needs scipy, not a dependency)
    ranks = {name: pd.Series([r.per_100s for r in rs]).rank() for name, rs in sources.items()}
    rho = {name: ranks[name].corr(ranks["protocol"]) for name in sources}
    return (
        f"Over the {len(measured)} runs with a protocol, pooled: "
        + "; ".join(f"{name} {_cell(rate)}" for name, rate in total.items())
        + f". Spearman rank correlation with the protocol's rate over the runs: training {rho['training']:.2f}, "
        f"fixed-seed evaluations {rho['evaluations']:.2f}."
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "runs", nargs="+", help="run folders, each optionally RUN=PROTOCOL_FOLDER[:POLICY] (the protocol of its last model)"
    )
    parser.add_argument("--window", nargs=2, type=int, required=True, metavar=("START", "END"), help="env steps")
    parser.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    start, end = args.window
    if not 0 <= start < end:
        parser.error(f"--window needs 0 <= START < END, got {start} {end}")
    rows = []
    for item in args.runs:
        run, _, protocol = item.partition("=")
        folder, _, policy = protocol.partition(":")
        run_dir = Path(run)
        if not any(run_dir.glob("*monitor.csv")):
            parser.error(f"{run_dir}: no Monitor file (*monitor.csv): not a sb3-edsac train run folder")
        if folder and not (Path(folder) / EPISODES_CSV).exists():
            parser.error(f"{folder}: no {EPISODES_CSV} (not an sb3-edsac evaluate folder)")
        try:
            train = training_rate(run_dir, start, end)
            measured = protocol_rate(Path(folder), policy or None) if folder else None
        except ValueError as error:
            parser.error(str(error))
        if train.episodes == 0:
            parser.error(f"{run_dir}: no training episode starts in the window {start}-{end}")
        record = read_run_record(run_dir) or {}
        label = f"{run_dir.parents[1].name}/{run_dir.name}"  # <study>/<algo>/<run>: the study and the run
        rows.append((label, record.get("seed"), train, evaluation_rate(run_dir, start, end), measured))
    text = table(rows, start, end)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
