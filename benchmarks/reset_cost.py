"""Cost of an ``edsac/Highway-v0`` reset with the traffic warm-up and the ego fit, against no warm-up (same run).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/reset_cost.py --resets 100

Interleaved blocks (warm-up 20 s, then 0 s), best of 3; also the cost of a 500-step episode of random actions (no
resets), so the reset's share of an episode is visible.
"""

from __future__ import annotations

import argparse
import time

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np


def reset_ms(warmup: float, n: int) -> float:
    env = gym.make("edsac/Highway-v0", config={"traffic": {"warmup_time": warmup}})
    env.reset(seed=0)
    t0 = time.process_time()
    for i in range(n):
        env.reset(seed=1 + i)
    env.close()
    return 1e3 * (time.process_time() - t0) / n


def step_ms(n: int) -> float:
    env = gym.make("edsac/Highway-v0", config={"max_episode_steps": 10**6})
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(env.action_space.low, env.action_space.high, (n, 2)) * 0.05
    t0 = time.process_time()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    env.close()
    return 1e3 * (time.process_time() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--resets", type=int, default=100)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    warm, cold, step = [], [], []
    for _ in range(3):
        warm.append(reset_ms(20.0, args.resets))
        cold.append(reset_ms(0.0, args.resets))
        step.append(step_ms(args.steps))
    w, c, s = min(warm), min(cold), min(step)
    print(
        f"reset with 20 s warm-up {w:.1f} ms, without {c:.1f} ms (CPU time, best of 3); env step {s:.3f} ms; "
        f"a 500-step episode {500 * s:.0f} ms + reset: the warm-up adds {100 * (w - c) / (500 * s + c):.0f} %"
    )


if __name__ == "__main__":
    main()
