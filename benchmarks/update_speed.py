"""Gradient updates per second of DSAC v1, DSAC-T, SB3 SAC and sb3-contrib TQC with identical networks and batch.

Every algorithm gets the same MLP (``--net`` hidden units, ReLU), the same batch size and a replay buffer filled with
the same random Pendulum-v1 transitions; ``model.train`` is timed directly (no environment steps). Rounds are
interleaved (A, B, C, D, A, B, ...) so background load hits every algorithm alike; the median round is reported, as a
ratio to SAC measured in the same run.

    python benchmarks/update_speed.py --steps 300 --rounds 5
"""

from __future__ import annotations

import sys

import numpy as np
import torch as th
from _common import fill_buffer, report_rates, time_updates, timing_parser
from sb3_contrib import TQC
from stable_baselines3 import SAC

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


def main() -> None:
    parser = timing_parser(__doc__, steps=300)
    parser.add_argument("--net", type=int, nargs="+", default=[256, 256])
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    names = ["SAC", "DSAC-v1", "DSAC-T", "TQC"]
    models = {name: build(name, args.net, args.batch_size, seed=0) for name in names}
    for model in models.values():
        fill_buffer(model, 2000, lambda rng: rng.uniform(-1, 1, (1, 1)).astype(np.float32))
    rates = time_updates(models, args.steps, args.rounds, args.batch_size)
    command = "python " + " ".join(sys.argv)
    report_rates("update_speed", command, rates, "SAC")


if __name__ == "__main__":
    main()
