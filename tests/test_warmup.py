"""Warm-up by a driver: a given policy acts for the first ``warmup_steps`` env steps, then the learner.

Through ``sb3-edsac train --warmup-driver idm``: tests/test_zoo.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from helpers import benchmark_script

from sb3_edsac import DSAC, EDSAC, ESAC, ETD3
from sb3_edsac.harness.evaluation.fixed_seed import evaluate_fixed_seeds
from sb3_edsac.harness.warmup_drivers import attach_warmup_driver
from sb3_edsac.toy_envs import SetToyEnv

SMALL_MLP = {"net_arch": [16, 16]}
SMALL_SET = {"net_arch": [16, 16], "features_extractor_kwargs": {"net_arch": (16,)}}


class ConstantPolicy:
    """Always the same action (env units), counting its calls."""

    def __init__(self, action: list[float]) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        self.calls = 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        self.calls += 1
        return self.action[None, :], state


class ActionLog(gym.Wrapper):
    """Records every action the env receives."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action: Any):
        self.actions.append(np.array(action, dtype=np.float32))
        return super().step(action)


def _pendulum() -> ActionLog:
    return ActionLog(gym.make("Pendulum-v1"))


def test_the_warmup_policy_acts_for_exactly_warmup_steps_and_its_actions_are_stored_scaled():
    """Pendulum's torque is in [-2, 2]: the env gets the driver's 1.5, the buffer SB3's scaled 0.75, for 30 steps."""
    env = _pendulum()
    model = DSAC("MlpPolicy", env, warmup_steps=30, learning_starts=40, policy_kwargs=SMALL_MLP, seed=0)
    model.warmup_policy = driver = ConstantPolicy([1.5])
    model.learn(50)
    executed = np.concatenate(env.actions)
    stored = model.replay_buffer.actions[:50, 0, 0]
    assert driver.calls == 30
    np.testing.assert_allclose(executed[:30], 1.5, rtol=1e-6)
    np.testing.assert_allclose(stored[:30], 0.75, rtol=1e-6)
    # steps 30-39: SB3's uniform warm-up (learning_starts 40), then the learner's samples: not the driver's action
    assert not np.any(np.isclose(stored[30:], 0.75))
    np.testing.assert_allclose(stored[30:], executed[30:] / 2.0, rtol=1e-5)


@pytest.mark.parametrize("cls", [EDSAC, ESAC, ETD3])
def test_set_algorithms_take_the_warmup_policy_and_clip_it_to_the_action_space(cls):
    env = ActionLog(SetToyEnv(n_max=4, d1=3, d2=2, max_steps=10))
    model = cls("MultiInputPolicy", env, warmup_steps=12, learning_starts=12, policy_kwargs=SMALL_SET, seed=0)
    model.warmup_policy = ConstantPolicy([3.0, -0.25])  # 3 is outside [-1, 1]: clipped like an action of the policy
    model.learn(20)
    np.testing.assert_allclose(np.stack(env.actions[:12]), np.tile([1.0, -0.25], (12, 1)), rtol=1e-6)
    np.testing.assert_allclose(model.replay_buffer.actions[:12, 0], np.tile([1.0, -0.25], (12, 1)), rtol=1e-6)
    assert not np.any(np.all(np.isclose(model.replay_buffer.actions[12:20, 0], [1.0, -0.25]), axis=1))


def test_warmup_steps_without_a_warmup_policy_is_a_clear_error():
    model = DSAC("MlpPolicy", "Pendulum-v1", warmup_steps=30, policy_kwargs=SMALL_MLP)
    with pytest.raises(ValueError, match=r"warmup_steps=30: 30 warm-up env steps are left but no warmup_policy"):
        model.learn(10)
    model.warmup_policy = object()
    with pytest.raises(TypeError, match="warmup_policy has no predict"):
        model.learn(10)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "20000"])
