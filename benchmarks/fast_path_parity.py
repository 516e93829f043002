"""Does E-DSAC learn the same with the bf16 feature net (fast path) as in float32? Short runs on edsac/Highway-v0.

Per seed, two E-DSAC runs that differ only in ``features_extractor_kwargs=dict(precision=...)`` (``"auto"`` = bf16
inside updates on AMX / AVX512-BF16 CPUs, vs ``"fp32"``), with the main job's small-budget settings (learning rates
3e-4, tau 0.005, batch 256, 1000 warm-up steps, one update per env step). After every update the script records
``train/critic_loss``, ``train/q_mean``, ``train/sigma_mean`` and ``train/actor_loss``; it reports their means over
windows of ``--window`` steps, per precision (mean over seeds), and compares the fast-vs-fp32 difference with the
seed-to-seed difference of the fp32 runs: the same seed in two precisions diverges after the first rounding
difference, so seed-to-seed spread is the scale a precision effect has to stand out from. Env steps/s of each whole
run are reported too (a long-run ``learn`` speed).

    python benchmarks/fast_path_parity.py --steps 5000 --seeds 0 1      # ~12 min of CPU on 2 shared vCPUs
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Any

import numpy as np
import torch as th
from _common import machine, write_json
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_edsac import EDSAC, fast_path

KEYS = ("train/critic_loss", "train/q_mean", "train/sigma_mean", "train/actor_loss")
PRECISIONS = ("auto", "fp32")
LEARNING_STARTS = 1000  # env steps before the first update


class TrainTrace(BaseCallback):
    """Record the ``train/`` values the last update logged, at the start of each rollout (i.e. after each update).

    :param keys: logger keys to record
    """

    def __init__(self, keys: tuple[str, ...] = KEYS) -> None:
        super().__init__()
        self.keys = keys
        self.trace: list[tuple[int, dict[str, float]]] = []

    def _on_rollout_start(self) -> None:
        values = self.model.logger.name_to_value
        if "train/critic_loss" in values:
            self.trace.append((int(self.num_timesteps), {k: float(values[k]) for k in self.keys if k in values}))

    def _on_step(self) -> bool:
        return True


def run(precision: str, seed: int, steps: int) -> dict[str, Any]:
    """One E-DSAC run on edsac/Highway-v0.

    :param precision: ``"auto"`` or ``"fp32"``
    :param seed: seed of the model and the env
    :param steps: env steps
    :return: the trace, wall seconds, env steps/s and the training episode returns
    """
    import edsac_envs  # noqa: F401  (registers edsac/Highway-v0)

    env = make_vec_env("edsac/Highway-v0", n_envs=1, seed=seed)
    model = EDSAC(
        "MultiInputPolicy",
        env,
        seed=seed,
        learning_starts=LEARNING_STARTS,
        batch_size=256,
        learning_rate=3e-4,
        actor_learning_rate=3e-4,
        critic_learning_rate=3e-4,
        ent_coef_learning_rate=3e-4,
        tau=0.005,
        policy_kwargs=dict(features_extractor_kwargs=dict(precision=precision)),
    )
    trace = TrainTrace()
    t0 = time.perf_counter()
    model.learn(steps, callback=trace)
    seconds = time.perf_counter() - t0
    returns = [float(info["r"]) for info in model.ep_info_buffer]
    resolved = model.critic.features_extractor.resolved_precision("cpu")
    env.close()
    return {
        "precision": precision,
        "resolved": resolved,
        "seed": seed,
        "seconds": seconds,
        "steps_per_s": steps / seconds,
        "trace": trace.trace,
        "last_episode_returns": returns,
    }


def windows(trace: list[tuple[int, dict[str, float]]], key: str, window: int, steps: int) -> list[float]:
    """Means of ``key`` over consecutive windows of ``window`` env steps from the first update on (NaN where a window
    has no update).

    :param trace: (timestep, values) pairs
    :param key: logger key
    :param window: window length (env steps)
    :param steps: total env steps of the run
    :return: one mean per window
    """
    out = []
    for start in range(LEARNING_STARTS, steps, window):
        vals = [v[key] for t, v in trace if start < t <= start + window and key in v]
        out.append(float(np.mean(vals)) if vals else float("nan"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--window", type=int, default=1000, help="env steps per reported window")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    runs = [run(p, seed, args.steps) for seed in args.seeds for p in PRECISIONS]  # alternate: load hits both alike

    table: dict[str, dict[str, list[float]]] = {}
    for key in KEYS:
        per = {p: [windows(r["trace"], key, args.window, args.steps) for r in runs if r["precision"] == p] for p in PRECISIONS}
        mean = {p: np.nanmean(np.array(v), axis=0) for p, v in per.items()}
        fp32 = np.array(per["fp32"])
        table[key] = {
            "fast_mean": mean["auto"].tolist(),
            "fp32_mean": mean["fp32"].tolist(),
            "fast_minus_fp32": (mean["auto"] - mean["fp32"]).tolist(),
            "fp32_seed_spread": (np.nanmax(fp32, axis=0) - np.nanmin(fp32, axis=0)).tolist() if len(fp32) > 1 else [],
        }
    payload = {
        "command": "python " + " ".join(sys.argv),
        "machine": machine(),
        "native_bf16_cpu": fast_path.native_bf16("cpu"),
        "window_steps": args.window,
        "windows": table,
        "runs": [{k: v for k, v in r.items() if k != "trace"} for r in runs],
        "traces": {f"{r['precision']}_seed{r['seed']}": r["trace"] for r in runs},
    }
    print("| run | resolved precision | env steps/s | mean training return (last <= 100 episodes) |\n|---|---|---|---|")
    for r in runs:
        ret = statistics.mean(r["last_episode_returns"]) if r["last_episode_returns"] else float("nan")
        print(f"| {r['precision']} seed {r['seed']} | {r['resolved']} | {r['steps_per_s']:.1f} | {ret:.1f} |")
    ends = [LEARNING_STARTS + (i + 1) * args.window for i in range(len(table[KEYS[0]]["fast_mean"]))]
    print("\n| value | " + " | ".join(f"steps {e - args.window}-{e}" for e in ends) + " |\n|---|" + "---|" * len(ends))
    for key, row in table.items():
        for label, values in (
            ("fast", row["fast_mean"]),
            ("fp32", row["fp32_mean"]),
            ("fast - fp32", row["fast_minus_fp32"]),
            ("fp32 seed spread", row["fp32_seed_spread"]),
        ):
            if values:
                print(f"| {key.split('/')[1]} {label} | " + " | ".join(f"{v:.3g}" for v in values) + " |")
    print("written", write_json("fast_path_parity.json", payload))


if __name__ == "__main__":
    main()
