"""DSAC smoke runs in the sb3-contrib style (tiny budgets, real envs)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from helpers import TargetDictEnv
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_edsac import DSAC
from sb3_edsac.dsac import VARIANTS
from sb3_edsac.schedules import cosine_schedule

SMALL = dict(net_arch=[32, 32])


def _adam_steps(optimizer: th.optim.Optimizer) -> int:
    first = optimizer.param_groups[0]["params"][0]
    state = optimizer.state.get(first, {})
    return int(state["step"]) if "step" in state else 0


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize("ent_coef", ["auto", 0.01, "auto_0.1"])
def test_pendulum_runs(variant, ent_coef):
    """A fixed alpha stays put; a learned one starts at its init (1 or <init>) and moves by Adam steps on log alpha."""
    lr = 3e-4
    model = DSAC(
        "MlpPolicy",
        "Pendulum-v1",
        variant=variant,
        ent_coef=ent_coef,
        learning_rate=lr,
        learning_starts=50,
        policy_kwargs=SMALL,
        seed=0,
    )
    model.learn(120)
    assert model._n_updates == 70
    assert model.critic.n_critics == VARIANTS[variant]["policy"]["n_critics"]
    assert th.all(model.critic.sigma_bar > 0)
    if ent_coef == 0.01:
        assert model.ent_coef_optimizer is None and float(model.ent_coef_tensor) == pytest.approx(0.01)
    else:
        init = 1.0 if ent_coef == "auto" else 0.1
        moved = abs(model.log_ent_coef.item() - np.log(init))
        # 35 alpha steps (policy delay 2); an Adam step on log alpha is at most ~lr (3.2 lr in the worst case)
        assert 0.0 < moved <= 35 * 3.2 * lr


def test_logs_the_promised_keys():
    model = DSAC("MlpPolicy", "Pendulum-v1", learning_starts=20, policy_kwargs=SMALL, seed=0)
    model.learn(40)
    logged = model.logger.name_to_value
    for key in (
        "train/critic_loss",
        "train/actor_loss",
        "train/ent_coef",
        "train/q_mean",
        "train/sigma_mean",
        "train/running_sigma_0",
        "train/running_sigma_1",
        "train/td_clip_fraction",
    ):
        assert key in logged, key
    assert 0.0 <= logged["train/td_clip_fraction"] <= 1.0


@pytest.mark.parametrize("gradient_steps, policy_delay", [(3, 2), (4, 2), (5, 3)])
def test_policy_delay_counts_inside_the_gradient_loop(gradient_steps, policy_delay):
    model = DSAC(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=20,
        train_freq=4,
        gradient_steps=gradient_steps,
        policy_delay=policy_delay,
        policy_kwargs=SMALL,
        seed=1,
    )
    model.learn(60)
    n = model._n_updates
    assert n == 10 * gradient_steps
    assert _adam_steps(model.critic.optimizer) == n
    assert _adam_steps(model.actor.optimizer) == n // policy_delay
    assert _adam_steps(model.ent_coef_optimizer) == n // policy_delay


def test_target_networks_move_by_tau_only_on_delayed_steps():
    model = DSAC("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_delay=2, tau=0.1, policy_kwargs=SMALL, seed=2)
    model.learn(11)  # one gradient step: _n_updates = 1 -> no target update
    before = [p.clone() for p in model.critic_target.parameters()]
    online = [p.clone() for p in model.critic.parameters()]
    assert all(th.equal(a, b) for a, b in zip(before, model.critic_target.parameters()))
    model.learn(1, reset_num_timesteps=False)  # _n_updates = 2 -> critic step then Polyak with tau
    after_online = list(model.critic.parameters())
    for b, a, o in zip(before, model.critic_target.parameters(), after_online):
        assert th.allclose(a, 0.9 * b + 0.1 * o, atol=1e-6)
    assert any(not th.equal(o0, o1) for o0, o1 in zip(online, after_online))


def test_multi_env_and_dict_observations():
    """Two envs fill their own buffer columns; train_freq counts vec-env steps (2 transitions each)."""
    env = make_vec_env(TargetDictEnv, n_envs=2, seed=0)
    model = DSAC("MultiInputPolicy", env, learning_starts=40, train_freq=2, policy_kwargs=SMALL, seed=0)
    model.learn(100)
    buffer = model.replay_buffer
    assert buffer.size() == 50 and model.num_timesteps == 100  # 50 vec-env steps x 2 envs
    for key in ("pos", "vel"):
        assert not np.array_equal(buffer.observations[key][:50, 0], buffer.observations[key][:50, 1])
    # one gradient step per 2 vec-env steps once num_timesteps > learning_starts
    assert model._n_updates == sum(1 for step in range(1, 51) if step % 2 == 0 and 2 * step > 40)
    obs = env.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (2, 2)
    assert np.all(np.abs(actions) <= 1.0)


def test_n_step_returns_use_the_buffer_discounts():
    model = DSAC("MlpPolicy", "Pendulum-v1", n_steps=3, learning_starts=30, policy_kwargs=SMALL, seed=0)
    model.learn(40)
    data = model.replay_buffer.sample(16)
    assert data.discounts is not None
    ent = th.tensor(0.0)
    th.manual_seed(0)
    _, y_q = model._targets(data, ent)
    # the same batch with one-step discounts gives a different target, proportionally to the discount ratio
    one_step = data._replace(discounts=th.full_like(data.discounts, model.gamma))
    th.manual_seed(0)
    _, y_q1 = model._targets(one_step, ent)
    not_done = (1 - data.dones).bool().squeeze(1)
    ratio = (y_q - data.rewards)[not_done] / (y_q1 - data.rewards)[not_done]
    assert th.allclose(ratio, (data.discounts / model.gamma)[not_done], rtol=1e-4)


def test_learning_rates_per_optimizer_accept_strings_and_schedules():
    model = DSAC(
        "MlpPolicy",
        "Pendulum-v1",
        learning_rate=1e-3,
        actor_learning_rate="cos_5e-4_1e-4",
        critic_learning_rate=cosine_schedule(8e-4, 4e-4),
        ent_coef_learning_rate="lin_2e-3",
        learning_starts=10,
        policy_kwargs=SMALL,
        seed=0,
    )
    model.learn(30)
    progress = model._current_progress_remaining
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(cosine_schedule(5e-4, 1e-4)(progress))
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(cosine_schedule(8e-4, 4e-4)(progress))
    assert model.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(2e-3 * progress)
    assert model.logger.name_to_value["train/lr_actor"] == pytest.approx(cosine_schedule(5e-4, 1e-4)(progress))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(variant="v3"), "variant"),
        (dict(use_sde=True), "use_sde"),
        (dict(td_bound="auto"), "td_bound"),
        (dict(td_bound=-1.0), "td_bound"),
        (dict(mean_target="median"), "mean_target"),
        (dict(policy_delay=0), "policy_delay"),
        (dict(ent_coef="automatic"), "ent_coef"),
        (dict(critic_learning_rate="cos_1"), "critic_learning_rate"),
        (dict(policy_kwargs=dict(critic_std="relu")), "critic_std"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DSAC("MlpPolicy", "Pendulum-v1", **kwargs)


def test_overrides_beat_the_preset():
    model = DSAC("MlpPolicy", "Pendulum-v1", variant="t", td_bound=10.0, grad_scaling=False, policy_kwargs=dict(n_critics=1))
    assert model.td_bound == 10.0 and not model.grad_scaling and model.critic.n_critics == 1
    assert model.mean_target == "expected"  # untouched preset values stay


def test_refuses_discrete_actions():
    with pytest.raises(AssertionError):
        DSAC("MlpPolicy", "CartPole-v1")


def test_deterministic_seeding_gives_identical_runs():
    def run() -> tuple[np.ndarray, list[th.Tensor]]:
        env = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
        model = DSAC("MlpPolicy", env, learning_starts=30, policy_kwargs=SMALL, seed=123)
        model.learn(80)
        obs = np.linspace(-1, 1, 9, dtype=np.float32).reshape(3, 3)
        return model.predict(obs, deterministic=True)[0], [p.detach().clone() for p in model.policy.parameters()]

    a1, p1 = run()
    a2, p2 = run()
    np.testing.assert_array_equal(a1, a2)
    assert all(th.equal(x, y) for x, y in zip(p1, p2))


def test_train_mode_only_during_updates(monkeypatch):
    """Online nets train during updates and are in eval mode while collecting; the targets never train."""
    model = DSAC("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_kwargs=SMALL, seed=0)
    updating: list[tuple[bool, bool, bool, bool]] = []
    acting: list[tuple[bool, bool, bool, bool]] = []

    def record(into, fn):
        def wrapped(*args, **kwargs):
            into.append(tuple(net.training for net in (model.actor, model.critic, model.actor_target, model.critic_target)))
            return fn(*args, **kwargs)

        return wrapped

    monkeypatch.setattr(model.critic, "from_features", record(updating, model.critic.from_features))
    monkeypatch.setattr(model.policy, "_predict", record(acting, model.policy._predict))
    model.learn(20)
    assert updating and set(updating) == {(True, True, False, False)}
    assert acting and set(acting) == {(False, False, False, False)}


def test_cnn_policy_on_images():
    from stable_baselines3.common.envs import FakeImageEnv

    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=False)
    model = DSAC("CnnPolicy", env, learning_starts=10, buffer_size=100, policy_kwargs=dict(net_arch=[16]), seed=0)
    cnns = [[p.detach().clone() for p in net.features_extractor.parameters()] for net in (model.actor, model.critic)]
    model.learn(20)
    assert model.actor.features_extractor.__class__.__name__ == "NatureCNN"
    assert model.actor.features_extractor is not model.critic.features_extractor
    # each CNN is trained by its own network's loss (5 actor and 10 critic steps)
    for net, before in zip((model.actor, model.critic), cnns, strict=True):
        assert any(not th.equal(a, p) for a, p in zip(before, net.features_extractor.parameters(), strict=True))
    assert model.predict(env.observation_space.sample(), deterministic=True)[0].shape == env.action_space.shape
