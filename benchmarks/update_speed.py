"""Gradient updates per second of DSAC v1, DSAC-T, SB3 SAC and sb3-contrib TQC with identical networks and batch.

Every algorithm gets the same MLP (``--net`` hidden units, ReLU), the same batch size and a replay buffer filled with
the same random Pendulum-v1 transitions; ``model.train`` is timed directly (no environment steps). Rounds are
interleaved (A, B, C, D, A, B, ...) so background load hits every algorithm alike; the median round is reported, as a
ratio to SAC measured in the same run.

    python benchmarks/update_speed.py --steps 300 --rounds 5
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch as th
from _common import machine, write_json
from sb3_contrib import TQC
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from sb3_edsac import DSAC


def build(name: str, net: list[int], batch_size: int, seed: int):
    common = dict(batch_size=batch_size, learning_starts=0, seed=seed, verbose=0)
    kwargs = dict(net_arch=net, activation_fn=th.nn.ReLU)
    if name == "DSAC-v1":
        return DSAC("MlpPolicy", "Pendulum-v1", variant="v1", policy_kwargs=kwargs, **common)
    if name == "DSAC-T":
        return DSAC("MlpPolicy", "Pendulum-v1", variant="t", policy_kwargs=kwargs, **common)
    if name == "SAC":
        return SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=kwargs, **common)
    if name == "TQC":
        return TQC("MlpPolicy", "Pendulum-v1", policy_kwargs=kwargs, **common)
    raise ValueError(name)


def fill(model, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    env = model.get_env()
    obs = env.reset()
    for _ in range(n):
        action = rng.uniform(-1, 1, (1, 1)).astype(np.float32)
        next_obs, reward, done, infos = env.step(action * 2.0)
        model.replay_buffer.add(obs, next_obs, action, reward, done, infos)
        obs = next_obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300, help="gradient steps per timed round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--net", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    names = ["SAC", "DSAC-v1", "DSAC-T", "TQC"]
    models = {}
    for name in names:
        m = build(name, args.net, args.batch_size, seed=0)
        m.set_logger(configure(None, [""]))
        fill(m, 2000, seed=0)
        m.train(gradient_steps=20, batch_size=args.batch_size)  # warm-up
        models[name] = m
    rates: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(args.rounds):
        for name in names:
            t0 = time.perf_counter()
            models[name].train(gradient_steps=args.steps, batch_size=args.batch_size)
            rates[name].append(args.steps / (time.perf_counter() - t0))
    med = {n: statistics.median(r) for n, r in rates.items()}
    result = {
        "command": "python benchmarks/update_speed.py "
        + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()),
        "machine": machine(),
        "updates_per_s_median": med,
        "updates_per_s_rounds": rates,
        "ratio_to_sac": {n: med[n] / med["SAC"] for n in names},
    }
    path = write_json("update_speed.json", result)
    print("| algorithm | updates/s (median) | ratio to SAC |\n|---|---|---|")
    for n in names:
        print(f"| {n} | {med[n]:.1f} | {med[n] / med['SAC']:.2f}x |")
    print(f"written {path}")


if __name__ == "__main__":
    main()
