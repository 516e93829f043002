"""Learning benchmark: does E-DSAC learn to drive on the calibrated ``edsac/Highway-v0``, and how fast?

One process per seed (``run``), evaluated every ``--eval-every`` env steps on ``--eval-episodes`` fixed-seed 500-step
episodes (deterministic policy, seeds ``EVAL_SEEDS``), next to the IDM + MOBIL reference driver on the same seeds.
A seed is **competent** at the first evaluation with no failure in all episodes and a mean return at least the
reference driver's. ``summarize`` turns the run folders into a table (markdown) and a figure.

    python benchmarks/learning.py run --out benchmarks/results/learning/edsac_v1 --seed 0 --steps 100000
    python benchmarks/learning.py summarize benchmarks/results/learning/edsac_v1

Each run folder ``<out>/seed_<k>/`` holds ``config.json`` (every setting and the command), ``evaluations.jsonl`` (one
line per evaluation: env steps, wall time, returns, failures, speeds, the critic's traces), ``monitor.csv`` (training
episodes), ``model.zip`` (latest policy) and ``replay_buffer.pkl`` (for ``--resume``). Rewards are scaled by
``--reward-scale`` for the critic only; every logged return is in the paper's units.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
from edsac_envs.core import VEHICLE_SCALE
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise

from sb3_edsac import DSAC, EDSAC
from sb3_edsac.buffers import grow_replay_buffer
from sb3_edsac.encoders.esc import PAPER_NET_ARCH
from sb3_edsac.harness.evaluation.fixed_seed import (
    EPISODE_STEPS,
    EVAL_SEEDS,
    EVALUATIONS_FILE,
    RUN_CONFIG_FILE,
    FixedSeedEvalCallback,
    competence,
    evaluate_fixed_seeds,
    read_evaluations,
)
from sb3_edsac.harness.model_card import CONSTANT_RATE_KEYS
from sb3_edsac.harness.registry import algo_class
from sb3_edsac.harness.warmup_drivers import attach_warmup_driver
from sb3_edsac.schedules import as_schedule

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when a test imports this script as a module
from _common import machine

ENV_ID = "edsac/Highway-v0"


def evaluate(policy: Any, seeds: tuple[int, ...], driver: bool = False) -> dict[str, Any]:
    """Fixed-seed evaluation of ``policy`` (or of the IDM + MOBIL driver with ``driver=True``)."""
    return evaluate_fixed_seeds("idm" if driver else policy, seeds)


def learning_rates(lr: str) -> dict[str, Any]:
    """The optimizers' rates of ``--lr``: ``"table2"`` (the paper's cosine schedules) or one constant for all."""
    if lr == "table2":
        return dict(
            learning_rate="cos_8e-5_4e-5",
            critic_learning_rate="cos_8e-5_4e-5",
            actor_learning_rate="cos_5e-5_4e-5",
            ent_coef_learning_rate="cos_1e-4_4e-5",
        )
    as_schedule(lr, "--lr")  # a number or a schedule string ("cos_3e-4_3e-5"), refused here with the flag's name
    return dict.fromkeys(CONSTANT_RATE_KEYS, float(lr) if _is_number(lr) else lr)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


PRESETS: tuple[str, ...] = ("esac", "etd3", "eddpg")
"""The paper appendix's encoding versions of SB3's algorithms (one learning rate for every optimizer)."""
TD3_NOISE_STD = 0.1
"""E-TD3 / E-DDPG exploration: Gaussian, std in units of the action half-range (the zoo configs' ``noise_std``)."""


def make_preset(args: argparse.Namespace, env: gym.Env, common: dict[str, Any]) -> Any:
    """E-SAC / E-TD3 / E-DDPG with the run's settings (``variant`` is DSAC's only)."""
    if not _is_number(args.lr):
        raise SystemExit(f"--lr {args.lr}: {args.algo} runs with one constant learning rate here; give a number")
    kwargs = {k: v for k, v in common.items() if k != "variant"}
    if args.algo != "esac":
        n = int(np.prod(env.action_space.shape))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), TD3_NOISE_STD * np.ones(n))
    return algo_class(args.algo)("MultiInputPolicy", env, learning_rate=float(args.lr), **kwargs)


