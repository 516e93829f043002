"""The project's main job (``make run``): the bundled E-DSAC driving policy against the rule-based drivers, exported,
next to a short from-scratch training run; everything lands in one results folder.

Usage::

    python -m sb3_edsac.harness.main_job --out results/main            # what `make run` calls (< 15 min on 2 cores)
    python -m sb3_edsac.harness.main_job --out /tmp/smoke --smoke      # about a minute: the pipeline end to end on toy budgets

Steps:

1. load the bundled checkpoint (``models/edsac_highway/model.zip``, trained by this project, see its
   ``MODEL_CARD.md``) and replay the first evaluation episode of its model card (same seed, deterministic): the return
   must match the card;
2. evaluate it with the paper's behaviour protocol (``--episodes`` x ``--duration`` s from the rightmost lane) against
   the IDM + MOBIL reference driver and a random policy on ``edsac/Highway-v0``, with the steering disturbances of the
   paper's Experiment 2 (-50 and -35 deg held for 1 s), and against SUMO's own driver and the IDM + MOBIL driver on
   ``edsac/SumoHighway-v0`` (the same policy on the other simulator); on ``edsac/Highway-v0`` the table also has the
   fastest committed E-DSAC candidate driven through the rule-based safety shield (``edsac_fast+shield``,
   :mod:`edsac_envs.shield`, not in the paper; ``--shielded-candidate none`` leaves it out);
3. export it to TorchScript and ONNX (:mod:`sb3_edsac.deploy`) and parity-check both (:mod:`sb3_edsac.harness.export`);
4. train E-DSAC from scratch with the checkpoint's settings for ``--train-minutes`` (or ``--train-steps``), evaluated
   on the model card's fixed seeds every ``--eval-every`` env steps, and plot that curve next to the checkpoint's own;
5. write the tables, figures, a video of one checkpoint episode, the model and the exported files into ``--out`` and
   print where they are.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor

from sb3_edsac.callbacks import ProgressLine
from sb3_edsac.edsac import EDSAC
from sb3_edsac.harness.evaluation.cli import run_evaluation
from sb3_edsac.harness.evaluation.fixed_seed import (
    EVAL_SEEDS,
    EVALUATIONS_FILE,
    FixedSeedEvalCallback,
    evaluate_fixed_seeds,
    read_evaluations,
)
from sb3_edsac.harness.evaluation.policies import ShieldedSpec
from sb3_edsac.harness.evaluation.protocol import TEST_ROAD_MARGIN_KMH, DisturbanceConfig, EvalConfig
from sb3_edsac.harness.evaluation.video import record_video
from sb3_edsac.harness.export import collect_observations, export_model
from sb3_edsac.harness.model_card import CARD_FILE, MODEL_FILE
from sb3_edsac.harness.warmup_drivers import attach_warmup_driver

__all__ = ["MODEL_DIR", "SHIELDED_CANDIDATE_DIR", "SHIELDED_NAME", "load_card", "main", "replay_card_episode"]

MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "edsac_highway"
"""The bundled checkpoint: ``model.zip``, ``card.json`` (machine-readable model card), ``MODEL_CARD.md`` and
``evaluations.jsonl`` (its learning curve)."""
SHIELDED_CANDIDATE_DIR = (
    Path(__file__).resolve().parents[2] / "studies" / "paper_reproduction" / "candidates" / "ft_lr_700k_s0"
)
"""The fastest committed E-DSAC candidate (its ``MODEL_CARD.md`` beside it), shown through the safety shield."""
SHIELDED_NAME = "edsac_fast+shield"
"""Its name in the job's tables."""
CARD_RTOL = 1e-3
"""Relative tolerance of the replayed card episode's return: bit-exact on the machine type that made the card (float32
inference); the slack covers another CPU's float32 kernels rounding differently over a 500-step closed loop."""


