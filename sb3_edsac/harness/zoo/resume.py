"""Resuming a run from its latest checkpoint: finding the checkpoint, and continuing the step counter.

Checkpoints are the zoo's ``rl_model_<N>_steps.zip`` with their replay buffer ``rl_model_replay_buffer_<N>_steps.pkl``
(written with ``save_replay_buffer`` by :mod:`sb3_edsac.harness.zoo.experiment`, under a temporary name that is renamed
once complete, :func:`write_atomically`, so a run killed while saving never leaves a truncated buffer under a checkpoint
name). A buffer holds the whole allocated
``buffer_size`` whatever its fill (260 MB at 100k transitions of ``edsac/Highway-v0``), so a long run with frequent
checkpoints may keep only its newest buffers (:func:`prune_replay_buffers`, ``sb3-edsac train --keep-buffers K``);
the model checkpoints are always kept.
"""

from __future__ import annotations

import contextlib
import os
import re
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import EvalCallback

__all__ = [
    "CHECKPOINT_NAME",
    "PARTIAL_SUFFIX",
    "ZOO_EVALUATIONS",
    "carry_zoo_evaluations",
    "check_keep",
    "checkpoint_path",
    "checkpoint_steps",
    "continue_counting",
    "latest_checkpoint",
    "prune_replay_buffers",
    "replay_buffer_path",
    "run_checkpoints",
    "write_atomically",
]

CHECKPOINT_NAME = re.compile(r"rl_model_(\d+)_steps\.zip")
"""SB3's ``CheckpointCallback`` model file name (the zoo's ``--save-freq``); the group is the env step count."""


REPLAY_BUFFER_NAME = re.compile(r"rl_model_replay_buffer_(\d+)_steps\.pkl")
"""The replay buffer saved with each checkpoint (``save_replay_buffer``); the group is the env step count."""


def checkpoint_path(run_dir: str | Path, steps: int) -> Path:
    """The model file of the checkpoint at ``steps`` env steps (it may not exist), named as SB3's ``CheckpointCallback``.

    :param run_dir: a zoo run folder
    :param steps: the checkpoint's env step count
    :return: ``run_dir/rl_model_<steps>_steps.zip``
    """
    return Path(run_dir) / f"rl_model_{steps}_steps.zip"


def replay_buffer_path(run_dir: str | Path, steps: int) -> Path:
    """The replay buffer file of the checkpoint at ``steps`` env steps (it may not exist).

    :param run_dir: a zoo run folder
    :param steps: the checkpoint's env step count
    :return: ``run_dir/rl_model_replay_buffer_<steps>_steps.pkl``
    """
    return Path(run_dir) / f"rl_model_replay_buffer_{steps}_steps.pkl"


PARTIAL_SUFFIX = ".partial"
"""Suffix of a checkpoint file being written (it matches none of the checkpoint names, so ``--resume`` ignores it)."""


def write_atomically(save: Callable[[Path], object], path: str | Path) -> Path:
    """Write a file under a temporary name and rename it into place once complete.

    A process killed during ``save`` (SIGKILL, the machine going down) leaves at most ``<path>.partial``, which no
    checkpoint name matches, never a truncated file that ``--resume`` would pick; an exception removes the partial file.

    :param save: writes the file to the path it is given (e.g. ``model.save_replay_buffer``)
    :param path: the final file name
    :return: ``path``
    """
    path = Path(path)
    partial = path.with_name(path.name + PARTIAL_SUFFIX)
    try:
        save(partial)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


ZOO_EVALUATIONS = "evaluations.npz"
"""The file of SB3's ``EvalCallback`` in a run folder (the zoo's ``--eval-freq`` evaluations)."""


def carry_zoo_evaluations(callback: EvalCallback, source: str | Path, up_to_steps: int) -> int:
    """Start a resumed run's ``EvalCallback`` with the resumed run's evaluations up to its checkpoint.

    The callback rewrites its whole ``evaluations.npz`` at each evaluation from its lists, so pre-filling them makes the
    new folder's file (written here at once as well) the continuous curve from step 0, as a run that was never
    stopped would have; the analysis (``sb3-edsac plot``, the grid's table) reads one folder per run. Evaluations
    after ``up_to_steps`` (of steps the checkpoint does not contain) stay behind. ``best_model.zip`` of the new folder
    is still the best since the resume.

    :param callback: the resumed run's evaluation callback (before training starts)
    :param source: the resumed run's folder
    :param up_to_steps: the resumed checkpoint's env steps
    :return: the number of evaluations carried (0 when the source has none, or a different number of episodes per
        evaluation, which the callback's file cannot hold in one array: then a warning says so)
    """
    path = Path(source) / ZOO_EVALUATIONS
    if not path.is_file():
        return 0
    with np.load(path) as data:
        keep = data["timesteps"] <= int(up_to_steps)
        timesteps, results, lengths = data["timesteps"][keep], data["results"][keep], data["ep_lengths"][keep]
        successes = data["successes"][keep] if "successes" in data.files else None
    if results.size and results.shape[1] != callback.n_eval_episodes:
        warnings.warn(
            f"{path}: {results.shape[1]} episodes per evaluation, this run evaluates {callback.n_eval_episodes}; "
            "its earlier evaluations are not carried into the new run folder",
            stacklevel=2,
        )
        return 0
    callback.evaluations_timesteps = [int(t) for t in timesteps]
    callback.evaluations_results = [list(map(float, row)) for row in results]
    callback.evaluations_length = [list(map(int, row)) for row in lengths]
    extra: dict[str, Any] = {}
    if successes is not None:
        callback.evaluations_successes = [list(map(bool, row)) for row in successes]
        extra["successes"] = callback.evaluations_successes
    if callback.log_path is not None and len(timesteps):
        Path(callback.log_path).parent.mkdir(parents=True, exist_ok=True)  # as the callback's own _init_callback does
        np.savez(
            callback.log_path,
            timesteps=callback.evaluations_timesteps,
            results=callback.evaluations_results,
            ep_lengths=callback.evaluations_length,
            **extra,
        )
    return len(timesteps)