def test_warmup_steps_must_be_a_non_negative_integer(bad):
    with pytest.raises(ValueError, match="warmup_steps must be an integer >= 0"):
        DSAC("MlpPolicy", "Pendulum-v1", warmup_steps=bad)
    with pytest.raises(ValueError, match="warmup_steps must be an integer >= 0"):
        ESAC("MultiInputPolicy", SetToyEnv(n_max=4), warmup_steps=bad)


def test_warmup_steps_are_saved_the_driver_is_not_and_a_loaded_model_continues_past_the_warmup(tmp_path: Path):
    model = DSAC("MlpPolicy", "Pendulum-v1", warmup_steps=20, learning_starts=20, policy_kwargs=SMALL_MLP, seed=0)
    model.warmup_policy = ConstantPolicy([0.5])
    model.learn(30)
    model.save(tmp_path / "m.zip")
    loaded = DSAC.load(tmp_path / "m.zip", env=gym.make("Pendulum-v1"))
    assert loaded.warmup_steps == 20 and loaded.warmup_policy is None and loaded.num_timesteps == 30
    loaded.learn(10, reset_num_timesteps=False)  # the warm-up is over: no driver needed
    assert loaded.num_timesteps == 40
    with pytest.raises(ValueError, match="warmup_steps=20"):
        loaded.learn(10)  # counting from 0 again: the warm-up would start again, and no driver is set


def test_attach_warmup_driver_names_what_is_wrong():
    model = EDSAC("MultiInputPolicy", SetToyEnv(n_max=4), policy_kwargs=SMALL_SET)
    with pytest.raises(ValueError, match="warmup driver 'sumo': expected one of"):
        attach_warmup_driver(model, "sumo")
    with pytest.raises(ValueError, match="warmup_steps is 0"):
        attach_warmup_driver(model, "idm")
    from stable_baselines3 import SAC

    with pytest.raises(ValueError, match="SAC has no warmup_steps"):
        attach_warmup_driver(SAC("MlpPolicy", "Pendulum-v1"), "idm")


def test_warmup_noise_is_gaussian_in_scaled_units_per_dimension_and_the_env_gets_the_noisy_action(tmp_path: Path):
    """std (0.2, 0) on the toy's [-1, 1] actions: dimension 0 scatters around the driver's 0.5, dimension 1 stays."""
    env = ActionLog(SetToyEnv(n_max=4, d1=3, d2=2, max_steps=50))
    model = EDSAC(
        "MultiInputPolicy",
        env,
        warmup_steps=400,
        warmup_noise_std=[0.2, 0.0],
        learning_starts=400,
        policy_kwargs=SMALL_SET,
        seed=0,
    )
    model.warmup_policy = ConstantPolicy([0.5, -0.25])
    model.learn(400)
    stored = model.replay_buffer.actions[:400, 0]
    np.testing.assert_allclose(np.stack(env.actions), stored, atol=1e-6)  # what was stored is what was driven
    np.testing.assert_allclose(stored[:, 1], -0.25, rtol=1e-6)
    assert 0.17 < np.std(stored[:, 0]) < 0.23 and abs(np.mean(stored[:, 0]) - 0.5) < 0.04
    model.save(tmp_path / "m.zip")
    np.testing.assert_array_equal(EDSAC.load(tmp_path / "m.zip").warmup_noise_std, [0.2, 0.0])


def test_warmup_noise_is_in_scaled_units_and_clipped_to_the_action_space():
    """Pendulum's [-2, 2]: the driver's 1.5 is 0.75 scaled; std 0.5 scaled sends P(N > 0.5) = 31 % of draws to the bound.

    (Noise of 0.5 in env units would reach the bound in P(N > 1) = 16 % of the steps.)"""
    env = _pendulum()
    model = DSAC(
        "MlpPolicy", env, warmup_steps=400, warmup_noise_std=0.5, learning_starts=400, policy_kwargs=SMALL_MLP, seed=0
    )
    model.warmup_policy = ConstantPolicy([1.5])
    model.learn(400)
    executed = np.concatenate(env.actions)
    stored = model.replay_buffer.actions[:400, 0, 0]
    np.testing.assert_allclose(executed, 2.0 * stored, atol=1e-5)
    assert stored.max() == 1.0 and stored.min() >= -1.0
    assert 0.24 < np.mean(stored == 1.0) < 0.38


