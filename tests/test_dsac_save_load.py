"""Save/load round trips (model, policy only, replay buffer, parameters), as sb3-contrib's test_save_load.py."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from helpers import ConstantRewardBandit, TargetDictEnv
from stable_baselines3.common.env_util import make_vec_env

from sb3_edsac import DSAC
from sb3_edsac.dsac import MlpPolicy

SMALL = dict(net_arch=[16, 16])


def _optimizer_states_equal(a: th.optim.Optimizer, b: th.optim.Optimizer) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    if [g["lr"] for g in sa["param_groups"]] != [g["lr"] for g in sb["param_groups"]]:
        return False
    for key, state in sa["state"].items():
        other = sb["state"][key]
        if not all(th.equal(state[k], other[k]) for k in ("exp_avg", "exp_avg_sq")):
            return False
    return True


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize("ent_coef", ["auto", 0.05])
def test_model_round_trip_is_exact(tmp_path, variant, ent_coef):
    model = DSAC(
        "MlpPolicy", "Pendulum-v1", variant=variant, ent_coef=ent_coef, learning_starts=20, policy_kwargs=SMALL, seed=3
    )
    model.learn(60)
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 3)).astype(np.float32)
    actions = model.predict(obs, deterministic=True)[0]
    model.save(tmp_path / "model.zip")
    loaded = DSAC.load(tmp_path / "model.zip", env=model.get_env())

    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    assert loaded.variant == variant and loaded._n_updates == model._n_updates
    for name in ("actor", "actor_target", "critic", "critic_target"):
        for p, q in zip(getattr(model, name).state_dict().values(), getattr(loaded, name).state_dict().values()):
            assert th.equal(p, q), name
    assert th.equal(loaded.critic.sigma_bar, model.critic.sigma_bar) and bool(loaded.critic.sigma_bar_initialized)
    assert _optimizer_states_equal(model.actor.optimizer, loaded.actor.optimizer)
    assert _optimizer_states_equal(model.critic.optimizer, loaded.critic.optimizer)
    if ent_coef == "auto":
        assert th.equal(loaded.log_ent_coef, model.log_ent_coef)
        assert _optimizer_states_equal(model.ent_coef_optimizer, loaded.ent_coef_optimizer)
        # still optimised after loading
        before = loaded.log_ent_coef.clone()
        loaded.learn(30)
        assert not th.equal(before, loaded.log_ent_coef)
    else:
        assert float(loaded.ent_coef_tensor) == pytest.approx(0.05)
    # the aliases point into the loaded policy (no stale copies)
    assert loaded.actor is loaded.policy.actor and loaded.critic_target is loaded.policy.critic_target


def test_reward_scale_survives_save_load(tmp_path):
    """The loaded model keeps scaling what it stores (its buffer starts empty: rewards added after loading)."""
    reward, scale = 2.0, 0.1
    env = ConstantRewardBandit(reward)
    model = DSAC("MlpPolicy", env, reward_scale=scale, learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(20)
    model.save(tmp_path / "model.zip")
    loaded = DSAC.load(tmp_path / "model.zip", env=ConstantRewardBandit(reward))
    assert loaded.reward_scale == scale
    loaded.learn(15)
    assert loaded.replay_buffer.size() == 15
    np.testing.assert_array_equal(loaded.replay_buffer.rewards[:15], np.float32(scale) * np.float32(reward))
    assert [ep["r"] for ep in loaded.ep_info_buffer] == [reward] * 15


def test_policy_only_save(tmp_path):
    model = DSAC("MlpPolicy", "Pendulum-v1", variant="v1", learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(30)
    obs = np.zeros((2, 3), dtype=np.float32)
    actions = model.policy.predict(obs, deterministic=True)[0]
    model.policy.save(tmp_path / "policy.pth")
    policy = MlpPolicy.load(tmp_path / "policy.pth")
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], actions)
    assert policy.critic.n_critics == 1 and policy.critic.critic_std == "smooth_log_std"
    assert policy.actor.log_std_bound == "smooth"
    assert th.equal(policy.critic.sigma_bar, model.critic.sigma_bar)


def test_replay_buffer_round_trip(tmp_path):
    model = DSAC("MlpPolicy", "Pendulum-v1", learning_starts=10, buffer_size=200, policy_kwargs=SMALL, seed=0)
    model.learn(50)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    other = DSAC("MlpPolicy", "Pendulum-v1", buffer_size=200, policy_kwargs=SMALL, seed=0)
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    assert other.replay_buffer.size() == model.replay_buffer.size() == 50
    np.testing.assert_array_equal(other.replay_buffer.observations, model.replay_buffer.observations)
    np.testing.assert_array_equal(other.replay_buffer.rewards, model.replay_buffer.rewards)


def test_set_env_and_parameters():
    model = DSAC("MultiInputPolicy", make_vec_env(TargetDictEnv, n_envs=1), learning_starts=10, policy_kwargs=SMALL, seed=0)
    model.learn(20)
    model.set_env(make_vec_env(TargetDictEnv, n_envs=1, seed=5))
    model.learn(20, reset_num_timesteps=False)
    params = model.get_parameters()
    assert {"policy", "actor.optimizer", "critic.optimizer", "ent_coef_optimizer"} <= set(params)
    other = DSAC("MultiInputPolicy", make_vec_env(TargetDictEnv, n_envs=1), policy_kwargs=SMALL, seed=1)
    other.set_parameters(params, exact_match=True)
    obs = model.get_env().reset()
    np.testing.assert_array_equal(other.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError):
        other.set_parameters({"policy": params["policy"]}, exact_match=True)
