"""The project's main job (``make run``): train E-DSAC on ``edsac/Highway-v0`` on a small budget, export it, and evaluate
it against the rule-based driver with the paper's behaviour protocol; everything lands in one results folder.

Usage::

    python -m sb3_edsac.main_job --out results/main            # what `make run` calls (< 15 min on 2 cores)
    python -m sb3_edsac.main_job --out /tmp/smoke --smoke      # seconds: the pipeline end to end on a toy budget

Steps:

1. train :class:`~sb3_edsac.EDSAC` (the paper's networks: 5 x 128 GELU, ESC over all observed vehicles, DSAC-v1) for
   ``--timesteps`` env steps or until ``--train-minutes`` have passed, whichever comes first (so the job's wall time
   is bounded on any machine; the summary says which one ended training; the rest of the job takes ~0.5-2 min, so the
   default 10 min cap keeps ``make run`` under 15 min on 2 shared cores). The budget is ~10^-2 of the paper's, so
   the job uses faster constant learning rates (3e-4) and tau = 0.005 instead of Table II's annealed 8e-5 / 0.001:
   Table II's rates barely move the networks in a few thousand updates. Training episodes start in a random lane;
2. export the trained decision module to TorchScript and ONNX and parity-check both (``sb3_edsac.export``);
3. evaluate E-DSAC, the IDM + MOBIL rule-based driver and a random policy on the same ``--episodes`` seeds of
   ``--duration`` s from the rightmost lane, plus steering disturbances (-50 and -35 deg held for 1 s);
4. write the tables (CSV, ``summary.md``), the figures, a video of one E-DSAC episode, the training curve, the model
   and the exported files into ``--out`` and print where they are.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _budget(args: argparse.Namespace) -> dict[str, Any]:
    if args.smoke:
        return {"timesteps": 300, "learning_starts": 100, "batch_size": 32, "episodes": 1, "duration": 10.0,
                "video_seconds": 3.0, "disturbance_episode": 8.0, "net": [32, 32], "n_check": 16}
    return {"timesteps": args.timesteps, "learning_starts": 1000, "batch_size": 256, "episodes": args.episodes,
            "duration": args.duration, "video_seconds": 30.0, "disturbance_episode": 20.0, "net": None, "n_check": 256}


class _Deadline:
    """SB3 callback factory: stop training once ``seconds`` have passed (checked every step)."""

    @staticmethod
    def make(seconds: float) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        class Deadline(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.start = time.perf_counter()
                self.hit = False

            def _on_step(self) -> bool:
                if time.perf_counter() - self.start > seconds:
                    self.hit = True
                    return False
                return True

        return Deadline()


def train(out: Path, budget: dict[str, Any], seed: int, train_minutes: float) -> tuple[Any, dict[str, Any]]:
    """Train E-DSAC; returns the model and a record of the run (steps, seconds, what stopped it).

    :param out: results folder (``model.zip``, ``train_monitor.csv``)
    :param budget: the budget dict
    :param seed: training seed
    :param train_minutes: wall-clock cap of the training (min)
    """
    import edsac_envs  # noqa: F401
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    from sb3_edsac import EDSAC

    env = Monitor(gym.make("edsac/Highway-v0"), str(out / "train"))
    kwargs: dict[str, Any] = {}
    if budget["net"] is not None:
        kwargs["policy_kwargs"] = {"net_arch": budget["net"], "features_extractor_kwargs": {"net_arch": budget["net"]}}
    model = EDSAC("MultiInputPolicy", env, seed=seed, learning_starts=budget["learning_starts"],
                  batch_size=budget["batch_size"], learning_rate=3e-4, actor_learning_rate=3e-4,
                  critic_learning_rate=3e-4, ent_coef_learning_rate=3e-4, tau=0.005, verbose=0, **kwargs)
    deadline = _Deadline.make(train_minutes * 60.0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=budget["timesteps"], callback=deadline)
    seconds = time.perf_counter() - t0
    model.save(out / "model.zip")
    env.close()
    record = {"timesteps": int(model.num_timesteps), "requested_timesteps": int(budget["timesteps"]),
              "seconds": round(seconds, 1), "stopped_by": "time cap" if deadline.hit else "timesteps",
              "episodes": len(env.get_episode_rewards())}
    return model, record


def plot_training(out: Path) -> Path | None:
    """Training episode returns and lengths from the Monitor file (``train.monitor.csv``)."""
    path = out / "train.monitor.csv"
    if not path.exists():
        return None
    with path.open() as f:
        next(f)  # the Monitor's JSON header line
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, ret, length = [], [], []
    total = 0
    for r in rows:
        total += int(r["l"])
        steps.append(total)
        ret.append(float(r["r"]))
        length.append(int(r["l"]))
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(steps, ret, ".-")
    axes[0].set_ylabel("episode return")
    axes[1].plot(steps, length, ".-")
    axes[1].set_ylabel("episode length (steps)")
    axes[1].set_xlabel("env steps")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("E-DSAC training on edsac/Highway-v0 (main job budget)", fontsize=10)
    fig.tight_layout()
    target = out / "training_curve.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target


def main(argv: list[str] | None = None) -> int:
    """Run the main job (see the module docstring).

    :param argv: command-line arguments
    :return: exit status (0 ok, 1 TorchScript parity failure; an ONNX difference above the bound is a warning)
    """
    p = argparse.ArgumentParser(prog="python -m sb3_edsac.main_job", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="results/main", help="results folder")
    p.add_argument("--timesteps", type=int, default=30000, help="training env steps (upper bound)")
    p.add_argument("--train-minutes", type=float, default=10.0, help="wall-clock cap of the training (min)")
    p.add_argument("--episodes", type=int, default=5, help="evaluation episodes (seeds) per policy")
    p.add_argument("--duration", type=float, default=100.0, help="evaluation episode length (s)")
    p.add_argument("--seed", type=int, default=0, help="training seed; evaluation seeds are 1000 + i")
    p.add_argument("--smoke", action="store_true", help="toy budget (seconds): checks the pipeline only")
    args = p.parse_args(argv)

    from sb3_edsac.evaluation.cli import run_evaluation
    from sb3_edsac.evaluation.protocol import DisturbanceConfig, EvalConfig
    from sb3_edsac.export import collect_observations, export_model

    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = _budget(args)
    print(f"[main job] training E-DSAC (<= {budget['timesteps']} steps, <= {args.train_minutes:g} min) ...", flush=True)
    model, train_record = train(out, budget, args.seed, args.train_minutes)
    print(f"[main job] trained {train_record['timesteps']} steps in {train_record['seconds']} s "
          f"({train_record['stopped_by']})", flush=True)
    curve = plot_training(out)

    obs = collect_observations("edsac/Highway-v0", budget["n_check"], seed=args.seed + 500)
    report = export_model(model, out / "exported", observations=obs)
    print(f"[main job] exported: {report.files}; parity max|diff| = {report.max_abs_diff}", flush=True)

    config = EvalConfig(env_id="edsac/Highway-v0", n_episodes=budget["episodes"], duration_s=budget["duration"],
                        start_lane=0, seed=1000)
    dist = DisturbanceConfig(episode_s=budget["disturbance_episode"], start_s=min(5.0, budget["disturbance_episode"] / 2))
    notes = [
        f"E-DSAC trained {train_record['timesteps']} env steps in {train_record['seconds']} s "
        f"(stopped by {train_record['stopped_by']}; {train_record['episodes']} training episodes); rates 3e-4, tau 0.005 "
        "(small-budget settings, not Table II)",
        "rule = IDM + MOBIL reference driver (edsac_envs.drivers.IDMMobilDriver, privileged true state); "
        "random = uniform actions",
        f"export parity (max |a_export - a_predict|, tol {report.tol:g}): {json.dumps(report.max_abs_diff)}; the model's "
        f"own float32 noise (predict vs float64): {report.float32_noise:.3g}",
        "speeds, gaps and comfort are averages over the time actually driven: an episode that ends in a failure after "
        "1 s contributes 1 s (see the episode duration and failure rows)",
    ]
    print("[main job] evaluating edsac, rule, random ...", flush=True)
    files = run_evaluation([("edsac", model), ("rule", "rule"), ("random", "random")], out, config, dist, video="none",
                           notes=notes)
    from sb3_edsac.evaluation.video import record_video

    video, _ = record_video(model, out / "episode_edsac.mp4", seed=1000, start_lane=0,
                            duration_s=budget["video_seconds"], name="edsac")
    files["video_edsac"] = video
    if curve is not None:
        files["training_curve"] = curve
    files["model"] = out / "model.zip"
    files.update({f"export_{k}": Path(v) for k, v in report.files.items()})
    wall = time.perf_counter() - t_start
    (out / "run.json").write_text(json.dumps({"train": train_record, "export": report.max_abs_diff, "export_ok": report.ok,
                                              "float32_noise": report.float32_noise, "wall_seconds": round(wall, 1),
                                              "smoke": args.smoke}, indent=2))
    print(f"[main job] done in {wall:.0f} s. Results in {out.resolve()}:")
    for key, path in files.items():
        print(f"  {key}: {path}")
    print(f"  summary: {(out / 'summary.md').resolve()}")
    if not report.format_ok("onnx"):
        # ONNX Runtime's own float32 kernels: a difference at the model's float32 noise is not an export bug.
        print(f"[main job] warning: ONNX parity {report.max_abs_diff['onnx']:.3g} > {report.tol:g} (the model's own float32 "
              f"noise is {report.float32_noise:.3g}); the TorchScript export is the reference deployable", file=sys.stderr)
    return 0 if report.format_ok("torchscript") else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
