"""Gradient updates per second: E-DSAC (ESC over N_max = 20 rows) vs DSAC + FixedPermutationExtractor (k = 6) vs DSAC
with a plain MLP on the same flattened input, same batch, same 5 x 128 GELU nets, measured in one run; E-DSAC (M = 6)
(ESC over the 6 nearest rows) for reference.

The observation is the paper's shape (20 x 6 rows, mask, 20-d ego) from ``sb3_edsac.toy_envs.SetToyEnv`` with 4 to 20
real rows per observation (mean 12; ``edsac/Highway-v0`` at its default density observes 11 on average); the replay
buffer is filled with the same random transitions for every model and ``model.train`` is timed directly, in
interleaved rounds (median reported, ratios to DSAC-FP).

    python benchmarks/encoder_speed.py --steps 200 --rounds 5
"""

from __future__ import annotations

import sys

import numpy as np
import torch as th
from _common import fill_buffer, report_rates, time_updates, timing_parser
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import CombinedExtractor

from sb3_edsac import DSAC, EDSAC, FixedPermutationExtractor
from sb3_edsac.toy_envs import SetToyEnv

NET = [128] * 5


def build(name: str, batch_size: int):
    env = make_vec_env(SetToyEnv, n_envs=1, seed=0, env_kwargs=dict(n_max=20, d1=6, d2=20, min_vehicles=4))
    common = dict(batch_size=batch_size, learning_starts=0, seed=0, variant="v1")
    if name == "E-DSAC":
        return EDSAC("MultiInputPolicy", env, **common)
    if name == "E-DSAC (M=6)":
        return EDSAC("MultiInputPolicy", env, policy_kwargs=dict(features_extractor_kwargs=dict(nearest_k=6)), **common)
    kwargs = dict(net_arch=NET, activation_fn=th.nn.GELU, share_features_extractor=True)
    if name == "DSAC-FP":
        kwargs["features_extractor_class"] = FixedPermutationExtractor
    elif name == "DSAC-MLP":
        kwargs["features_extractor_class"] = CombinedExtractor
    return DSAC("MultiInputPolicy", env, policy_kwargs=kwargs, **common)


def main() -> None:
    parser = timing_parser(__doc__, steps=200)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    names = ["DSAC-FP", "E-DSAC", "E-DSAC (M=6)", "DSAC-MLP"]
    models = {name: build(name, args.batch_size) for name in names}
    for model in models.values():
        fill_buffer(model, 2000, lambda rng: rng.uniform(-1, 1, (1, 2)).astype(np.float32))
    rates = time_updates(models, args.steps, args.rounds, args.batch_size)
    command = "python " + " ".join(sys.argv)
    report_rates("encoder_speed", command, rates, "DSAC-FP")


if __name__ == "__main__":
    main()
