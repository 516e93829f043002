"""Stopping a training run without losing it: SIGTERM handled as Ctrl-C, and a resumable checkpoint where it stopped.

rl_zoo3 turns a ``KeyboardInterrupt`` (Ctrl-C) during ``model.learn`` into a normal end: it saves the final model and
returns. A ``SIGTERM`` (``kill``, a batch scheduler's preemption, a container or session being stopped) would instead
end the process at once, leaving the run record at ``running`` and every step after the last ``--save-freq``
checkpoint unsaved. :func:`sigterm_as_interrupt` makes a SIGTERM take the Ctrl-C path while the zoo trains, and
:func:`save_stop_checkpoint` then writes the model and its replay buffer under the checkpoint names of
:mod:`~sb3_edsac.harness.zoo.resume` at the step where training stopped, so ``--resume`` continues from there rather
than from the last periodic checkpoint. Both files are written under a temporary name and renamed, so a second
signal during the save never leaves a truncated checkpoint for ``--resume`` to pick.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_edsac.harness.zoo.resume import checkpoint_path, prune_replay_buffers, replay_buffer_path, write_atomically

__all__ = ["save_stop_checkpoint", "sigterm_as_interrupt"]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    """Signal handler: raise ``KeyboardInterrupt`` where the main thread is, as Ctrl-C does.

    :param signum: the signal number
    :param frame: the interrupted frame (unused)
    :raises KeyboardInterrupt: always
    """
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, a SIGTERM raises ``KeyboardInterrupt`` in the main thread (the previous handler is restored).

    Outside the main thread (a Ray worker thread, a test runner's thread) signals cannot be handled, and the block
    changes nothing.

    :return: a context manager
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def save_stop_checkpoint(model: BaseAlgorithm, run_dir: str | Path, keep_buffers: int | None = None) -> Path | None:
    """Save ``model`` (and its replay buffer, for an off-policy model) as the checkpoint of its current env step.

    :param model: the model whose training stopped before its budget
    :param run_dir: the run folder
    :param keep_buffers: then keep only this many of the newest replay buffers of the folder (``--keep-buffers``,
        :func:`~sb3_edsac.harness.zoo.resume.prune_replay_buffers`); ``None``: keep every buffer
    :return: the checkpoint zip (``rl_model_<N>_steps.zip``), or ``None`` when the model took no env step yet; files
        already there for that step (a periodic checkpoint at the same step) are kept
    """
    steps = int(model.num_timesteps)
    if steps <= 0:
        return None
    zip_path = checkpoint_path(run_dir, steps)
    buffer_path = replay_buffer_path(run_dir, steps)
    # The buffer first: ``--resume`` picks the newest zip, and a zip without its buffer would resume with an empty one.
    save_buffer = getattr(model, "save_replay_buffer", None)
    if save_buffer is not None and getattr(model, "replay_buffer", None) is not None and not buffer_path.exists():
        write_atomically(save_buffer, buffer_path)
    if not zip_path.exists():
        write_atomically(model.save, zip_path)
    if keep_buffers is not None:
        prune_replay_buffers(run_dir, keep_buffers)
    return zip_path