class _Deadline(BaseCallback):
    """Stop training once ``seconds`` have passed (checked every step).

    :param seconds: wall-clock budget (s); ``math.inf`` never stops the run
    """

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = float(seconds)
        self.start = time.perf_counter()
        self.hit = False

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        if time.perf_counter() - self.start > self.seconds:
            self.hit = True
            return False
        return True


def load_card(model_dir: str | Path = MODEL_DIR) -> dict[str, Any]:
    """The bundled checkpoint's model card (``card.json``).

    :param model_dir: the checkpoint folder
    :raises FileNotFoundError: naming the missing file
    """
    path = Path(model_dir) / CARD_FILE
    if not path.exists():
        raise FileNotFoundError(f"model card not found: {path} (the checkpoint folder needs {MODEL_FILE} and {CARD_FILE})")
    return json.loads(path.read_text())


def replay_card_episode(model: Any, card: dict[str, Any], index: int = 0) -> tuple[dict[str, Any], dict[str, Any]]:
    """Replay evaluation episode ``index`` of the card: ``(replayed, recorded)`` with ``return``, ``failure``,
    ``length``, ``speed_kmh``.

    :param model: the loaded checkpoint
    :param card: its model card
    :param index: which evaluation episode (its seed is ``card["evaluation"]["seeds"][index]``)
    """
    ev = card["evaluation"]
    res = evaluate_fixed_seeds(model, (int(ev["seeds"][index]),), steps=int(ev["episode_steps"]))
    keys = (("return", "returns"), ("failure", "failures"), ("length", "lengths"), ("speed_kmh", "speed_kmh"))
    return {k: res[v][0] for k, v in keys}, {k: ev[v][index] for k, v in keys}


def _budget(args: argparse.Namespace) -> dict[str, Any]:
    """The job's budget: toy sizes for ``--smoke``, the command line's otherwise.

    :param args: the parsed command line
    :return: episodes, durations, training and evaluation sizes, parity batch size, seeds and whether to run SUMO
    """
    if args.smoke:
        return {
            "episodes": 1,
            "duration": 10.0,
            "train_steps": 300,
            # no wall-clock cap: the smoke run's 300 steps are its budget on any machine (a cap would make what the
            # pipeline check sees depend on the machine's speed)
            "train_minutes": math.inf,
            "eval_every": 150,
            "learning_starts": 100,
            "batch_size": 32,
            "net": [32, 32],
            "video_seconds": 3.0,
            "disturbance_episode": 8.0,
            "n_check": 16,
            "eval_seeds": EVAL_SEEDS[:1],
            "sumo": args.sumo,
        }
    return {
        "episodes": args.episodes,
        "duration": args.duration,
        "train_steps": args.train_steps,
        "train_minutes": args.train_minutes,
        "eval_every": args.eval_every,
        "learning_starts": None,
        "batch_size": None,
        "net": None,
        "video_seconds": 30.0,
        "disturbance_episode": 20.0,
        "n_check": 256,
        "eval_seeds": EVAL_SEEDS,
        "sumo": args.sumo,
    }


