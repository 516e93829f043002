"""Choosing a run's checkpoint by the behaviour protocol on held-out seeds (``sb3-edsac select``).

The zoo's ``best_model.zip`` is the checkpoint with the highest mean return over the 5 fixed evaluation episodes
(seeds 1000-1004, 500 steps from random lanes); on the driving task that pick is not the safer one (it failed more
protocol episodes than the final models, BENCHMARKS.md). :func:`select_checkpoint` scores every
``rl_model_<k>_steps.zip`` a run saved (``sb3-edsac train --save-freq``; from ``from_steps`` on, the final
``<EnvName>.zip`` standing for the run's last step count) on protocol episodes (100 s from the rightmost lane, the
protocol's own code) whose seeds are disjoint from the protocol's (0-99, and 100-299 of the checkpoint rule's settling
episodes) and the training evaluation's: ``seed``, ``seed + 1``, ... (default from :data:`HELD_OUT_SEED`). Measure the
pick afterwards on the protocol's own seeds (``sb3-edsac evaluate``), so the selection episodes never score it.

Rules (:data:`RULES`), each breaking ties by the larger mean protocol return, then the later checkpoint:

- ``safest``: the fewest failing episodes. Measured on eight 100k runs it cut the protocol failures from 227 to 75 in
  800, by picking slower checkpoints that do not change lanes.
- ``faster``: the fewest failing episodes among the checkpoints whose mean ego speed is at least the observed
  traffic's plus ``min_gain_kmh`` (the paper's E-DSAC drives 11.46 km/h above the traffic); when no checkpoint is that
  fast, the ``safest`` pick over all of them, flagged ``fallback`` (printed and written to the JSON).

Twenty episodes per checkpoint are an optimistic estimate for the pick (the best of several noisy scores): on the eight
runs the picks failed 4 of their 160 selection episodes (2.5 %) and 75 of their 800 protocol episodes (9 %).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from sb3_edsac.harness.evaluation.metrics import NO_FAILURE
from sb3_edsac.harness.evaluation.protocol import EvalConfig, evaluate_policy_protocol
from sb3_edsac.harness.zoo.resume import checkpoint_steps, run_checkpoints
from sb3_edsac.harness.zoo.run_record import RUN_RECORD

__all__ = [
    "HELD_OUT_SEED",
    "RULES",
    "Score",
    "Selection",
    "checkpoints",
    "main",
    "pick",
    "score",
    "select_checkpoint",
    "table",
]

HELD_OUT_SEED = 5000
"""First seed of the selection episodes: above the protocol's 0-299 and the fixed evaluation's 1000-1004."""

RULES = ("safest", "faster")
"""Selection rules (module docstring)."""

DEFAULT_EPISODES = 20
"""Selection episodes per checkpoint (what the measured selections used)."""


@dataclass
class Score:
    """One checkpoint on the selection episodes.

    :param run: run folder
    :param steps: env steps of the checkpoint
    :param path: the model zip
    :param failures: episodes that ended in a failure
    :param episodes: episodes scored
    :param mean_return: mean episode return (paper units, unscaled)
    :param speed_kmh: mean ego speed (km/h)
    :param traffic_speed_kmh: mean speed of the observed traffic (km/h)
    :param lane_changes: lane changes per episode
    """

    run: str
    steps: int
    path: str
    failures: int
    episodes: int
    mean_return: float
    speed_kmh: float
    traffic_speed_kmh: float = float("nan")
    lane_changes: float = 0.0

    @property
    def gain_kmh(self) -> float:
        """Mean ego speed minus the mean observed traffic speed (km/h; the protocol tables' "ego - traffic")."""
        return self.speed_kmh - self.traffic_speed_kmh


@dataclass
class Selection:
    """The pick of one run.

    :param score: the picked checkpoint's score
    :param rule: the rule applied (:data:`RULES`)
    :param fallback: ``faster`` found no checkpoint fast enough and fell back to ``safest``
    """

    score: Score
    rule: str
    fallback: bool = False


def checkpoints(run: Path, from_steps: int = 0) -> list[tuple[int, Path]]:
    """The run's checkpoints at or after ``from_steps`` env steps, in step order, the final model last.

    The final model (the one ``.zip`` beside the run's ``<env>`` folder, written at the end of training) is given the
    run's env step count from ``sb3_edsac_run.json`` (``num_timesteps``) when it is there, else one more than the last
    checkpoint; it takes the place of a checkpoint of the same step count (SB3 trains once more after the last
    checkpoint, and the final model is the one the protocol rows of a study measure). ``best_model.zip`` is never a
    candidate.

    :param run: a zoo run folder (``.../edsac/edsac-Highway-v0_1``)
    :param from_steps: earliest checkpoint to consider (env steps)
    :return: ``(env steps, zip)`` pairs
    :raises ValueError: when no checkpoint is left, or the folder holds more than one final model
    """
    found = [(k, p) for k, p in run_checkpoints(run) if k >= from_steps]
    finals = [p for p in run.glob("*.zip") if checkpoint_steps(p) is None and p.name != "best_model.zip"]
    if len(finals) > 1:
        raise ValueError(f"{run}: more than one final model: {sorted(p.name for p in finals)}")
    if finals:
        meta = run / RUN_RECORD
        total = json.loads(meta.read_text()).get("num_timesteps") if meta.exists() else None
        last = int(total) if total is not None else (found[-1][0] + 1 if found else from_steps)
        if last >= from_steps:
            found = [(k, p) for k, p in found if k != last] + [(last, finals[0])]
    if not found:
        raise ValueError(f"{run}: no checkpoint at or after {from_steps} env steps")
    return found


def score(
    run: Path, steps: int, path: Path, episodes: int, seed: int = HELD_OUT_SEED, config: EvalConfig | None = None
) -> Score:
    """Protocol episodes ``seed`` .. ``seed + episodes - 1`` of one checkpoint.

    :param run: the run folder (recorded)
    :param steps: the checkpoint's env steps (recorded)
    :param path: the model zip, or a builtin policy name (``idm``, ``random``, ...)
    :param episodes: episodes to run
    :param seed: seed of the first episode
    :param config: other protocol settings (env, duration, start lane); its episode count and seed are replaced
    :return: the score
    """
    cfg = replace(config or EvalConfig(), n_episodes=episodes, seed=seed, snapshot_episodes=0)
    rows = evaluate_policy_protocol(str(path), cfg, name=Path(path).name, keep_traces=False).episodes
    return Score(
        run=str(run),
        steps=steps,
        path=str(path),
        failures=sum(r["failure"] != NO_FAILURE for r in rows),
        episodes=len(rows),
        mean_return=float(np.mean([r["return"] for r in rows])),
        speed_kmh=float(np.nanmean([r["ego_speed_kmh"] for r in rows])),
        traffic_speed_kmh=float(np.nanmean([r["traffic_speed_kmh"] for r in rows])),
        lane_changes=float(np.mean([r["lane_changes"] for r in rows])),
    )


def pick(scores: Sequence[Score], rule: str = "safest", min_gain_kmh: float = 0.0) -> Selection:
    """The checkpoint a rule picks (module docstring).

    :param scores: one run's scores
    :param rule: ``safest`` or ``faster``
    :param min_gain_kmh: ``faster`` only: the least ego-minus-traffic speed (km/h) of a candidate
    :return: the selection
    :raises ValueError: on no scores or an unknown rule
    """
    if not scores:
        raise ValueError("no scores to pick from")
    if rule not in RULES:
        raise ValueError(f"rule {rule!r}: expected one of {', '.join(RULES)}")

    def safest(candidates: Sequence[Score]) -> Score:
        return min(candidates, key=lambda s: (s.failures, -s.mean_return, -s.steps))

    if rule == "safest":
        return Selection(safest(scores), rule)
    fast = [s for s in scores if s.gain_kmh >= min_gain_kmh]  # a NaN traffic speed is never fast enough
    return Selection(safest(fast), rule) if fast else Selection(safest(scores), rule, fallback=True)


def table(scores: Sequence[Score], picked: set[str]) -> str:
    """Markdown rows of the scores; the picked paths are marked ``*``.

    :param scores: the rows
    :param picked: paths to mark
    :return: the table
    """
    head = ["run", "env steps", "failures", "mean return", "speed (km/h)", "ego - traffic (km/h)", "lane changes", "pick"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in scores:
        lines.append(
            f"| {Path(s.run).name} | {s.steps} | {s.failures} / {s.episodes} | {s.mean_return:.0f} | {s.speed_kmh:.1f} "
            f"| {s.gain_kmh:+.1f} | {s.lane_changes:.2f} | {'*' if s.path in picked else ''} |"
        )
    return "\n".join(lines)


def _score_job(job: tuple[Path, int, Path, int, int, EvalConfig]) -> Score:
    """:func:`score` of one ``(run, steps, zip, episodes, seed, config)`` in a worker process (one torch thread)."""
    import torch

    torch.set_num_threads(1)
    return score(*job)


def select_checkpoint(
    run: Path,
    from_steps: int = 0,
    episodes: int = DEFAULT_EPISODES,
    seed: int = HELD_OUT_SEED,
    rule: str = "safest",
    min_gain_kmh: float = 0.0,
    config: EvalConfig | None = None,
    workers: int = 1,
    echo: bool = False,
) -> tuple[list[Score], Selection]:
    """Score a run's checkpoints and pick one.

    :param run: a zoo run folder saved with ``--save-freq``
    :param from_steps: earliest checkpoint (env steps)
    :param episodes: selection episodes per checkpoint
    :param seed: seed of the first selection episode
    :param rule: ``safest`` or ``faster``
    :param min_gain_kmh: ``faster`` only (km/h)
    :param config: protocol settings (env, duration s, start lane)
    :param workers: processes scoring checkpoints at once (each one checkpoint, one torch thread; the scores do not
        depend on it)
    :param echo: print each checkpoint's row when it is scored
    :return: the scores in step order and the selection
    """
    if rule not in RULES:
        raise ValueError(f"rule {rule!r}: expected one of {', '.join(RULES)}")
    cfg = config or EvalConfig()
    jobs = [(run, steps, path, episodes, seed, cfg) for steps, path in checkpoints(run, from_steps)]
    if workers <= 1 or len(jobs) == 1:
        scores = []
        for job in jobs:
            scores.append(score(*job))
            if echo:
                print(table(scores[-1:], set()).splitlines()[-1], flush=True)
    else:
        # spawn, not fork: the parent may hold torch threads and open envs
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
            scores = []
            for s in pool.map(_score_job, jobs):
                scores.append(s)
                if echo:
                    print(table([s], set()).splitlines()[-1], flush=True)
    return scores, pick(scores, rule, min_gain_kmh)


def main(argv: Sequence[str] | None = None) -> int:
    """``sb3-edsac select RUN [RUN ...] [--from-steps K] [--episodes N] [--rule safest|faster] ...``.

    :param argv: command-line arguments after ``select``
    :return: 0 on success
    """
    ap = argparse.ArgumentParser(
        prog="sb3-edsac select",
        description="Choose each run's checkpoint by behaviour-protocol episodes on held-out seeds.",
        epilog="Measure the pick afterwards with sb3-edsac evaluate (the protocol's seeds 0-99); "
        "sb3-edsac bundle RUN --checkpoint ZIP makes it a checkpoint folder with its model card.",
    )
    ap.add_argument("runs", nargs="+", type=Path, help="zoo run folders trained with --save-freq")
    ap.add_argument("--from-steps", type=int, default=0, help="earliest checkpoint to score (env steps)")
    ap.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="selection episodes per checkpoint")
    ap.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="seed of the first selection episode")
    ap.add_argument("--rule", choices=RULES, default="safest", help="safest: fewest failures; faster: see --min-gain")
    ap.add_argument(
        "--min-gain",
        type=float,
        default=None,
        help="--rule faster: least mean ego speed minus the observed traffic's (km/h, default 0)",
    )
    ap.add_argument("--duration", type=float, default=EvalConfig.duration_s, help="episode length (s)")
    ap.add_argument("--env", default=EvalConfig.env_id, help="edsac/Highway-v0 or edsac/SumoHighway-v0")
    ap.add_argument("--workers", type=int, default=1, help="processes scoring checkpoints at once")
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    ap.add_argument("--json", type=Path, default=None, help="write every score and the picks to this JSON file")
    args = ap.parse_args(None if argv is None else list(argv))
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes}: must be at least 1")
    if args.workers < 1:
        ap.error(f"--workers {args.workers}: must be at least 1")
    if args.min_gain is not None and args.rule != "faster":
        ap.error(f"--min-gain {args.min_gain}: only --rule faster reads it (got --rule {args.rule})")
    for run in args.runs:  # every run checked before the first is scored (a long command fails at once, not later)
        if not run.is_dir():
            ap.error(f"run folder {run}: not a folder")
        try:
            checkpoints(run, args.from_steps)
        except ValueError as exc:
            ap.error(str(exc))
    if args.seed < HELD_OUT_SEED:
        print(f"warning: --seed {args.seed} may overlap the protocol's (0-299) or the evaluation's seeds", flush=True)
    config = EvalConfig(env_id=args.env, duration_s=args.duration)
    min_gain = 0.0 if args.min_gain is None else args.min_gain
    scores: list[Score] = []
    picks: list[Selection] = []
    for run in args.runs:
        mine, chosen = select_checkpoint(
            run, args.from_steps, args.episodes, args.seed, args.rule, min_gain, config, args.workers, echo=True
        )
        scores += mine
        picks.append(chosen)
        if chosen.fallback:
            print(
                f"{run}: no checkpoint drives {min_gain:+.1f} km/h or more over the traffic; picked the safest instead",
                flush=True,
            )
    text = table(scores, {p.score.path for p in picks})
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    if args.json is not None:
        record = {
            "seed": args.seed,
            "episodes": args.episodes,
            "rule": args.rule,
            "min_gain_kmh": min_gain,
            "duration_s": args.duration,
            "env": args.env,
            "scores": [asdict(s) | {"gain_kmh": s.gain_kmh} for s in scores],
            "picks": {p.score.run: p.score.path for p in picks},
            "fallback": {p.score.run: p.fallback for p in picks},
        }
        args.json.write_text(json.dumps(record, indent=1) + "\n")
    return 0
