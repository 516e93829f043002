"""Choose a run's checkpoint by the behaviour protocol on held-out seeds instead of its 5-episode evaluation.

The zoo's ``best_model.zip`` is the checkpoint with the highest mean return over the 5 fixed evaluation episodes
(seeds 1000-1004, 500 steps); on this task that pick is not the safer one (``studies/paper_reproduction/behaviour/
zoo_te1_best_model.md``: more protocol failures than the final models). This script scores every
``rl_model_<k>_steps.zip`` a run saved (from ``--from-steps`` on, plus the final ``<env>.zip``) on protocol episodes
(100 s from the rightmost lane, the protocol's own code) whose seeds are disjoint from both the protocol's (0-99,
and 100-299 of the checkpoint rule's settling episodes) and the training evaluation's: ``--seed`` (default 5000),
``--seed`` + 1, ... It picks the checkpoint with the fewest failing episodes; the larger mean protocol return breaks a
tie, then the later checkpoint. The pick is then measured on the protocol's own seeds 0-99 by ``sb3-edsac evaluate``,
so the selection episodes never score the selected policy.

    python benchmarks/select_checkpoint.py --run benchmarks/results/STUDY/edsac/edsac-Highway-v0_1 --from-steps 50000 \\
        --episodes 30 --out benchmarks/results/learning/selection.md --json benchmarks/results/learning/selection.json

Columns: env steps of the checkpoint, failing episodes of ``--episodes``, mean episode return (paper units), mean ego
speed (km/h) and the pick (``*``).
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sb3_edsac.harness.evaluation.metrics import NO_FAILURE
from sb3_edsac.harness.evaluation.protocol import EvalConfig, evaluate_policy_protocol

HELD_OUT_SEED = 5000
"""First seed of the selection episodes: above the protocol's 0-299 and the fixed evaluation's 1000-1004."""

CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")
"""SB3's CheckpointCallback file name (the zoo's ``--save-freq``); the group is the env step count."""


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
    """

    run: str
    steps: int
    path: str
    failures: int
    episodes: int
    mean_return: float
    speed_kmh: float


def checkpoints(run: Path, from_steps: int = 0) -> list[tuple[int, Path]]:
    """The run's checkpoints at or after ``from_steps`` env steps, in step order, the final model last.

    The final model (the one ``.zip`` beside the run's ``<env>`` folder, written at the end of training) is given the
    run's env step count from ``sb3_edsac_run.json`` (``num_timesteps``) when it is there, else one more than the last
    checkpoint; it takes the place of a checkpoint of the same step count (SB3 trains once more after the last
    checkpoint, and the final model is the one the protocol rows of a study measure).

    :param run: a zoo run folder (``.../edsac/edsac-Highway-v0_1``)
    :param from_steps: earliest checkpoint to consider (env steps)
    """
    found = sorted(
        (int(m.group(1)), p) for p in run.glob("rl_model_*_steps.zip") if (m := CHECKPOINT.fullmatch(p.name)) is not None
    )
    found = [(k, p) for k, p in found if k >= from_steps]
    finals = [p for p in run.glob("*.zip") if not CHECKPOINT.fullmatch(p.name) and p.name != "best_model.zip"]
    if len(finals) > 1:
        raise ValueError(f"{run}: more than one final model: {sorted(p.name for p in finals)}")
    if finals:
        meta = run / "sb3_edsac_run.json"
        total = json.loads(meta.read_text()).get("num_timesteps") if meta.exists() else None
        last = int(total) if total is not None else (found[-1][0] + 1 if found else from_steps)
        if last >= from_steps:
            found = [(k, p) for k, p in found if k != last] + [(last, finals[0])]
    if not found:
        raise ValueError(f"{run}: no checkpoint at or after {from_steps} env steps")
    return found


def score(run: Path, steps: int, path: Path, episodes: int, seed: int = HELD_OUT_SEED) -> Score:
    """Protocol episodes ``seed`` .. ``seed + episodes - 1`` of one checkpoint."""
    result = evaluate_policy_protocol(
        str(path), EvalConfig(n_episodes=episodes, seed=seed, snapshot_episodes=0), name=path.name
    )
    rows = result.episodes
    return Score(
        run=str(run),
        steps=steps,
        path=str(path),
        failures=sum(r["failure"] != NO_FAILURE for r in rows),
        episodes=len(rows),
        mean_return=float(np.mean([r["return"] for r in rows])),
        speed_kmh=float(np.mean([r["ego_speed_kmh"] for r in rows])),
    )


def pick(scores: list[Score]) -> Score:
    """Fewest failures, then the larger mean return, then the later checkpoint."""
    if not scores:
        raise ValueError("no scores to pick from")
    return min(scores, key=lambda s: (s.failures, -s.mean_return, -s.steps))


def table(scores: list[Score], picked: set[str]) -> str:
    """Markdown rows of the scores; the picked paths are marked ``*``."""
    head = ["run", "env steps", "failures", "mean return", "speed (km/h)", "pick"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in scores:
        lines.append(
            f"| {Path(s.run).name} | {s.steps} | {s.failures} / {s.episodes} | {s.mean_return:.0f} | {s.speed_kmh:.1f} "
            f"| {'*' if s.path in picked else ''} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=Path, action="append", required=True, help="a zoo run folder (repeatable)")
    parser.add_argument("--from-steps", type=int, default=0, help="earliest checkpoint to score (env steps)")
    parser.add_argument("--episodes", type=int, default=30, help="selection episodes per checkpoint")
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="seed of the first selection episode")
    parser.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    parser.add_argument("--json", type=Path, default=None, help="write every score and the picks to this JSON file")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit(f"--episodes {args.episodes}: must be at least 1")
    if args.seed < HELD_OUT_SEED:
        print(f"warning: --seed {args.seed} may overlap the protocol's or the evaluation's seeds", flush=True)
    scores, picks = [], []
    for run in args.run:
        if not run.is_dir():
            raise SystemExit(f"--run {run}: not a folder")
        mine = []
        for steps, path in checkpoints(run, args.from_steps):
            mine.append(score(run, steps, path, args.episodes, args.seed))
            print(table(mine[-1:], set()).splitlines()[-1], flush=True)
        scores += mine
        picks.append(pick(mine))
    text = table(scores, {p.path for p in picks})
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "seed": args.seed,
                    "episodes": args.episodes,
                    "scores": [asdict(s) for s in scores],
                    "picks": {p.run: p.path for p in picks},
                },
                indent=1,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
