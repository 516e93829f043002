"""What the warm-up driver's data looks like with ``warmup_noise_std``: the IDM + MOBIL driver with noisy actions.

During a warm-up (``sb3_edsac.warmup``) the env executes the driver's action plus Gaussian noise in the scaled units
[-1, 1] (:func:`sb3_edsac.warmup.add_warmup_noise`, the same function the training uses). This script drives the
driver so on 500-step episodes (seeds 1000, 1001, ...: the learning benchmark's five evaluation seeds and the next
ones) and reports, per noise level: the mean return (paper units), failures by type, mean speed (km/h), and how far
from its lane centre the ego goes (95th and 99th percentile of |d - lane centre| over all steps, m). It tells whether a
noise level still gives survivable, useful data (a return near the clean driver's, few failures) and whether it
reaches states the clean driver never shows (the tails of the lateral offset).

    python benchmarks/noisy_driver.py --std 0 0  --std 0.3 0  --std 0.3 0.3  --std 0.6 0.3 \\
        --out benchmarks/results/noisy_driver.json      # and a Markdown table on stdout
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
from edsac_envs.core.task import ACTION_HIGH, ACTION_LOW
from edsac_envs.drivers import IDMMobilDriver

from sb3_edsac.harness.evaluation.fixed_seed import ENV_ID, EPISODE_STEPS, EVAL_SEEDS
from sb3_edsac.warmup import add_warmup_noise, check_warmup_noise_std

MID = (ACTION_HIGH + ACTION_LOW) / 2.0
HALF = (ACTION_HIGH - ACTION_LOW) / 2.0


def drive(std: tuple[float, ...], seeds: list[int], steps: int, noise_seed: int) -> dict[str, Any]:
    """The driver with noise ``std`` (scaled units, per action dimension) on one episode per reset seed.

    :param std: noise standard deviations (steering-wheel increment, acceleration), scaled units
    :param seeds: env reset seeds
    :param steps: episode length cap (steps of 0.1 s)
    :param noise_seed: seed of the noise generator
    :return: per-episode returns, failures, speeds and lengths, and the lateral-offset percentiles (m)
    """
    rng = np.random.default_rng(noise_seed)
    env = gym.make(ENV_ID, config={"max_episode_steps": int(steps)})
    returns, failures, speeds, lengths, offsets = [], [], [], [], []
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            driver, ret, v, failure, n = IDMMobilDriver(env), 0.0, [], None, 0
            while n < steps:
                action, _ = driver.predict(obs, deterministic=True)
                scaled = add_warmup_noise((np.asarray(action, dtype=np.float32) - MID) / HALF, std, rng)
                obs, reward, terminated, truncated, info = env.step((MID + HALF * scaled).astype(np.float32).ravel())
                task = env.unwrapped.task
                offsets.append(abs(float(task.d) - float(task.road.lane_center(task.lane))))
                n, ret = n + 1, ret + float(reward)
                v.append(float(info["speed"]))
                if terminated or truncated:
                    failure = info["failure"]
                    break
            returns.append(ret)
            failures.append(failure)
            speeds.append(3.6 * float(np.mean(v)))
            lengths.append(n)
    finally:
        env.close()
    return {
        "std": list(std),
        "returns": returns,
        "failures": failures,
        "speed_kmh": speeds,
        "lengths": lengths,
        "offset_p95_m": float(np.percentile(offsets, 95)),
        "offset_p99_m": float(np.percentile(offsets, 99)),
    }


def table(rows: list[dict[str, Any]]) -> str:
    """A Markdown table of :func:`drive` results, one row per noise level."""
    out = [
        "| noise std (steering, acceleration) | return (mean +- std) | failures | speed (km/h) | "
        "lane-centre offset p95 / p99 (m, lane changes included) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        fails = Counter(f for f in r["failures"] if f)
        failed = f"{sum(fails.values())} of {len(r['failures'])}" + (
            " (" + ", ".join(f"{k} {v}" for k, v in fails.most_common()) + ")" if fails else ""
        )
        out.append(
            f"| {', '.join(f'{s:g}' for s in r['std'])} | {np.mean(r['returns']):,.0f} +- {np.std(r['returns']):,.0f} | "
            f"{failed} | {np.mean(r['speed_kmh']):.1f} | {r['offset_p95_m']:.2f} / {r['offset_p99_m']:.2f} |"
        )
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--std", nargs=2, type=float, action="append", metavar=("STEER", "ACC"), help="noise level (repeat)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per level (reset seeds 1000, 1001, ...)")
    p.add_argument("--steps", type=int, default=EPISODE_STEPS, help="steps per episode (0.1 s each)")
    p.add_argument("--noise-seed", type=int, default=0, help="seed of the noise draws")
    p.add_argument("--out", type=Path, default=None, help="JSON file for the results (with the command)")
    return p


def main(argv: list[str] | None = None) -> None:
    """Drive every noise level and print the table."""
    args = build_parser().parse_args(argv)
    levels = args.std or [[0.0, 0.0], [0.3, 0.3]]
    seeds = [EVAL_SEEDS[0] + i for i in range(int(args.episodes))]
    rows, t0 = [], time.perf_counter()
    for level in levels:
        std = check_warmup_noise_std(list(level))
        rows.append(drive(std if isinstance(std, tuple) else (std,), seeds, args.steps, args.noise_seed))
    print(table(rows))
    if args.out is not None:
        record = {
            "command": "python benchmarks/noisy_driver.py " + " ".join(argv or []),
            "seeds": seeds,
            "rows": rows,
            "wall_s": time.perf_counter() - t0,
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
