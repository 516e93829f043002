"""Final return on Pendulum-v1 of DSAC v1, DSAC-T, SB3 SAC and sb3-contrib TQC (RL-Zoo hyper-parameters).

RL-Zoo's Pendulum-v1 settings for all: 20k steps, ``learning_rate=1e-3``, everything else the algorithm's default.
After training, a deterministic evaluation over 10 episodes. Each (algorithm, seed) result is appended to
``benchmarks/results/pendulum.json`` as soon as it is done, so an interrupted run resumes where it stopped.

    python benchmarks/pendulum.py --steps 20000 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch as th
from _common import RESULTS, machine, write_json
from sb3_contrib import TQC
from stable_baselines3 import SAC
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_edsac import DSAC

# RL-Zoo benchmark.md, one run each, deterministic evaluation (docs/dsac.md).
ZOO_RESULTS = {"SAC": "-157.0 +- 88.7", "TQC": "-151.3 +- 87.9"}


def make(name: str, seed: int):
    common = dict(learning_rate=1e-3, seed=seed, verbose=0)
    if name == "DSAC-v1":
        return DSAC("MlpPolicy", "Pendulum-v1", variant="v1", **common)
    if name == "DSAC-T":
        return DSAC("MlpPolicy", "Pendulum-v1", variant="t", **common)
    if name == "SAC":
        return SAC("MlpPolicy", "Pendulum-v1", **common)
    if name == "TQC":
        return TQC("MlpPolicy", "Pendulum-v1", **common)
    raise ValueError(name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--algos", nargs="+", default=["DSAC-v1", "DSAC-T", "SAC", "TQC"])
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args()
    th.set_num_threads(1)

    path = RESULTS / "pendulum.json"
    runs = json.loads(path.read_text())["runs"] if path.exists() else []
    done = {(r["algo"], r["seed"], r["steps"]) for r in runs}
    for seed in args.seeds:
        for algo in args.algos:
            if (algo, seed, args.steps) in done:
                continue
            t0 = time.perf_counter()
            model = make(algo, seed)
            model.learn(args.steps)
            mean, std = evaluate_policy(model, model.get_env(), n_eval_episodes=args.eval_episodes, deterministic=True)
            runs.append(
                dict(
                    algo=algo,
                    seed=seed,
                    steps=args.steps,
                    mean_return=float(mean),
                    std_return=float(std),
                    wall_s=time.perf_counter() - t0,
                )
            )
            write_json("pendulum.json", {"machine": machine(), "command": "python benchmarks/pendulum.py", "runs": runs})
            print(f"{algo} seed {seed}: {mean:.1f} +- {std:.1f} ({time.perf_counter() - t0:.0f} s)", flush=True)

    print("| algorithm | mean +- std over seeds (final deterministic return) | seeds | RL-Zoo reference |")
    print("|---|---|---|---|")
    sac = [r["mean_return"] for r in runs if r["algo"] == "SAC" and r["steps"] == args.steps]
    for algo in args.algos:
        vals = [r["mean_return"] for r in runs if r["algo"] == algo and r["steps"] == args.steps]
        if not vals:
            continue
        rel = f" ({np.mean(vals) / np.mean(sac):.2f}x SAC's mean)" if sac and algo != "SAC" else ""
        print(f"| {algo} | {np.mean(vals):.1f} +- {np.std(vals):.1f}{rel} | {len(vals)} | {ZOO_RESULTS.get(algo, '-')} |")


if __name__ == "__main__":
    main()
