"""The critic's mean and std at a checkpoint, in the replay buffer at large and k steps before the failures it holds.

What ``risk_coef`` can do depends on how much the learned std ``sigma(s, a)`` says about danger: if sigma is larger in
the states that lead to a failure than elsewhere, a policy that climbs ``mu - k sigma`` keeps away from them. This
script reads the replay buffer saved beside a checkpoint (``rl_model_<k>_steps.zip`` ->
``rl_model_replay_buffer_<k>_steps.pkl``, written by ``sb3-edsac train --save-freq``), finds its failures (terminal
transitions that are not time limits: ``dones`` and not ``timeouts``; the driving task ends an episode early only on
a failure) and evaluates the checkpoint's online critic at the stored state and action ``(s_t, a_t)`` of

- ``--states`` transitions drawn uniformly from the buffer (``np.random.default_rng(--seed)``),
- the transitions ``k`` policy steps before each failure, for each ``k`` of ``--before`` (only where those ``k``
  steps lie in the failure's own episode),

and reports the quantiles (10 / 50 / 90 %) of ``min_i mu_i`` and of ``sigma`` of the critic with the smaller mean,
both in the scaled reward units the critic learns (``reward_scale`` times the env's rewards).

    python benchmarks/critic_std.py --policy "seed 6, 400k=benchmarks/results/RUN/rl_model_400000_steps.zip" \\
        --out studies/paper_reproduction/behaviour/critic_std.md
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from _common import add_checkpoint_arguments, load_checkpoints
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer

from sb3_edsac import DSAC

QUANTILES = (0.1, 0.5, 0.9)


def failure_positions(buffer: ReplayBuffer) -> np.ndarray:
    """Buffer positions (env 0) of the stored failures: terminal transitions that are not time limits."""
    n = buffer.size()
    terminal = buffer.dones[:n, 0] > 0
    if buffer.handle_timeout_termination:
        terminal &= buffer.timeouts[:n, 0] == 0
    return np.flatnonzero(terminal)


def before(buffer: ReplayBuffer, failures: np.ndarray, k: int) -> np.ndarray:
    """Positions ``k`` steps before each failure whose ``k`` steps run inside the failure's episode.

    A position counts only if none of the ``k`` transitions before the failure ends an episode and, once the
    buffer has wrapped, none of them is the write position (where the oldest and the newest transitions meet).
    """
    size = buffer.buffer_size
    if k == 0:
        return failures
    steps = (failures[:, None] - np.arange(1, k + 1)[None, :]) % size  # (failures, k): the k positions before each
    inside = ~np.any(buffer.dones[steps, 0] > 0, axis=1)
    if buffer.full:
        inside &= ~np.any(steps == (buffer.pos - 1) % size, axis=1)
    else:
        inside &= failures - k >= 0
    return steps[inside, -1]


def _observations(buffer: ReplayBuffer, positions: np.ndarray) -> dict[str, th.Tensor] | th.Tensor:
    if isinstance(buffer, DictReplayBuffer):
        return {key: th.as_tensor(value[positions, 0]) for key, value in buffer.observations.items()}
    return th.as_tensor(buffer.observations[positions, 0])


def critic_at(model: DSAC, buffer: ReplayBuffer, positions: np.ndarray) -> dict[str, Any]:
    """Quantiles of ``min_i mu_i`` and of the std of that critic at the stored ``(s_t, a_t)`` of ``positions``.

    :param model: a DSAC / E-DSAC model
    :param buffer: its replay buffer (env 0 is read)
    :param positions: buffer positions
    """
    if len(positions) == 0:
        return {"n": 0, "mu": [float("nan")] * len(QUANTILES), "sigma": [float("nan")] * len(QUANTILES)}
    observations = _observations(buffer, positions)
    actions = th.as_tensor(buffer.actions[positions, 0])
    with th.no_grad():
        mu, sigma = model.critic.from_features(model.critic.features(observations), actions)
    j = mu.argmin(dim=1, keepdim=True)
    mu_min, sigma_j = mu.gather(1, j).squeeze(1).numpy(), sigma.gather(1, j).squeeze(1).numpy()
    return {
        "n": len(positions),
        "mu": np.quantile(mu_min, QUANTILES).tolist(),
        "sigma": np.quantile(sigma_j, QUANTILES).tolist(),
    }


def measure(model: DSAC, buffer: ReplayBuffer, states: int, before_steps: list[int], seed: int) -> dict[str, dict[str, Any]]:
    """The critic at random buffer states and ``k`` steps before the failures, one entry per row of the table."""
    n = buffer.size()
    rng = np.random.default_rng(seed)
    rows = {"random transitions": critic_at(model, buffer, rng.choice(n, size=min(states, n), replace=False))}
    failures = failure_positions(buffer)
    for k in before_steps:
        rows[f"{k} steps before a failure"] = critic_at(model, buffer, before(buffer, failures, k))
    return rows


def markdown(tables: dict[str, dict[str, dict[str, Any]]]) -> str:
    """One block of rows per checkpoint: transitions, mu and sigma quantiles."""
    q = " / ".join(f"{int(100 * v)}" for v in QUANTILES)
    lines = [
        f"| checkpoint | transitions | n | min mu ({q} %) | sigma ({q} %) |",
        "|---|---|---|---|---|",
    ]
    for name, rows in tables.items():
        for label, row in rows.items():
            mu = " / ".join(f"{v:.1f}" for v in row["mu"])
            sigma = " / ".join(f"{v:.2f}" for v in row["sigma"])
            lines.append(f"| {name} | {label} | {row['n']} | {mu} | {sigma} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_checkpoint_arguments(parser)
    parser.add_argument("--states", type=int, default=4000, help="random buffer transitions to read the critic at")
    parser.add_argument("--before", type=int, nargs="+", default=[0, 5, 10, 20, 40], help="policy steps before a failure")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random transitions")
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    if any(k < 0 for k in args.before):
        raise SystemExit(f"--before {args.before}: steps before a failure must be >= 0")
    tables = {}
    for name, model, buffer in load_checkpoints(args.policy, args.algo):
        tables[name] = measure(model, buffer, args.states, args.before, args.seed)
    text = markdown(tables)
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