@pytest.mark.parametrize("bad", [-0.1, float("nan"), True, "0.3", [], [0.1, -1.0]])
def test_warmup_noise_std_must_be_finite_and_non_negative(bad):
    with pytest.raises(ValueError, match="warmup_noise_std must be a finite number >= 0"):
        DSAC("MlpPolicy", "Pendulum-v1", warmup_noise_std=bad)
    with pytest.raises(ValueError, match="warmup_noise_std must be a finite number >= 0"):
        ETD3("MultiInputPolicy", SetToyEnv(n_max=4), warmup_noise_std=bad)


def test_warmup_noise_std_with_the_wrong_number_of_dimensions_is_a_clear_error():
    model = EDSAC(
        "MultiInputPolicy", SetToyEnv(n_max=4, d2=2), warmup_steps=5, warmup_noise_std=[0.1, 0.1, 0.1], policy_kwargs=SMALL_SET
    )
    model.warmup_policy = ConstantPolicy([0.0, 0.0])
    with pytest.raises(ValueError, match=r"warmup_noise_std=\[0.1, 0.1, 0.1\]: 3 values for an action space of 2 dimensions"):
        model.learn(5)


def test_the_noisy_driver_benchmark_is_the_driver_without_noise_and_another_one_with_it():
    """``benchmarks/noisy_driver.py`` maps the driver's actions to the scaled units and back: at std 0 its episode is the
    driver's evaluation (float32 rounding aside; a wrong scale would change the actions); with noise the episode differs."""
    bench = benchmark_script("noisy_driver")
    clean = bench.drive((0.0, 0.0), [1000], steps=40, noise_seed=0)
    reference = evaluate_fixed_seeds("idm", seeds=(1000,), steps=40)
    assert clean["returns"] == pytest.approx(reference["returns"], rel=1e-6) and clean["lengths"] == reference["lengths"]
    noisy = bench.drive((0.3, 0.0), [1000], steps=40, noise_seed=0)
    assert noisy["returns"][0] != pytest.approx(clean["returns"][0], rel=1e-3)
    assert noisy["offset_p99_m"] > clean["offset_p99_m"]
    assert "| 0.3, 0 |" in bench.table([noisy])


def _driven(executed: np.ndarray, action: float) -> np.ndarray:
    return np.isclose(executed, action, rtol=1e-6)


def test_handover_drives_each_episodes_first_steps_with_a_horizon_falling_to_zero_at_warmup_steps():
    """Pendulum's 200-step episodes, warm-up 600, hand-over 150: the episodes starting at env steps 0, 200 and 400 are
    driven for their first 150, 100 and 50 steps (150 * (600 - t0) // 600), the learner drives the rest and every step
    from 600 on. A counter not reset at the episode's end would leave episode 2 to the learner; a rising horizon or one
    read at every step instead of the episode's first would change the counts."""
    env = _pendulum()
    model = DSAC(
        "MlpPolicy", env, warmup_steps=600, warmup_handover=150, learning_starts=10_000, policy_kwargs=SMALL_MLP, seed=0
    )
    model.warmup_policy = driver = ConstantPolicy([1.5])
    model.learn(800)
    driven = _driven(np.concatenate(env.actions), 1.5)
    for start, horizon in ((0, 150), (200, 100), (400, 50), (600, 0)):
        assert driven[start : start + horizon].all(), start
        assert not driven[start + horizon : start + 200].any(), start
    assert driver.calls == 300
    stored = model.replay_buffer.actions[:800, 0, 0]
    np.testing.assert_allclose(stored, np.concatenate(env.actions) / 2.0, rtol=1e-5)  # both parts stored scaled


