"""``benchmarks/critic_std.py``: the critic's mean and std in the replay buffer and k steps before its failures.

A hand-filled buffer with failures, a truncation and episode starts pins which transitions count as failures and which
positions lie k steps before one (inside the failure's episode only); a critic with twin heads of known outputs pins
that the std is read from the head with the smaller mean; one tiny training with SB3's checkpoint callback runs the
script end to end on the files it writes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from helpers import ConstantRewardBandit, benchmark_script
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.save_util import load_from_pkl

from sb3_edsac import DSAC


def _script() -> Any:
    return benchmark_script("critic_std")


def _buffer(ends: dict[int, str], n: int = 20, size: int = 32) -> ReplayBuffer:
    """``n`` transitions, observation = position; ``ends`` maps a position to "failure" or "truncated"."""
    obs_space = spaces.Box(-100.0, 100.0, (3,), np.float32)
    buffer = ReplayBuffer(size, obs_space, spaces.Box(-1.0, 1.0, (2,), np.float32), device="cpu")
    for t in range(n):
        end = ends.get(t)
        obs = np.full((1, 3), t, np.float32)
        buffer.add(obs, obs + 1, np.zeros((1, 2), np.float32), np.array([0.0]), np.array([end is not None]), [{}])
        if end == "truncated":  # what SB3's add stores for an episode cut by its step limit
            buffer.timeouts[(buffer.pos - 1) % size, 0] = 1.0
    return buffer


def test_failures_are_terminal_transitions_that_are_not_truncations():
    buffer = _buffer({4: "failure", 9: "truncated", 15: "failure"})
    assert _script().failure_positions(buffer).tolist() == [4, 15]


def test_steps_before_a_failure_stay_inside_its_episode():
    # episodes: 0-4 (failure), 5-9 (truncated), 10-15 (failure), 16-19 (running)
    script = _script()
    buffer = _buffer({4: "failure", 9: "truncated", 15: "failure"})
    failures = script.failure_positions(buffer)
    assert script.before(buffer, failures, 0).tolist() == [4, 15]
    assert script.before(buffer, failures, 3).tolist() == [1, 12]
    assert script.before(buffer, failures, 4).tolist() == [0, 11]
    assert script.before(buffer, failures, 5).tolist() == [10]  # 4 - 5 < 0: before the buffer's first transition
    assert script.before(buffer, failures, 6).tolist() == []  # 15 - 6 = 9 is the previous episode's last step


def test_a_wrapped_buffer_does_not_count_across_its_write_position():
    script = _script()
    # 40 transitions into a buffer of 32: positions 0-7 hold steps 32-39, the write position is 8.
    buffer = _buffer({34: "failure", 20: "truncated"}, n=40, size=32)
    failures = script.failure_positions(buffer)
    assert failures.tolist() == [2]
    assert script.before(buffer, failures, 2).tolist() == [0]
    assert script.before(buffer, failures, 5).tolist() == [29]  # step 29 lies at position 29, in the same episode
    buffer = _buffer({10: "failure"}, n=40, size=32)  # step 10 is 2 steps after the oldest kept (8, beside 39)
    failures = script.failure_positions(buffer)
    assert script.before(buffer, failures, 2).tolist() == [8]
    assert script.before(buffer, failures, 3).tolist() == []


def _twin_model() -> DSAC:
    """DSAC-T with affine twin heads: mu_0 = 1, mu_1 = 3 + s_0 (so head 0 is smaller where s_0 > -2)."""
    model = DSAC("MlpPolicy", ConstantRewardBandit(), variant="t", policy_kwargs=dict(net_arch=[]), seed=0)
    with th.no_grad():
        for i, q in enumerate(model.critic.q_networks):
            layer = q[0]
            layer.weight.zero_()
            layer.bias.copy_(th.tensor([1.0 if i == 0 else 3.0, 0.0 if i == 0 else 2.0]))
            if i == 1:
                layer.weight[0, 0] = 1.0
    return model


def test_the_std_is_the_one_of_the_critic_with_the_smaller_mean():
    model = _twin_model()
    buffer = _buffer({}, n=6)
    buffer.observations[:6, 0, 0] = np.array([-5.0, -4.0, -3.0, 0.0, 1.0, 2.0])  # mu_1 = -2, -1, 0, 3, 4, 5
    out = _script().critic_at(model, buffer, np.arange(6))
    softplus = th.nn.functional.softplus
    sigma_0, sigma_1 = softplus(th.tensor(0.0)).item() + 1e-6, softplus(th.tensor(2.0)).item() + 1e-6
    mins = np.array([-2.0, -1.0, 0.0, 1.0, 1.0, 1.0])
    sigmas = np.array([sigma_1, sigma_1, sigma_1, sigma_0, sigma_0, sigma_0])
    assert out["n"] == 6
    assert out["mu"] == pytest.approx(np.quantile(mins, _script().QUANTILES).tolist(), abs=1e-5)
    assert out["sigma"] == pytest.approx(np.quantile(sigmas, _script().QUANTILES).tolist(), abs=1e-5)


def test_no_positions_give_an_empty_row():
    out = _script().critic_at(_twin_model(), _buffer({}), np.array([], dtype=int))
    assert out["n"] == 0 and all(np.isnan(out["sigma"]))


def test_the_script_reads_a_trainings_checkpoint_and_buffer(tmp_path, capsys):
    model = DSAC("MlpPolicy", ConstantRewardBandit(), learning_starts=10, batch_size=8, policy_kwargs=dict(net_arch=[8]))
    model.learn(40, callback=CheckpointCallback(40, str(tmp_path), save_replay_buffer=True))
    checkpoint = tmp_path / "rl_model_40_steps.zip"
    script = _script()
    stored = load_from_pkl(benchmark_script("_common").buffer_of(checkpoint))
    saved = DSAC.load(checkpoint)
    out_file = tmp_path / "critic.md"
    args = ["--policy", f"forty={checkpoint}", "--algo", "dsac", "--states", "16", "--before", "0"]
    script.main([*args, "--out", str(out_file)])
    # every bandit step is a terminal failure (it terminates without a truncation): k = 0 reads every stored one
    n = stored.size()
    expected = script.critic_at(saved, stored, np.arange(n))
    row = next(line for line in out_file.read_text().splitlines() if "0 steps before a failure" in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == "forty" and cells[2] == str(n) and n > 30
    assert [float(v) for v in cells[4].split(" / ")] == pytest.approx(expected["sigma"], abs=5e-3)
    assert row in capsys.readouterr().out
