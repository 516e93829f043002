"""Sampling cost of the n-step Dict buffer against SB3's one-step DictReplayBuffer, measured in the same run.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/nstep_buffer.py

Both buffers hold the same 100k transitions of ``edsac/Highway-v0``-shaped observations (vehicles (20, 6), mask (20,),
ego (20,)) with episodes of 500 steps; each call samples a batch of 256 (the learning benchmark's). Prints the mean
time per sample call (ms) and the ratio; an E-DSAC gradient step costs ~25-40 ms (BENCHMARKS.md), so what matters
is the added time per update.
"""

from __future__ import annotations

import time

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer

from sb3_edsac.buffers import NStepDictReplayBuffer

SIZE, BATCH, CALLS = 100_000, 256, 2000
OBS = spaces.Dict(
    {
        "vehicles": spaces.Box(-np.inf, np.inf, (20, 6), np.float32),
        "mask": spaces.Box(0, 1, (20,), np.float32),
        "ego": spaces.Box(-np.inf, np.inf, (20,), np.float32),
    }
)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)


def fill(buf: DictReplayBuffer, rng: np.random.Generator) -> None:
    for t in range(SIZE):
        obs = {k: rng.normal(size=(1, *s.shape)).astype(np.float32) for k, s in OBS.spaces.items()}
        buf.add(
            obs,
            obs,
            rng.uniform(-1, 1, (1, 2)),
            np.array([rng.normal()]),
            np.array([t % 500 == 499]),
            [{"TimeLimit.truncated": t % 500 == 499}],
        )


def time_sampling(buf: DictReplayBuffer) -> float:
    np.random.seed(0)
    buf.sample(BATCH)
    t0 = time.perf_counter()
    for _ in range(CALLS):
        buf.sample(BATCH)
    return (time.perf_counter() - t0) / CALLS * 1e3


def main() -> None:
    one = DictReplayBuffer(SIZE, OBS, ACT, device="cpu")
    five = NStepDictReplayBuffer(SIZE, OBS, ACT, device="cpu", n_steps=5, gamma=0.99)
    fill(one, np.random.default_rng(0))
    fill(five, np.random.default_rng(0))
    rounds = [(time_sampling(one), time_sampling(five)) for _ in range(3)]  # interleaved: same machine state
    a, b = (float(np.median(x)) for x in zip(*rounds))
    print(f"DictReplayBuffer (one-step): {a:.3f} ms per batch of {BATCH}")
    print(f"NStepDictReplayBuffer (n=5): {b:.3f} ms per batch of {BATCH}  ({b / a:.2f}x, +{b - a:.3f} ms per update)")


if __name__ == "__main__":
    main()