def make_model(args: argparse.Namespace, env: gym.Env) -> Any:
    """The learner of this run (E-DSAC, E-DSAC (M = 6) or DSAC on the fixed-permutation state)."""
    common = dict(
        variant=args.variant,
        seed=args.seed,
        verbose=0,
        reward_scale=args.reward_scale,
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        train_freq=args.train_freq,
        gradient_steps=args.gradient_steps,
        tau=args.tau,
        gamma=args.gamma,
        buffer_size=args.steps + 1,
        n_steps=args.n_steps,
        warmup_steps=args.warmup_steps,
        warmup_noise_std=args.warmup_noise_std,
        warmup_handover=args.warmup_handover,
    )
    if args.target_entropy is not None:
        if args.algo in ("etd3", "eddpg"):
            raise SystemExit(f"--target-entropy: {args.algo} has no entropy term")
        common["target_entropy"] = args.target_entropy
    if args.algo in PRESETS:
        return make_preset(args, env, common)
    rates = learning_rates(args.lr)
    if args.algo == "edsac":
        return EDSAC("MultiInputPolicy", env, **common, **rates)
    if args.algo == "edsac_m6":
        m6 = dict(features_extractor_kwargs=dict(nearest_k=6, row_scale=VEHICLE_SCALE.tolist()))
        return EDSAC("MultiInputPolicy", env, policy_kwargs=m6, **common, **rates)
    from torch import nn

    from sb3_edsac.encoders import FixedPermutationExtractor

    kwargs = dict(
        net_arch=list(PAPER_NET_ARCH),
        activation_fn=nn.GELU,
        features_extractor_class=FixedPermutationExtractor,
        features_extractor_kwargs=dict(k=6, row_scale=VEHICLE_SCALE.tolist()),
    )
    return DSAC("MultiInputPolicy", env, policy_kwargs=kwargs, **common, **rates)


def training_env_config(args: argparse.Namespace) -> dict[str, Any]:
    """The training env's config keys set by the run's flags. Training only: the evaluations keep their fixed seeds,
    lanes and ``EPISODE_STEPS`` (``evaluate_fixed_seeds`` builds its own env)."""
    if args.train_episode_steps < 1:
        raise SystemExit(f"--train-episode-steps {args.train_episode_steps}: needs at least one step")
    config: dict[str, Any] = {"max_episode_steps": args.train_episode_steps}
    if args.start_lane_weights is not None:
        config["start_lane_weights"] = args.start_lane_weights
    return config


