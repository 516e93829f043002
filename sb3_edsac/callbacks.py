"""Training callbacks: :class:`ProgressLine`, one human-readable progress line every ``every_s`` seconds.

Example::

    from sb3_edsac.callbacks import ProgressLine

    model.learn(200_000, callback=ProgressLine(every_s=30))
    # [train] 12000/200000 steps, last-10 mean return -31.52, 84.3 steps/s, ETA 2230 s
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable

from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["ProgressLine", "train_progress_line"]


def train_progress_line(
    steps: int, total: int, steps_per_s: float, returns: Iterable[float] = (), label: str = "train"
) -> str:
    """Format one training progress line (a pure function of its arguments).

    ``"[train] 1000/5000 steps, last-10 mean return -12.34, 250.0 steps/s, ETA 16 s"``; the return reads ``n/a``
    before the first episode ends, the ETA ``n/a`` while the rate is not positive.

    :param steps: env steps done (all envs together)
    :param total: env steps of the whole run
    :param steps_per_s: recent rate (env steps / s)
    :param returns: the recent training episode returns averaged in the line (env units; the caller picks how many)
    :param label: the tag in brackets
    :return: the line, without a newline
    """
    values = [float(r) for r in returns]
    ret = f"last-{len(values)} mean return {sum(values) / len(values):.2f}" if values else "mean return n/a"
    eta = f"{max(total - steps, 0) / steps_per_s:.0f} s" if steps_per_s > 0 and math.isfinite(steps_per_s) else "n/a"
    return f"[{label}] {steps}/{total} steps, {ret}, {steps_per_s:.1f} steps/s, ETA {eta}"


class ProgressLine(BaseCallback):
    """Print a progress line every ``every_s`` seconds of training, and a last one when training ends.

    Each line (see :func:`train_progress_line`) holds the env steps done out of the run's total (``learn``'s
    ``total_timesteps``, counting earlier steps when ``reset_num_timesteps=False``), the mean return of the last
    ``n_returns`` training episodes (``model.ep_info_buffer``: needs the env to be in a ``Monitor``, which SB3 adds
    for envs it wraps itself), the step rate since the previous line (env steps / s) and the ETA at that rate (s).

    :param every_s: seconds between lines (wall-clock time as read by ``clock``)
    :param n_returns: episodes averaged for the return
    :param sink: where lines go (default: printed to stderr and flushed)
    :param label: the tag in brackets at the start of each line
    :param clock: time source (s; default :func:`time.perf_counter`), read once at the start and once per step
    :param verbose: SB3 callback verbosity (unused by the line itself)
    """

    def __init__(
        self,
        every_s: float = 30.0,
        n_returns: int = 10,
        sink: Callable[[str], None] | None = None,
        label: str = "train",
        clock: Callable[[], float] = time.perf_counter,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if not every_s > 0:
            raise ValueError(f"every_s must be > 0, got {every_s}")
        if n_returns < 1:
            raise ValueError(f"n_returns must be >= 1, got {n_returns}")
        self.every_s = float(every_s)
        self.n_returns = int(n_returns)
        self.sink = sink or (lambda line: print(line, file=sys.stderr, flush=True))
        self.label = label
        self.clock = clock
        self.lines: int = 0  #: lines written so far
        self._total = 0
        self._last_t = self._now = 0.0
        self._last_steps = 0

    def _on_training_start(self) -> None:
        self._total = int(self.locals.get("total_timesteps", self.model._total_timesteps))
        self._last_t = self._now = self.clock()
        self._last_steps = self.num_timesteps

    def _emit(self) -> None:
        elapsed = self._now - self._last_t
        rate = (self.num_timesteps - self._last_steps) / elapsed if elapsed > 0 else math.nan
        buffer = self.model.ep_info_buffer or ()
        returns = [info["r"] for info in list(buffer)[-self.n_returns :]]
        self.sink(train_progress_line(self.num_timesteps, self._total, rate, returns, self.label))
        self.lines += 1
        self._last_t, self._last_steps = self._now, self.num_timesteps

    def _on_step(self) -> bool:
        self._now = self.clock()
        if self._now - self._last_t >= self.every_s:
            self._emit()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > self._last_steps:  # the steps since the last line, timed up to the last step
            self._emit()
