"""Fixed-seed evaluation of driving policies: the learning benchmark's and the model card's yardstick.

``evaluate_fixed_seeds(policy, seeds)`` runs one deterministic episode of at most ``EPISODE_STEPS`` (500, the paper's
training/evaluation episode) per seed on ``edsac/Highway-v0`` and returns per-episode return (paper units), failure,
mean speed (km/h) and length. :class:`FixedSeedEvalCallback` does it every ``every`` env steps during ``learn``, appends
one JSON line per evaluation (with the critic's ``train/`` traces), saves the model and prints a progress line.

The seeds, the env and the episode length are fixed, so every number is reproducible from the command that made it;
the reference driver (``policy="idm"``) is evaluated on the same seeds.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, cast

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_edsac.harness.driver_options import IDMDriverSpec

__all__ = [
    "EPISODE_STEPS",
    "EVALUATIONS_FILE",
    "EVAL_SEEDS",
    "RUN_CONFIG_FILE",
    "FixedSeedEvalCallback",
    "carry_evaluations",
    "competence",
    "evaluate_fixed_seeds",
    "read_evaluations",
]

ENV_ID = "edsac/Highway-v0"
EVAL_SEEDS: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
"""Reset seeds of the fixed evaluation episodes."""
EPISODE_STEPS = 500
"""Steps of an evaluation episode (0.1 s each: the paper's 500-step episodes)."""
EVALUATIONS_FILE = "evaluations.jsonl"
"""One JSON line per evaluation (env steps, wall time, per-episode returns, failures, speeds, lengths, ``train/`` traces)."""
RUN_CONFIG_FILE = "config.json"
"""The settings and command of a fixed-seed run folder (written by ``benchmarks/learning.py run``)."""


def read_evaluations(folder: str | Path) -> list[dict[str, Any]]:
    """The evaluation records of a run folder, in order (none when it has no :data:`EVALUATIONS_FILE`).

    :param folder: a folder :class:`FixedSeedEvalCallback` wrote into
    :return: one dict per evaluation
    """
    log = Path(folder) / EVALUATIONS_FILE
    return [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []


def carry_evaluations(source: str | Path, target: str | Path, up_to_steps: int) -> int:
    """Copy a run folder's evaluation records up to an env step into a new run folder that continues it.

    For a resumed run (``sb3-edsac train --resume``): the new folder's curve then starts at 0 like the run it
    continues, and :class:`FixedSeedEvalCallback` keeps counting wall time from the last carried record. Records after
    ``up_to_steps`` (evaluations of steps the resumed checkpoint does not contain) are left behind.

    :param source: the resumed run's folder
    :param target: the new run's folder (must not have evaluation records yet)
    :param up_to_steps: the resumed checkpoint's env steps
    :return: the number of records carried
    :raises FileExistsError: when ``target`` already has records (they would interleave)
    """
    records = [r for r in read_evaluations(source) if int(r["steps"]) <= int(up_to_steps)]
    log = Path(target) / EVALUATIONS_FILE
    if log.exists() and log.read_text().strip():
        raise FileExistsError(f"{log}: already has evaluation records; not carrying those of {source}")
    if records:
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text("".join(json.dumps(r) + "\n" for r in records))
    return len(records)


def evaluate_fixed_seeds(
    policy: Any, seeds: tuple[int, ...] = EVAL_SEEDS, env_id: str = ENV_ID, steps: int = EPISODE_STEPS
) -> dict[str, list]:
    """One deterministic episode per seed.

    :param policy: an SB3 model (anything with ``predict``), ``"idm"`` for the IDM + MOBIL reference driver, or an
        :class:`~sb3_edsac.harness.driver_options.IDMDriverSpec` for that driver with other settings
    :param seeds: env reset seeds
    :param env_id: the env
    :param steps: episode length cap (steps of 0.1 s)
    :return: lists ``returns`` (paper units), ``failures`` (``None`` or the failure name), ``speed_kmh``, ``lengths``
    """
    if isinstance(policy, str) and policy == "idm":
        policy = IDMDriverSpec()  # the env's settings
    env = gym.make(env_id, config={"max_episode_steps": int(steps)})
    out: dict[str, list] = {"returns": [], "failures": [], "speed_kmh": [], "lengths": []}
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            actor = policy.build(env) if isinstance(policy, IDMDriverSpec) else policy
            ret, speeds, failure, n = 0.0, [], None, 0
            while n < steps:
                action, _ = actor.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, info = env.step(action)
                n += 1
                ret += float(reward)
                speeds.append(info["speed"])
                if terminated or truncated:
                    failure = info["failure"]
                    break
            out["returns"].append(ret)
            out["failures"].append(failure)
            out["speed_kmh"].append(3.6 * float(np.mean(speeds)))
            out["lengths"].append(n)
    finally:
        env.close()
    return out


def competence(records: list[dict[str, Any]], reference_return: float) -> dict[str, Any] | None:
    """The first evaluation record with no failure and a mean return >= ``reference_return`` (or ``None``).

    :param records: evaluation records in order (``returns`` and ``failures`` lists each)
    :param reference_return: the reference driver's mean return on the same seeds
    """
    for rec in records:
        if all(f is None for f in rec["failures"]) and float(np.mean(rec["returns"])) >= reference_return:
            return rec
    return None


class FixedSeedEvalCallback(BaseCallback):
    """Evaluate every ``every`` env steps on fixed seeds, save the model, log one JSON line, print a progress line.

    :param out: folder of ``evaluations.jsonl`` and ``model.zip``
    :param every: evaluation period (env steps): the policy is evaluated after the training round that follows the
        first env step count at or past each multiple of ``every`` (with several envs or ``train_freq`` > 1 the record's
        ``steps`` is that rollout's end)
    :param total: the run's total env steps (for the ETA)
    :param seeds: evaluation seeds
    :param buffer_every: also save ``replay_buffer.pkl`` every this many env steps (0 = never; for resuming)
    :param label: prefix of the progress lines
    :param verbose: print the progress lines
    :param env_id: the env the episodes run on (the training env's id for a run on another ``edsac/`` env)
    :param save_model: save ``model.zip`` with each evaluation (off where the caller checkpoints, as the zoo does)
    :raises ValueError: for ``every < 1``
    """

    def __init__(
        self,
        out: str | Path,
        every: int,
        total: int,
        seeds: tuple[int, ...] = EVAL_SEEDS,
        buffer_every: int = 0,
        label: str | None = None,
        verbose: int = 1,
        env_id: str = ENV_ID,
        save_model: bool = True,
    ) -> None:
        super().__init__(verbose=verbose)
        if int(every) < 1:
            raise ValueError(f"every={every!r}: the evaluation period must be >= 1 env step")
        self.out = Path(out)
        self.every, self.total, self.seeds, self.buffer_every = int(every), int(total), tuple(seeds), int(buffer_every)
        self.label = label or self.out.name
        self.env_id, self.save_model = env_id, bool(save_model)
        self.t0 = time.time()
        self.wall0 = 0.0
        self.start_steps = 0
        self._next_eval = self._next_buffer = 0
        self._pending = False

    def _on_training_start(self) -> None:
        self.t0 = time.time()
        self.start_steps = n = self.model.num_timesteps
        self._next_eval = (n // self.every + 1) * self.every
        self._next_buffer = (n // self.buffer_every + 1) * self.buffer_every if self.buffer_every else 0
        records = read_evaluations(self.out)
        if records:  # resumed: keep counting wall time from the last record
            self.wall0 = float(records[-1]["wall_s"])

    def _on_step(self) -> bool:
        # Thresholds, not n % every: with k envs num_timesteps moves by k per call and can step over a multiple.
        n = self.model.num_timesteps
        if n >= self._next_eval:
            self._pending = True  # evaluated once the training round after this rollout ran (_on_rollout_start)
            self._next_eval = (n // self.every + 1) * self.every
        if self.buffer_every and n >= self._next_buffer:
            # buffer_every > 0 is for off-policy models (those with a replay buffer); not checked at run time
            cast(OffPolicyAlgorithm, self.model).save_replay_buffer(self.out / "replay_buffer.pkl")
            self._next_buffer = (n // self.buffer_every + 1) * self.buffer_every
        return True

    def _record_pending(self) -> None:
        """Run the evaluation flagged by ``_on_step``, if any."""
        if self._pending:
            self._pending = False
            self.record(self.model.num_timesteps)

    def _on_rollout_start(self) -> None:
        # SB3 trains after each rollout: evaluating here scores the policy with every update of the steps so far,
        # so the last record is the final model's (a saved zip replays it exactly).
        self._record_pending()

    def _on_training_end(self) -> None:
        self._record_pending()  # the last rollout's evaluation (no rollout starts after it)

    def record(self, n: int) -> dict[str, Any]:
        """Evaluate now, append the record and (``save_model``) save the model (env steps ``n``)."""
        res = evaluate_fixed_seeds(self.model, self.seeds, env_id=self.env_id)
        logged = {k: float(v) for k, v in self.model.logger.name_to_value.items() if k.startswith("train/")}
        rec: dict[str, Any] = {
            "steps": int(n),
            "wall_s": self.wall0 + time.time() - self.t0,
            **res,
            "train": logged,
            "updates": int(getattr(self.model, "_n_updates", 0)),
        }
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / EVALUATIONS_FILE, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        if self.save_model:
            self.model.save(self.out / "model.zip")
        if self.verbose:
            done = (n - self.start_steps) / max(self.total - self.start_steps, 1)
            eta = (time.time() - self.t0) * (1.0 - done) / max(done, 1e-9)
            fails = sum(f is not None for f in res["failures"])
            print(
                f"[{self.label}] {n} steps  eval return {np.mean(res['returns']):9.0f}  "
                f"failures {fails}/{len(self.seeds)}  speed {np.mean(res['speed_kmh']):5.1f} km/h  "
                f"wall {rec['wall_s'] / 60:5.1f} min  ETA {eta / 60:5.1f} min",
                flush=True,
            )
        return rec