def test_a_handover_longer_than_the_episode_is_the_block_warmup_and_zero_is_the_default():
    """Hand-over 1000 on 200-step episodes: the driver drives whole episodes until its horizon falls below 200."""
    env = _pendulum()
    model = DSAC(
        "MlpPolicy", env, warmup_steps=400, warmup_handover=1000, learning_starts=10_000, policy_kwargs=SMALL_MLP, seed=0
    )
    model.warmup_policy = ConstantPolicy([1.5])
    model.learn(400)
    driven = _driven(np.concatenate(env.actions), 1.5)
    assert driven.all()  # episodes at 0 (h = 1000) and 200 (h = 500)
    assert DSAC("MlpPolicy", "Pendulum-v1").warmup_handover == 0


def test_handover_counters_continue_across_learn_calls_and_restart_with_a_loaded_models_new_episode(tmp_path: Path):
    """learn(300) then learn(300, reset_num_timesteps=False) drives the same steps as learn(600) (the episode goes on);
    a loaded model resets the env, so its first episode starts at its num_timesteps (warm-up 900: h = 150 * 300 // 900)."""
    env = _pendulum()
    model = DSAC(
        "MlpPolicy", env, warmup_steps=600, warmup_handover=150, learning_starts=10_000, policy_kwargs=SMALL_MLP, seed=0
    )
    model.warmup_policy = ConstantPolicy([1.5])
    model.learn(300)
    model.learn(300, reset_num_timesteps=False)
    driven = _driven(np.concatenate(env.actions), 1.5)
    assert driven.sum() == 300 and driven[200:300].all() and not driven[300:400].any()
    model.save(tmp_path / "m.zip")
    env2 = _pendulum()
    loaded = DSAC.load(tmp_path / "m.zip", env=env2)
    assert loaded.warmup_handover == 150 and loaded.num_timesteps == 600
    loaded.warmup_steps = 900  # a longer warm-up: its hand-over continues from the loaded step count
    loaded.warmup_policy = ConstantPolicy([1.5])
    loaded.learn(200, reset_num_timesteps=False)
    driven = _driven(np.concatenate(env2.actions), 1.5)
    horizon = 150 * (900 - 600) // 900
    assert driven[:horizon].all() and not driven[horizon:].any()


@pytest.mark.parametrize("bad", [-1, 2.5, True, "500"])
def test_warmup_handover_must_be_a_non_negative_integer(bad):
    with pytest.raises(ValueError, match="warmup_handover must be an integer >= 0"):
        DSAC("MlpPolicy", "Pendulum-v1", warmup_handover=bad)
    with pytest.raises(ValueError, match="warmup_handover must be an integer >= 0"):
        ETD3("MultiInputPolicy", SetToyEnv(n_max=4), warmup_handover=bad)


def _warmup_share() -> Any:
    return benchmark_script("warmup_share")


def test_warmup_share_tells_who_drove_and_who_failed_for_a_handover_and_a_block():
    """Episodes of 100 / 150 / 500 / 40 steps (full length 500) starting at 0 / 100 / 250 / 750, warm-up 300.

    Hand-over 150: horizons 150, 100, 25, 0: the driver drives 100 + 100 + 25 steps and fails the first episode (it
    drove all of it), the learner fails the second in the warm-up and the fourth after it, and drives 50 + 25 warm-up
    steps. Block: the driver drives the first 300 steps and so fails both short warm-up episodes."""
    share = _warmup_share().share
    lengths = np.array([100, 150, 500, 40])
    assert share(lengths, 300, 150, episode_steps=500) == {
        "driver_steps": 225,
        "learner_warmup_steps": 75,
        "driver_failures": 1,
        "learner_warmup_failures": 1,
        "learner_failures_after": 1,
    }
    assert share(lengths, 300, 150, episode_steps=500, until=750)["learner_failures_after"] == 0  # the 4th starts at 750
    # warmup_start 50, block to 100: the first episode (0-29) is SB3's random actions, the second (30-69) is handed to
    # the driver at 50 and fails under it, the third gets the driver's last 30 steps
    assert share(np.array([30, 40, 500]), 100, 0, episode_steps=500, warmup_start=50) == {
        "driver_steps": 50,
        "learner_warmup_steps": 50,
        "driver_failures": 1,
        "learner_warmup_failures": 1,
        "learner_failures_after": 0,
    }
    assert share(lengths, 300, 0, episode_steps=500) == {
        "driver_steps": 300,
        "learner_warmup_steps": 0,
        "driver_failures": 2,
        "learner_warmup_failures": 0,
        "learner_failures_after": 1,
    }