def run_config(args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """The run record written to ``out / RUN_CONFIG_FILE``: every setting, the command, the machine; a ``--resume``
    keeps the record it continues under ``"resumed_from"`` (so a run extended twice names all three commands)."""
    cfg: dict[str, Any] = {k: v for k, v in vars(args).items() if k != "func"}
    cfg["command"] = shlex.join([sys.executable.split("/")[-1], *sys.argv])
    cfg["torch_threads"] = int(__import__("torch").get_num_threads())
    # CPU and commit: float kernels differ between CPUs (bf16 on AMX vs AVX512-BF16), so the same seed and code give a
    # different trajectory on another CPU; a run is bit-reproducible only on the CPU it names
    cfg["machine"] = machine()
    from sb3_edsac import fast_path

    cfg["feature_net_precision"] = fast_path.resolve_precision("auto", "cpu")  # what ESC's default "auto" runs in updates
    previous = out / RUN_CONFIG_FILE
    if args.resume and previous.exists():
        cfg["resumed_from"] = json.loads(previous.read_text())
    return cfg


def run(args: argparse.Namespace) -> None:
    out = Path(args.out) / f"seed_{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    (out / RUN_CONFIG_FILE).write_text(json.dumps(run_config(args, out), indent=1))
    ref = Path(args.out) / "reference.json"
    if not ref.exists():
        ref.write_text(json.dumps(evaluate(None, EVAL_SEEDS, driver=True)))
    env = Monitor(
        gym.make(ENV_ID, config=training_env_config(args)),
        str(out / "monitor.csv"),
        override_existing=not args.resume,
    )
    if args.resume and (out / "model.zip").exists():
        model = algo_class(args.algo).load(out / "model.zip", env=env)
        if (out / "replay_buffer.pkl").exists():
            model.load_replay_buffer(out / "replay_buffer.pkl")
            if model.replay_buffer.buffer_size < args.steps + 1:  # a longer budget: keep every transition, as a new run
                grow_replay_buffer(model.replay_buffer, args.steps + 1)
                model.buffer_size = args.steps + 1
        reset = False
    else:
        (out / EVALUATIONS_FILE).unlink(missing_ok=True)
        model = make_model(args, env)
        reset = True
    if model.num_timesteps < model.warmup_steps:  # the driver acts first (also in a run resumed within its warm-up)
        attach_warmup_driver(model, "idm")
    callback = FixedSeedEvalCallback(out, args.eval_every, args.steps, EVAL_SEEDS, buffer_every=25_000)
    model.learn(
        total_timesteps=args.steps - (0 if reset else model.num_timesteps), callback=callback, reset_num_timesteps=reset
    )
    model.save(out / "model.zip")
    model.save_replay_buffer(out / "replay_buffer.pkl")


# ---------------------------------------------------------------------------------------------------- summary
def load_runs(folder: Path) -> tuple[dict[str, Any], dict[int, list[dict[str, Any]]]]:
    """The reference driver's evaluation and each seed's evaluation records."""
    ref = json.loads((folder / "reference.json").read_text())
    runs = {}
    for d in sorted(folder.glob("seed_*")):
        records = read_evaluations(d)
        if records:
            runs[int(d.name.split("_")[1])] = records
    return ref, runs


def summarize(args: argparse.Namespace) -> None:
    folder = Path(args.folder)
    ref, runs = load_runs(folder)
    ref_ret = float(np.mean(ref["returns"]))
    lines = [
        f"Reference IDM + MOBIL driver on seeds {list(EVAL_SEEDS)}: return {ref_ret:.0f} "
        f"+- {np.std(ref['returns']):.0f}, "
        f"speed {np.mean(ref['speed_kmh']):.1f} km/h, failures {sum(f is not None for f in ref['failures'])}/5",
        "",
        "| seed | env steps | first 5/5 survived (env steps) | competent at (env steps / updates / wall min) | final return | "
        "final failures | final speed km/h | best return (steps) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for seed, recs in runs.items():
        last = recs[-1]
        comp = competence(recs, ref_ret)
        best = max(recs, key=lambda r: np.mean(r["returns"]))
        comp_s = f"{comp['steps']} / {comp.get('updates', '?')} / {comp['wall_s'] / 60:.0f}" if comp else "not reached"
        alive = next((r["steps"] for r in recs if all(f is None for f in r["failures"])), None)
        lines.append(
            f"| {seed} | {last['steps']} | {alive or 'not reached'} | {comp_s} | {np.mean(last['returns']):.0f} | "
            f"{sum(f is not None for f in last['failures'])}/5 | {np.mean(last['speed_kmh']):.1f} | "
            f"{np.mean(best['returns']):.0f} ({best['steps']}) |"
        )
    text = "\n".join(lines)
    print(text)
    (folder / "summary.md").write_text(text + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for seed, recs in runs.items():
        steps = [r["steps"] for r in recs]
        axes[0].plot(steps, [np.mean(r["returns"]) for r in recs], marker=".", label=f"seed {seed}")
        axes[1].plot(steps, [sum(f is not None for f in r["failures"]) for r in recs], marker=".")
        axes[2].plot(steps, [np.mean(r["speed_kmh"]) for r in recs], marker=".")
    axes[0].axhline(ref_ret, color="k", ls="--", label="IDM + MOBIL")
    axes[2].axhline(np.mean(ref["speed_kmh"]), color="k", ls="--")
    axes[0].set_yscale("symlog", linthresh=1e4)  # slow early driving scores -1e5 .. -4e5; competence lives near +2e4
    for ax, title in zip(
        axes, ("eval return (5 x 500 steps, mean; symlog)", "failures (of 5)", "mean speed (km/h)"), strict=True
    ):
        ax.set_title(title)
        ax.set_xlabel("env steps")
    axes[0].legend()
    fig.suptitle(folder.name)
    fig.tight_layout()
    fig.savefig(folder / "learning_curves.png", dpi=90)
    print(f"wrote {folder / 'summary.md'} and {folder / 'learning_curves.png'}")


#: The x axes ``compare`` can put studies on: evaluation record key -> axis label.
AXES = {"steps": "env steps", "updates": "gradient updates"}


def _at_axis(records: list[dict[str, Any]], axis: str, folder: Path) -> list[int]:
    """Each record's position on ``axis`` (a key of :data:`AXES`); records without it are an error naming the folder."""
    missing = [r.get("steps") for r in records if axis not in r]
    if missing:
        raise SystemExit(f"{folder}: evaluation records at env steps {missing[:3]} have no {axis!r} (--axis {axis})")
    return [int(r[axis]) for r in records]


def compare(args: argparse.Namespace) -> None:
    """Studies side by side (same seeds and budget: ``--seeds`` keeps only those, ``--until`` cuts extended runs):
    final and late-training (last ``--last`` evaluations) returns over seeds and per seed, the failing evaluation
    episodes in the late window, speed, best return, each seed's competence; ``--out`` gets ``comparison.md`` and
    ``comparison.png`` (mean over seeds, min-max band). ``--axis updates`` puts the studies on gradient updates
    instead of env steps (``--until`` and the competence column then count updates), which separates "more data"
    from "more updates" between studies with different ``train_freq``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        f"| study | seeds | final return (mean +- std) | mean of the last {args.last} evaluations (per seed) | "
        f"failing episodes in the last {args.last} evaluations | final speed km/h | best evaluation return "
        f"(mean over seeds) | competent at ({AXES[args.axis]}, per seed) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ref_ret = None
    for folder in map(Path, args.folders):
        ref, runs = load_runs(folder)
        if args.seeds is not None:
            runs = {k: v for k, v in runs.items() if k in args.seeds}
        if args.until is not None:  # the same budget for studies that were extended (``--resume``)
            runs = {k: [x for x, at in zip(v, _at_axis(v, args.axis, folder)) if at <= args.until] for k, v in runs.items()}
            runs = {k: v for k, v in runs.items() if v}
        if not runs:
            raise SystemExit(f"{folder}: no finished evaluation of the seeds {args.seeds}")
        ref_ret = float(np.mean(ref["returns"]))
        final = [float(np.mean(r[-1]["returns"])) for r in runs.values()]
        late = [float(np.mean([np.mean(x["returns"]) for x in r[-args.last :]])) for r in runs.values()]
        late_fails = sum(sum(f is not None for x in r[-args.last :] for f in x["failures"]) for r in runs.values())
        late_episodes = sum(len(x["failures"]) for r in runs.values() for x in r[-args.last :])
        speed = float(np.mean([np.mean(r[-1]["speed_kmh"]) for r in runs.values()]))
        best = float(np.mean([max(np.mean(x["returns"]) for x in r) for r in runs.values()]))
        per_seed = " / ".join(f"{v:,.0f}" for v in late)
        last_at = ", ".join(sorted({f"{_at_axis(r, args.axis, folder)[-1] // 1000}k" for r in runs.values()}))
        competent = [competence(r, ref_ret) for r in runs.values()]
        comp_s = " / ".join(f"{c[args.axis] // 1000}k" if c else "-" for c in competent)
        lines.append(
            f"| {folder.name} (to {last_at} {AXES[args.axis]}) | {', '.join(map(str, runs))} | {np.mean(final):,.0f} +- "
            f"{np.std(final):,.0f} | {np.mean(late):,.0f} +- {np.std(late):,.0f} ({per_seed}) | "
            f"{late_fails}/{late_episodes} | {speed:.1f} | {best:,.0f} | {comp_s} |"
        )
        n = min(len(r) for r in runs.values())
        steps = _at_axis(next(iter(runs.values()))[:n], args.axis, folder)
        curves = np.array([[np.mean(rec["returns"]) for rec in r[:n]] for r in runs.values()])
        ax.plot(steps, curves.mean(axis=0), marker=".", label=f"{folder.name} ({len(runs)} seeds)")
        ax.fill_between(steps, curves.min(axis=0), curves.max(axis=0), alpha=0.15)
    if ref_ret is not None:
        ax.axhline(ref_ret, color="k", ls="--", lw=1, label="IDM + MOBIL driver")
    ax.set_yscale("symlog", linthresh=1e4)
    ax.set_xlabel(AXES[args.axis])
    ax.set_ylabel("eval return (5 x 500 steps; mean over seeds, min-max band)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "comparison.png", dpi=90)
    text = "\n".join(lines)
    (out / "comparison.md").write_text(text + "\n")
    print(text)


def build_parser() -> argparse.ArgumentParser:
    """The command line (``run``, ``compare``, ``summarize``); a seed folder is bundled by ``sb3-edsac bundle``."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(required=True)
    r = sub.add_parser("run", help="train one seed with periodic fixed-seed evaluation")
    r.add_argument("--out", required=True, help="study folder (one seed_<k>/ per seed)")
    r.add_argument("--algo", choices=["edsac", "edsac_m6", "dsac", *PRESETS], default="edsac")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--steps", type=int, default=100_000, help="env steps")
    r.add_argument("--eval-every", type=int, default=5_000, help="env steps between evaluations")
    r.add_argument("--variant", choices=["v1", "t"], default="v1")
    r.add_argument("--reward-scale", type=float, default=0.01)
    r.add_argument("--learning-starts", type=int, default=2_000)
    r.add_argument("--train-freq", type=int, default=4, help="env steps per training round")
    r.add_argument("--gradient-steps", type=int, default=1, help="gradient steps per training round")
    r.add_argument("--batch-size", type=int, default=256)
    r.add_argument("--n-steps", type=int, default=1, help="n-step returns (1: the papers' one-step targets)")
    r.add_argument("--tau", type=float, default=0.005)
    r.add_argument("--gamma", type=float, default=0.99, help="discount factor (Table II: 0.99)")
    r.add_argument(
        "--lr",
        default="3e-4",
        help="rate of every optimizer: a constant, a schedule string ('cos_3e-4_3e-5', 'lin_3e-4'), or 'table2' "
        "(the paper's cosine schedules)",
    )
    r.add_argument(
        "--target-entropy", type=float, default=None, help="target entropy of the learned alpha (default: -dim(action))"
    )
    r.add_argument(
        "--start-lane-weights",
        type=float,
        nargs="+",
        default=None,
        help="relative weights of the training episodes' start lanes, rightmost first (default: uniform)",
    )
    r.add_argument(
        "--train-episode-steps",
        type=int,
        default=EPISODE_STEPS,
        help=f"length of the training episodes in env steps (truncation; default {EPISODE_STEPS}, the evaluations' length)",
    )
    r.add_argument(
        "--warmup-steps",
        type=int,
        default=0,
        help="env steps the IDM + MOBIL driver acts first, counted in --steps (sb3_edsac.warmup; default 0: none)",
    )
    r.add_argument(
        "--warmup-noise-std",
        type=float,
        default=0.0,
        help="Gaussian noise on the driver's actions, std in the scaled action units [-1, 1] (default 0: none)",
    )
    r.add_argument(
        "--warmup-handover",
        type=int,
        default=0,
        help="the driver drives only each episode's first H env steps, H falling linearly to 0 at --warmup-steps "
        "(sb3_edsac.warmup; default 0: the driver drives the whole warm-up)",
    )
    r.add_argument("--resume", action="store_true", help="continue model.zip + replay_buffer.pkl of the seed folder")
    r.set_defaults(func=run)
    c = sub.add_parser("compare", help="several study folders side by side (table + figure)")
    c.add_argument("folders", nargs="+")
    c.add_argument("--out", required=True)
    c.add_argument("--last", type=int, default=5, help="late-training window (evaluations)")
    c.add_argument("--seeds", type=int, nargs="+", default=None, help="compare only these seeds (default: all)")
    c.add_argument("--until", type=int, default=None, help="only the evaluations up to this many env steps (or updates)")
    c.add_argument(
        "--axis", choices=list(AXES), default="steps", help="x axis and unit of --until: env steps or gradient updates"
    )
    c.set_defaults(func=compare)
    s = sub.add_parser("summarize", help="table + figure of a study folder")
    s.add_argument("folder")
    s.set_defaults(func=summarize)
    return ap


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args.func(args)


if __name__ == "__main__":
    main()
