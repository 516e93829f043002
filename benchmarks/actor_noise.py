"""How much noise the stochastic actor of a checkpoint adds: its pre-squash standard deviation and alpha.

The learned alpha holds the actor's entropy at the target entropy, so the target sets how far the actions the policy
trains on (and the replay buffer holds) scatter around its deterministic mean. This script reads the states of the
replay buffer saved beside a checkpoint (``rl_model_<k>_steps.zip`` -> ``rl_model_replay_buffer_<k>_steps.pkl``,
written by ``sb3-edsac train --save-freq``), draws ``--states`` of them with the buffer's own ``sample`` (SB3 draws
with ``np.random``, seeded here by ``--seed``), and reports per action
dimension the median over those states of the actor's pre-squash standard deviation (in the scaled action units of
the tanh-squashed Gaussian: 0.1 on the steering dimension is about 0.1 x pi/9 rad of wheel increment per step near
the centre), the entropy coefficient alpha, and the target entropy the alpha loss used at the checkpoint's env step.

    python benchmarks/actor_noise.py --policy "seed 0, 100k=benchmarks/results/RUN/rl_model_100000_steps.zip" \\
        --out benchmarks/results/learning/actor_noise.md
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from _common import add_checkpoint_arguments, load_checkpoints

from sb3_edsac import DSAC


def actor_noise(model: DSAC, observations: dict[str, th.Tensor] | th.Tensor) -> dict[str, Any]:
    """Median pre-squash std per action dimension over ``observations``, alpha and the target entropy now.

    :param model: a DSAC / E-DSAC model (its actor's ``get_action_dist_params``)
    :param observations: a batch of observations in the model's format
    """
    with th.no_grad():
        _, log_std, _ = model.actor.get_action_dist_params(observations)
    alpha = float(model.log_ent_coef.detach().exp()) if model.log_ent_coef is not None else float(model.ent_coef)
    return {
        "std_median": np.median(log_std.exp().numpy(), axis=0).tolist(),
        "alpha": alpha,
        "target_entropy": model.current_target_entropy(),
        "num_timesteps": int(model.num_timesteps),
    }


def markdown(rows: dict[str, dict[str, Any]]) -> str:
    """One row per checkpoint: env steps, the median std per action dimension, alpha, the target entropy."""
    width = max(len(row["std_median"]) for row in rows.values())
    stds = " | ".join(f"std, action {i} (median)" for i in range(width))
    lines = [
        f"| checkpoint | env steps | {stds} | alpha | target entropy |",
        "|---|---|" + "---|" * width + "---|---|",
    ]
    for name, row in rows.items():
        stds = " | ".join(f"{v:.3f}" for v in row["std_median"])
        lines.append(f"| {name} | {row['num_timesteps']} | {stds} | {row['alpha']:.4f} | {row['target_entropy']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_checkpoint_arguments(parser)
    parser.add_argument("--states", type=int, default=2000, help="replay-buffer states to read the actor at")
    parser.add_argument("--seed", type=int, default=0, help="seed of np.random before each draw of states")
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    rows = {}
    for name, model, buffer in load_checkpoints(args.policy, args.algo):
        np.random.seed(args.seed)  # SB3's buffers sample with np.random: the same states for every checkpoint's draw
        rows[name] = actor_noise(model, buffer.sample(args.states).observations)
    text = markdown(rows)
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