def test_warmup_share_counts_the_steps_the_training_let_the_driver_drive(tmp_path: Path):
    """The script's reading of a Monitor file agrees with the mixin: its driver steps are the driver's calls."""
    from stable_baselines3.common.monitor import Monitor

    env = ActionLog(Monitor(gym.make("Pendulum-v1"), str(tmp_path / "0")))
    model = DSAC(
        "MlpPolicy", env, warmup_steps=700, warmup_handover=170, learning_starts=10_000, policy_kwargs=SMALL_MLP, seed=0
    )
    model.warmup_policy = driver = ConstantPolicy([1.5])
    model.learn(800)
    script = _warmup_share()
    lengths = script.episode_lengths(tmp_path)
    assert list(lengths) == [200, 200, 200, 200]
    counts = script.share(lengths, 700, 170, episode_steps=200)
    assert counts["driver_steps"] == driver.calls == 170 + 121 + 72 + 24
    assert counts["learner_warmup_steps"] == 700 - driver.calls


def test_warmup_start_lets_sb3s_random_actions_come_first_then_the_driver_then_the_learner():
    """warmup_start 50 = learning_starts, warmup_steps 120: steps 0-49 SB3's uniform actions, 50-119 the driver's."""
    env = _pendulum()
    model = DSAC("MlpPolicy", env, warmup_steps=120, warmup_start=50, learning_starts=50, policy_kwargs=SMALL_MLP, seed=0)
    model.warmup_policy = driver = ConstantPolicy([1.5])
    model.learn(150)
    driven = _driven(np.concatenate(env.actions), 1.5)
    assert not driven[:50].any() and driven[50:120].all() and not driven[120:].any()
    assert driver.calls == 70


def test_a_handover_after_warmup_start_falls_over_the_warmup_span():
    """Warm-up from 200 to 600 with hand-over 150: the episode at 200 gets 150 steps, the one at 400 gets 75; the
    episode at 0 (before the warm-up starts) none."""
    env = _pendulum()
    model = DSAC(
        "MlpPolicy",
        env,
        warmup_steps=600,
        warmup_start=200,
        warmup_handover=150,
        learning_starts=10_000,
        policy_kwargs=SMALL_MLP,
        seed=0,
    )
    model.warmup_policy = ConstantPolicy([1.5])
    model.learn(600)
    driven = _driven(np.concatenate(env.actions), 1.5)
    assert not driven[:200].any() and driven[200:350].all() and not driven[350:400].any()
    assert driven[400:475].all() and not driven[475:].any()


@pytest.mark.parametrize("bad", [-1, 31, 2.0, True])
def test_warmup_start_must_be_an_integer_within_the_warmup(bad):
    with pytest.raises(ValueError, match=r"warmup_start must be an integer in \[0, warmup_steps=30\]"):
        DSAC("MlpPolicy", "Pendulum-v1", warmup_steps=30, warmup_start=bad)
    with pytest.raises(ValueError, match=r"warmup_start must be an integer in \[0, warmup_steps=30\]"):
        ESAC("MultiInputPolicy", SetToyEnv(n_max=4), warmup_steps=30, warmup_start=bad)
