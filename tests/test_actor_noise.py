"""``benchmarks/actor_noise.py``: the actor's pre-squash std, alpha and target entropy at a checkpoint.

An actor with a known constant std (zero weights, log-std biases set) pins the per-dimension medians and their order;
one tiny training with SB3's checkpoint callback
runs the script end to end on the files it writes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from helpers import ConstantRewardBandit, benchmark_script
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.save_util import load_from_pkl

from sb3_edsac import DSAC


def _script() -> Any:
    return benchmark_script("actor_noise")


def _constant_std_model(stds: tuple[float, float], **kwargs: Any) -> DSAC:
    model = DSAC("MlpPolicy", ConstantRewardBandit(), variant="t", policy_kwargs=dict(net_arch=[4]), seed=0, **kwargs)
    with th.no_grad():
        model.actor.log_std.weight.zero_()
        model.actor.log_std.bias.copy_(th.log(th.tensor(stds)))
    return model


def test_the_medians_are_the_actors_std_per_dimension_with_alpha_and_the_scheduled_target():
    model = _constant_std_model(
        (0.3, 0.7), ent_coef="auto_0.2", target_entropy=-1.0, target_entropy_final=-3.0, target_entropy_decay=(0, 100)
    )
    model.num_timesteps = 50
    out = _script().actor_noise(model, th.rand(16, 3) * 2 - 1)
    assert out["std_median"] == pytest.approx([0.3, 0.7], rel=1e-5)
    assert out["alpha"] == pytest.approx(0.2)
    assert out["target_entropy"] == pytest.approx(-2.0)
    assert out["num_timesteps"] == 50


def test_a_fixed_alpha_is_reported_as_it_is():
    assert _script().actor_noise(_constant_std_model((0.5, 0.5), ent_coef=0.05), th.zeros(4, 3))["alpha"] == 0.05


def test_the_buffer_is_found_beside_the_checkpoint_and_other_names_are_refused():
    buffer_of = benchmark_script("_common").buffer_of  # shared by the scripts that read a checkpoint's buffer
    assert buffer_of(Path("run/rl_model_25000_steps.zip")) == Path("run/rl_model_replay_buffer_25000_steps.pkl")
    with pytest.raises(ValueError, match=r"best_model\.zip"):
        buffer_of(Path("run/best_model.zip"))


def test_the_script_reads_a_trainings_checkpoint_and_buffer(tmp_path, capsys):
    model = DSAC("MlpPolicy", ConstantRewardBandit(), learning_starts=10, batch_size=8, policy_kwargs=dict(net_arch=[8]))
    model.learn(40, callback=CheckpointCallback(40, str(tmp_path), save_replay_buffer=True))
    checkpoint = tmp_path / "rl_model_40_steps.zip"
    stored = load_from_pkl(benchmark_script("_common").buffer_of(checkpoint))
    saved = DSAC.load(checkpoint)  # the model as the callback saved it (the run trained once more after it)
    out_file = tmp_path / "noise.md"
    _script().main(["--policy", f"forty={checkpoint}", "--algo", "dsac", "--states", "64", "--out", str(out_file)])
    np.random.seed(0)  # the script's default --seed before its draw (SB3's buffers sample with np.random)
    expected = _script().actor_noise(saved, stored.sample(64).observations)
    row = next(line for line in out_file.read_text().splitlines() if line.startswith("| forty |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "40"
    assert [float(c) for c in cells[2:4]] == pytest.approx(expected["std_median"], abs=5e-4)
    assert float(cells[4]) == pytest.approx(math.exp(saved.log_ent_coef.item()), abs=5e-5)
    assert row in capsys.readouterr().out
