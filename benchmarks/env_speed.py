"""Env steps per second: edsac/Highway-v0 vs highway-env's highway-v0 configured alike.

Both: 4 lanes, N vehicles (25, 50, 100), simulation and policy frequency 10 Hz, continuous actions, random actions
from a seeded generator, resets excluded from the timing (an episode end triggers a reset outside the timer).
Reports process CPU time (robust to other jobs on shared machines) and wall time. Each env is measured ``--repeats``
times, the two envs interleaved so both see the same load, and the best repeat of each is reported (as ``timeit``
does: other jobs only ever slow a run down).

    OMP_NUM_THREADS=1 SDL_VIDEODRIVER=dummy .venv/bin/python benchmarks/env_speed.py [--steps 2000] [--hw-steps 200] \
        [--repeats 3]
"""

from __future__ import annotations

import argparse
import platform
import time

import edsac_envs  # noqa: F401
import gymnasium as gym
import highway_env
import numpy as np


def measure(env: gym.Env, steps: int, seed: int = 0) -> tuple[float, float]:
    """(CPU steps/s, wall steps/s) over ``steps`` random-action steps, resets excluded."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    low, high = env.action_space.low, env.action_space.high
    cpu = wall = 0.0
    for _ in range(steps):
        a = rng.uniform(low, high).astype(np.float32)
        c0, w0 = time.process_time(), time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
        if term or trunc:
            env.reset()
    return steps / cpu, steps / wall


def ours(n: int) -> gym.Env:
    return gym.make("edsac/Highway-v0", config={"traffic": {"vehicles_count": n}})


def theirs(n: int) -> gym.Env:
    return gym.make(
        "highway-v0",
        config={
            "lanes_count": 4,
            "vehicles_count": n,
            "simulation_frequency": 10,
            "policy_frequency": 10,
            "action": {"type": "ContinuousAction"},
            "duration": 1000,
        },
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000, help="steps per measurement for edsac/Highway-v0")
    p.add_argument("--hw-steps", type=int, default=200, help="steps per measurement for highway-v0")
    p.add_argument("--vehicles", type=int, nargs="+", default=[25, 50, 100])
    p.add_argument("--repeats", type=int, default=3, help="measurements per env and vehicle count; the best is reported")
    args = p.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
        f"numpy {np.__version__}, highway-env {highway_env.__version__ if hasattr(highway_env, '__version__') else '?'}"
    )
    print("| vehicles | edsac/Highway-v0 CPU steps/s (wall) | highway-v0 CPU steps/s (wall) | ratio (CPU) | ours ms/step |")
    print("|---|---|---|---|---|")
    for n in args.vehicles:
        o_env, h_env = ours(n), theirs(n)
        o_runs, h_runs = [], []
        for _ in range(max(args.repeats, 1)):  # interleaved: both envs see the same load
            o_runs.append(measure(o_env, args.steps))
            h_runs.append(measure(h_env, args.hw_steps))
        (o_cpu, o_wall), (h_cpu, h_wall) = max(o_runs), max(h_runs)
        print(
            f"| {n} | {o_cpu:.0f} ({o_wall:.0f}) | {h_cpu:.1f} ({h_wall:.1f}) | {o_cpu / h_cpu:.0f}x | {1e3 / o_cpu:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
