"""``ProgressLine``: the line's counts, rate and ETA, on a real (tiny) training run driven by a fake clock."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from stable_baselines3 import SAC

from sb3_edsac.callbacks import ProgressLine, train_progress_line


def test_train_progress_line_format() -> None:
    assert train_progress_line(1000, 5000, 250.0, [-10.0, -14.68]) == (
        "[train] 1000/5000 steps, last-2 mean return -12.34, 250.0 steps/s, ETA 16 s"
    )
    assert train_progress_line(0, 300, 0.0, [], label="edsac") == "[edsac] 0/300 steps, mean return n/a, 0.0 steps/s, ETA n/a"
    assert train_progress_line(320, 300, 2.0, [1.0]).endswith("ETA 0 s")  # past the total: nothing left
    assert train_progress_line(10, 20, float("nan")).endswith("nan steps/s, ETA n/a")


def test_progress_line_on_a_training_run(capsys: pytest.CaptureFixture) -> None:
    ticks = itertools.count()
    clock = lambda: 0.5 * next(ticks)  # noqa: E731  (start: 0 s; step k: 0.5 k s)
    lines: list[str] = []
    cb = ProgressLine(every_s=50.0, n_returns=2, sink=lines.append, clock=clock)
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=10_000, seed=0, policy_kwargs={"net_arch": [8]})
    model.learn(650, callback=cb)  # Pendulum episodes last 200 steps; no gradient step before learning_starts
    assert len(lines) == cb.lines == 7  # steps 100, 200, ..., 600 and the end of training at 650
    returns = [ep["r"] for ep in model.ep_info_buffer]
    assert len(returns) == 3
    assert lines[0] == "[train] 100/650 steps, mean return n/a, 2.0 steps/s, ETA 275 s"
    # SB3 adds an episode to ep_info_buffer after the step's callback: the episode ending at step 200 shows at 300
    assert lines[1] == "[train] 200/650 steps, mean return n/a, 2.0 steps/s, ETA 225 s"
    assert lines[2] == f"[train] 300/650 steps, last-1 mean return {returns[0]:.2f}, 2.0 steps/s, ETA 175 s"
    assert lines[5] == f"[train] 600/650 steps, last-2 mean return {np.mean(returns[:2]):.2f}, 2.0 steps/s, ETA 25 s"
    assert lines[6] == f"[train] 650/650 steps, last-2 mean return {np.mean(returns[1:]):.2f}, 2.0 steps/s, ETA 0 s"
    assert capsys.readouterr().err == ""  # a sink replaces the stderr print

    # a second learn() call without resetting counts the earlier steps in the total
    cb2 = ProgressLine(every_s=1e9, clock=clock)
    model.learn(100, callback=cb2, reset_num_timesteps=False)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("[train] 750/750 steps, last-3 mean return ")


def test_progress_line_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="every_s"):
        ProgressLine(every_s=0)
    with pytest.raises(ValueError, match="n_returns"):
        ProgressLine(n_returns=0)