def train_from_scratch(out: Path, card: dict[str, Any], budget: dict[str, Any], seed: int) -> tuple[Any, dict[str, Any]]:
    """E-DSAC from scratch with the checkpoint's settings, evaluated on the card's seeds; returns the model and a record.

    :param out: folder of ``evaluations.jsonl``, ``model.zip`` and ``train.monitor.csv``
    :param card: the checkpoint's model card (its ``settings`` are reused, and its ``driver``, the rule driver of a
        warm-up or of driver labels, is attached as in ``sb3-edsac train --warmup-driver``)
    :param budget: the job's budget
    :param seed: training seed
    """
    settings = dict(card["settings"])
    if budget["learning_starts"] is not None:
        settings["learning_starts"] = budget["learning_starts"]
    if budget["batch_size"] is not None:
        settings["batch_size"] = budget["batch_size"]
    kwargs: dict[str, Any] = {}
    if budget["net"] is not None:
        kwargs["policy_kwargs"] = {"net_arch": budget["net"], "features_extractor_kwargs": {"net_arch": budget["net"]}}
    env = Monitor(gym.make("edsac/Highway-v0", config={"max_episode_steps": 500}), str(out / "train"))
    model = EDSAC(
        "MultiInputPolicy", env, seed=seed, verbose=0, buffer_size=int(budget["train_steps"]) + 1, **settings, **kwargs
    )
    driver = card.get("driver")
    if driver:
        attach_warmup_driver(model, driver["name"], driver["settings"])
    deadline = _Deadline(budget["train_minutes"] * 60.0)
    evals = FixedSeedEvalCallback(out, budget["eval_every"], budget["train_steps"], budget["eval_seeds"], label="scratch")
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=budget["train_steps"],
        callback=CallbackList([deadline, evals, ProgressLine(every_s=30.0, label="train")]),
    )
    seconds = time.perf_counter() - t0
    model.save(out / "model.zip")
    env.close()
    return model, {
        "timesteps": int(model.num_timesteps),
        "requested_timesteps": int(budget["train_steps"]),
        "seconds": round(seconds, 1),
        "stopped_by": "time cap" if deadline.hit else "timesteps",
        "episodes": len(env.get_episode_rewards()),
        "settings": settings,
    }


def plot_curves(out: Path, bundled: list[dict[str, Any]], scratch: list[dict[str, Any]], reference: float) -> Path:
    """The checkpoint's learning curve and the from-scratch run's, on the same fixed seeds (``learning_curve.png``).

    :param out: results folder
    :param bundled: the checkpoint's evaluation records
    :param scratch: the from-scratch run's evaluation records
    :param reference: the IDM + MOBIL driver's mean return on the same seeds
    """
    import matplotlib  # optional extra (eval): only the plot needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional extra (eval); after matplotlib.use, which selects the file backend

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    curves = ((bundled, "bundled checkpoint (its training run)", "o-"), (scratch, "this job, from scratch", "s-"))
    for recs, label, style in curves:
        if recs:
            steps = [r["steps"] for r in recs]
            axes[0].plot(steps, [np.mean(r["returns"]) for r in recs], style, ms=3, label=label)
            axes[1].plot(steps, [sum(f is not None for f in r["failures"]) for r in recs], style, ms=3, label=label)
    axes[0].axhline(reference, color="k", ls="--", lw=1, label="IDM + MOBIL driver")
    axes[0].set_ylabel("mean return of the fixed evaluation episodes")
    axes[1].set_ylabel("failures (of the evaluation episodes)")
    for ax in axes:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("E-DSAC on edsac/Highway-v0: deterministic 500-step episodes on fixed seeds", fontsize=10)
    fig.tight_layout()
    target = out / "learning_curve.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target


