"""Helpers shared by the benchmark scripts: machine description and result files."""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure
from stable_baselines3.common.save_util import load_from_pkl

from sb3_edsac import DSAC
from sb3_edsac.harness.registry import ALGORITHMS
from sb3_edsac.harness.zoo.resume import checkpoint_steps, replay_buffer_path

RESULTS = Path(__file__).resolve().parent / "results"


def buffer_of(checkpoint: Path) -> Path:
    """The replay buffer SB3's ``CheckpointCallback`` saves beside ``rl_model_<k>_steps.zip``.

    :raises ValueError: when the file name is not a checkpoint's
    """
    steps = checkpoint_steps(checkpoint)
    if steps is None:
        raise ValueError(f"{checkpoint}: expected a checkpoint named rl_model_<steps>_steps.zip (its buffer lies beside it)")
    return replay_buffer_path(checkpoint.parent, steps)


def add_checkpoint_arguments(parser: argparse.ArgumentParser) -> None:
    """``--policy NAME=PATH`` (repeatable, a checkpoint with its buffer beside it) and ``--algo`` (a DSAC key)."""
    parser.add_argument("--policy", action="append", required=True, help="NAME=PATH of an rl_model_<k>_steps.zip")
    parser.add_argument("--algo", default="edsac", choices=[k for k, v in ALGORITHMS.items() if issubclass(v, DSAC)])


def load_checkpoints(specs: list[str], algo: str) -> Iterator[tuple[str, DSAC, ReplayBuffer]]:
    """Each ``NAME=PATH`` checkpoint loaded on the CPU with the replay buffer saved beside it, one at a time (a buffer
    of a long run holds hundreds of MB).

    :param specs: the ``--policy`` values
    :param algo: the ``--algo`` key (a DSAC subclass)
    :raises SystemExit: naming a spec without ``=`` or a checkpoint whose buffer is empty
    """
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep:
            raise SystemExit(f"--policy {spec!r}: expected NAME=PATH")
        checkpoint = Path(path)
        model = cast(DSAC, ALGORITHMS[algo].load(checkpoint, device="cpu"))  # --algo offers DSAC subclasses only
        buffer = load_from_pkl(buffer_of(checkpoint))
        if buffer.size() == 0:
            raise SystemExit(f"{buffer_of(checkpoint)}: the replay buffer is empty, no states to read the model at")
        yield name, model, buffer


def machine() -> dict[str, Any]:
    """A short description of the machine the numbers come from."""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor()
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
        ).stdout.strip()
    except OSError:
        commit = ""
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "torch_threads": th.get_num_threads(),
        "python": platform.python_version(),
        "torch": th.__version__,
        "commit": commit,
    }


def write_json(name: str, payload: dict[str, Any]) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    path.write_text(json.dumps(payload, indent=2))
    return path


def fill_buffer(
    model: BaseAlgorithm, n: int, sample_action: Callable[[np.random.Generator], np.ndarray], seed: int = 0
) -> None:
    """Add ``n`` transitions from the model's env under ``sample_action`` to its replay buffer (no training)."""
    rng = np.random.default_rng(seed)
    env = model.get_env()
    obs = env.reset()
    for _ in range(n):
        action = sample_action(rng)
        next_obs, reward, done, infos = env.step(model.policy.unscale_action(action))
        model.replay_buffer.add(obs, next_obs, action, reward, done, infos)  # type: ignore[union-attr]
        obs = next_obs


def time_updates(models: dict[str, BaseAlgorithm], steps: int, rounds: int, batch_size: int) -> dict[str, list[float]]:
    """Gradient updates per second of each model's ``train``, in interleaved rounds (A, B, C, A, B, C, ...).

    Interleaving spreads background load over every model alike; callers report the median round.
    """
    for model in models.values():
        model.set_logger(configure(None, [""]))
        model.train(gradient_steps=10, batch_size=batch_size)  # warm-up: allocations, first-call overhead
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(rounds):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.train(gradient_steps=steps, batch_size=batch_size)
            rates[name].append(steps / (time.perf_counter() - t0))
    return rates


def report_rates(name: str, command: str, rates: dict[str, list[float]], reference: str) -> None:
    """Write ``results/<name>.json`` and print a Markdown table of median rates and ratios to ``reference``."""
    med = {n: statistics.median(r) for n, r in rates.items()}
    path = write_json(
        f"{name}.json",
        {
            "command": command,
            "machine": machine(),
            "updates_per_s_median": med,
            "updates_per_s_rounds": rates,
            f"ratio_to_{reference}": {n: med[n] / med[reference] for n in med},
        },
    )
    print(f"| model | updates/s (median) | ratio to {reference} |\n|---|---|---|")
    for n, v in med.items():
        print(f"| {n} | {v:.1f} | {v / med[reference]:.2f}x |")
    print(f"written {path}")


def timing_parser(description: str | None, steps: int) -> argparse.ArgumentParser:
    """Command-line options shared by the update-speed benchmarks (steps per round, rounds, batch, torch threads)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=steps, help="gradient steps per timed round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--threads", type=int, default=1)
    return parser