def check_keep(keep: int) -> None:
    """Refuse a number of replay buffers to keep below 1 (the newest checkpoint must stay resumable).

    :param keep: how many of the newest buffers a run folder keeps
    :raises ValueError: naming the value
    """
    if keep < 1:
        raise ValueError(f"keep={keep!r}: at least the newest replay buffer must stay (keep >= 1)")


def prune_replay_buffers(run_dir: str | Path, keep: int) -> list[Path]:
    """Delete all but the ``keep`` newest checkpoint replay buffers of a run folder (by env steps, not file time).

    :param run_dir: a zoo run folder; only its own ``rl_model_replay_buffer_<N>_steps.pkl`` files are touched
    :param keep: how many of the newest buffers stay (at least 1, so the latest checkpoint stays resumable)
    :return: the deleted files, oldest first
    :raises ValueError: for ``keep`` below 1
    """
    check_keep(keep)
    found = sorted(
        (int(match.group(1)), path)
        for path in Path(run_dir).glob("rl_model_replay_buffer_*_steps.pkl")
        if (match := REPLAY_BUFFER_NAME.fullmatch(path.name)) is not None
    )
    old = [path for _, path in found[:-keep]]
    for path in old:
        path.unlink()
    return old


def checkpoint_steps(path: str | Path) -> int | None:
    """The env step count in a checkpoint's file name (``rl_model_<N>_steps.zip``), or ``None`` for another file.

    :param path: a file path
    :return: ``N`` or ``None``
    """
    match = CHECKPOINT_NAME.fullmatch(Path(path).name)
    return int(match.group(1)) if match is not None else None


def run_checkpoints(run_dir: str | Path) -> list[tuple[int, Path]]:
    """A run folder's checkpoints in env-step order (numeric: 100000 after 20000).

    :param run_dir: a zoo run folder
    :return: ``(N, rl_model_<N>_steps.zip)`` pairs
    """
    found = ((checkpoint_steps(p), p) for p in Path(run_dir).glob("rl_model_*_steps.zip"))
    return sorted((k, p) for k, p in found if k is not None)


def latest_checkpoint(run_dir: str | Path) -> tuple[Path, Path | None, int]:
    """The newest ``rl_model_<N>_steps.zip`` of a run folder that has its replay buffer, and that buffer.

    SB3's ``CheckpointCallback`` writes the model under its final name, then the buffer follows under a temporary name
    renamed once complete (:class:`~sb3_edsac.harness.zoo.experiment.CheckpointReplayBuffer`; older runs and SB3's own
    ``save_replay_buffer`` wrote it directly): a run killed during a save leaves a newest zip without its buffer (or a
    truncated zip). A checkpoint with its buffer was completely written, and resuming an off-policy run with an empty
    buffer would throw away what it collected, so the newest such checkpoint is chosen; only when no checkpoint has a
    buffer (e.g. they were deleted) is the newest zip returned alone.

    :param run_dir: a zoo run folder (``logs/<algo>/<env>_<N>``)
    :return: ``(model zip, replay buffer pkl or None, N)``
    :raises FileNotFoundError: when the folder has no checkpoint, naming the folder
    """
    run_dir = Path(run_dir)
    found = run_checkpoints(run_dir)
    if not found:
        raise FileNotFoundError(f"--resume {run_dir}: no rl_model_<N>_steps.zip checkpoint in that folder")
    for steps, path in reversed(found):
        buffer = replay_buffer_path(run_dir, steps)
        if buffer.is_file():
            return path, buffer, steps
    steps, path = found[-1]
    return path, None, steps


@contextlib.contextmanager
def continue_counting(cls: type[BaseAlgorithm]) -> Iterator[None]:
    """Make ``cls.learn`` keep ``num_timesteps`` (``reset_num_timesteps=False``) while the zoo trains a resumed model.

    Patched on the class, not the instance: the instance's ``__dict__`` is what ``save`` (and every checkpoint) pickles.

    :param cls: the model's class (restored on exit)
    :return: a context manager
    """
    had_own = "learn" in cls.__dict__
    original = cls.learn

    def learn(self: BaseAlgorithm, total_timesteps: int, **kwargs: Any) -> Any:
        """``cls.learn`` with ``reset_num_timesteps=False``.

        :param total_timesteps: the steps to train for
        :param kwargs: the other arguments of ``learn``
        :return: what ``cls.learn`` returns
        """
        kwargs["reset_num_timesteps"] = False
        return original(self, total_timesteps, **kwargs)

    cls.learn = learn  # type: ignore[method-assign, assignment]  # the zoo calls model.learn itself: patched for this run only
    try:
        yield
    finally:
        if had_own:
            cls.learn = original  # type: ignore[method-assign]  # restores the class's own method
        else:
            del cls.learn