def main(argv: list[str] | None = None) -> int:
    """Run the main job (see the module docstring).

    :param argv: command-line arguments
    :return: exit status (0 ok, 1 TorchScript parity failure or a card episode that does not replay; an ONNX
        difference above the bound is a warning)
    """
    p = argparse.ArgumentParser(prog="python -m sb3_edsac.harness.main_job", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="results/main", help="results folder")
    p.add_argument("--model-dir", default=str(MODEL_DIR), help="checkpoint folder (model.zip + card.json)")
    p.add_argument("--episodes", type=int, default=5, help="behaviour-protocol episodes (seeds) per policy and backend")
    p.add_argument("--duration", type=float, default=100.0, help="behaviour-protocol episode length (s)")
    p.add_argument("--train-minutes", type=float, default=5.0, help="wall-clock cap of the from-scratch training (min)")
    p.add_argument("--train-steps", type=int, default=30000, help="env steps of the from-scratch training (upper bound)")
    p.add_argument("--eval-every", type=int, default=5000, help="env steps between fixed-seed evaluations of that run")
    p.add_argument("--seed", type=int, default=0, help="seed of the from-scratch training; protocol seeds are 1000 + i")
    p.add_argument("--no-sumo", dest="sumo", action="store_false", help="skip the SUMO backend")
    p.add_argument(
        "--shielded-candidate",
        default=str(SHIELDED_CANDIDATE_DIR),
        help="checkpoint folder (model.zip) evaluated through the safety shield on edsac/Highway-v0; 'none' skips it",
    )
    p.add_argument("--smoke", action="store_true", help="toy budgets (about a minute): checks the pipeline only")
    args = p.parse_args(argv)
    candidate = None if args.shielded_candidate.lower() == "none" else Path(args.shielded_candidate) / MODEL_FILE
    if candidate is not None and not candidate.is_file():
        print(f"sb3-edsac main job: error: --shielded-candidate: no {candidate}", file=sys.stderr)
        return 2

    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = _budget(args)
    model_dir = Path(args.model_dir)
    card = load_card(model_dir)
    model = EDSAC.load(model_dir / MODEL_FILE, device="cpu")
    model.save(out / "model.zip")
    ev = card["evaluation"]
    print(
        f"[main job] bundled E-DSAC: {card['env_steps']} env steps, seed {card['seed']}, card return "
        f"{np.mean(ev['returns']):.0f} on {len(ev['seeds'])} fixed seeds ({sum(f is not None for f in ev['failures'])} "
        f"failures); replaying the card's first episode ...",
        flush=True,
    )
    replayed, recorded = replay_card_episode(model, card)
    card_ok = math.isclose(replayed["return"], recorded["return"], rel_tol=CARD_RTOL, abs_tol=1e-6) and (
        replayed["failure"] == recorded["failure"]
    )
    print(
        f"[main job] card episode seed {ev['seeds'][0]}: return {replayed['return']:.2f} (card {recorded['return']:.2f}), "
        f"failure {replayed['failure']} -> {'reproduced' if card_ok else 'NOT reproduced'}",
        flush=True,
    )

    notes = [
        f"bundled E-DSAC checkpoint ({model_dir.name}): {card['env_steps']} env steps, seed {card['seed']}, made by "
        f"`{card['command']}` in {card['wall_minutes']:.0f} min ({card['machine']}); see its MODEL_CARD.md",
        f"card episode (seed {ev['seeds'][0]}) replayed: return {replayed['return']:.1f} vs card {recorded['return']:.1f} "
        f"({'reproduced' if card_ok else 'NOT reproduced'})",
        "rule = IDM + MOBIL reference driver on edsac/Highway-v0 (privileged true state), SUMO's own driver "
        "(Krauss + SL2015) on edsac/SumoHighway-v0; random = uniform actions",
        "speeds, gaps and comfort are averages over the time actually driven: an episode that ends in a failure after "
        "1 s contributes 1 s (see the episode duration and failure rows)",
    ]
    files: dict[str, Path] = {}
    dist = DisturbanceConfig(episode_s=budget["disturbance_episode"], start_s=min(5.0, budget["disturbance_episode"] / 2))
    held = (
        f"under the paper's real-vehicle conditions (lateral control only: the ego holds {dist.hold_speed_kmh:g} km/h, "
        "the policy steers"
        + (
            f", on a test road whose lanes allow {dist.hold_speed_kmh:g} +- {TEST_ROAD_MARGIN_KMH:g} km/h)"
            if dist.test_road
            else ")"
        )
        if dist.hold_speed_kmh is not None
        else "at the policy's own speed"
    )
    angles = " and ".join(f"{a:g}" for a in dist.angles_deg)
    notes.append(f"steering disturbances: {angles} deg held {dist.duration_s:g} s {held}")
    config = EvalConfig(
        env_id="edsac/Highway-v0", n_episodes=budget["episodes"], duration_s=budget["duration"], start_lane=0, seed=1000
    )
    highway: list[tuple[str | None, Any]] = [("edsac", model)]
    if candidate is not None:
        highway.append((SHIELDED_NAME, ShieldedSpec(candidate)))
        notes.append(
            f"{SHIELDED_NAME} = the E-DSAC checkpoint {candidate} driven through the rule-based safety shield "
            "(edsac_envs.shield, default settings; not in the paper): its card is beside the model"
        )
    highway += [("rule", "rule"), ("random", "random")]
    print(f"[main job] behaviour protocol on edsac/Highway-v0: {', '.join(n or '' for n, _ in highway)} ...", flush=True)
    files.update(run_evaluation(highway, out, config, dist, video="none", notes=notes))
    if budget["sumo"]:
        sumo_config = EvalConfig(
            env_id="edsac/SumoHighway-v0",
            n_episodes=budget["episodes"],
            duration_s=budget["duration"],
            start_lane=0,
            seed=1000,
        )
        print("[main job] behaviour protocol on edsac/SumoHighway-v0: edsac, sumo (SUMO's driver), idm ...", flush=True)
        sumo_files = run_evaluation(
            [("edsac", model), ("sumo", "sumo"), ("idm", "idm")], out / "sumo", sumo_config, None, video="none", notes=notes
        )
        files["sumo_summary"] = sumo_files.get("summary", out / "sumo" / "summary.md")

    obs = collect_observations("edsac/Highway-v0", budget["n_check"], seed=args.seed + 500)
    report = export_model(model, out / "exported", observations=obs)
    print(f"[main job] exported: {report.files}; parity max|diff| = {report.max_abs_diff}", flush=True)

    cap = f", <= {budget['train_minutes']:g} min" if math.isfinite(budget["train_minutes"]) else ""
    print(
        f"[main job] training E-DSAC from scratch (<= {budget['train_steps']} steps{cap}) with the checkpoint's settings ...",
        flush=True,
    )
    scratch_dir = out / "from_scratch"
    scratch_dir.mkdir(exist_ok=True)
    (scratch_dir / EVALUATIONS_FILE).unlink(missing_ok=True)
    _, train_record = train_from_scratch(scratch_dir, card, budget, args.seed)
    print(
        f"[main job] trained {train_record['timesteps']} steps in {train_record['seconds']} s ({train_record['stopped_by']})",
        flush=True,
    )
    reference = float(np.mean(card["reference_idm"]["returns"]))
    files["learning_curve"] = plot_curves(out, read_evaluations(model_dir), read_evaluations(scratch_dir), reference)

    video, _ = record_video(
        model, out / "episode_edsac.mp4", seed=1000, start_lane=0, duration_s=budget["video_seconds"], name="edsac"
    )
    files["video_edsac"] = video
    files["model"] = out / "model.zip"
    files.update({f"export_{k}": Path(v) for k, v in report.files.items()})
    wall = time.perf_counter() - t_start
    with (out / "summary.md").open("a") as fh:
        fh.write(
            f"\n## From-scratch training of this job\n\n{train_record['timesteps']} env steps in "
            f"{train_record['seconds']} s (stopped by {train_record['stopped_by']}); its fixed-seed evaluations are "
            f"in from_scratch/evaluations.jsonl and learning_curve.png, next to the bundled checkpoint's curve.\n"
        )
    (out / "run.json").write_text(
        json.dumps(
            {
                "train": {k: v for k, v in train_record.items() if k != "settings"},
                "card_episode": {"replayed": replayed, "recorded": recorded, "ok": card_ok},
                "export": report.max_abs_diff,
                "export_ok": report.ok,
                "float32_noise": report.float32_noise,
                "wall_seconds": round(wall, 1),
                "smoke": args.smoke,
            },
            indent=2,
        )
    )
    print(f"[main job] done in {wall:.0f} s. Results in {out.resolve()}:")
    for key, path in files.items():
        print(f"  {key}: {path}")
    print(f"  summary: {(out / 'summary.md').resolve()}")
    if not report.format_ok("onnx"):
        # ONNX Runtime's own float32 kernels: a difference at the model's float32 noise is not an export bug.
        print(
            f"[main job] warning: ONNX parity {report.max_abs_diff['onnx']:.3g} > {report.tol:g} (the model's own float32 "
            f"noise is {report.float32_noise:.3g}); the TorchScript export is the reference deployable",
            file=sys.stderr,
        )
    return 0 if report.format_ok("torchscript") and card_ok else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
