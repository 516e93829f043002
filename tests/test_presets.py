"""E-SAC, E-TD3, E-DDPG: SB3 algorithms with the ESC encoder; who trains it, targets, save/load, reward scale, defaults."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.monitor import Monitor
from torch import nn
from torch.nn import functional as F

from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor
from sb3_edsac.preset_policies import ESACPolicy, ETD3Policy
from sb3_edsac.presets import EDDPG, ESAC, ETD3, PAPER_NET_ARCH, esc_policy_kwargs
from sb3_edsac.toy_envs import SetToyEnv

ALGOS = [(ESAC, SAC), (ETD3, TD3), (EDDPG, DDPG)]
# Small nets keep the learning tests fast; the paper's defaults are checked without training below. precision fp32:
# these tests compare exact float32 updates (SB3 itself, closed-form gradients); the bf16 fast path inside the
# presets' updates is tested in tests/test_fast_path.py.
SMALL = {"net_arch": [16, 16], "features_extractor_kwargs": {"net_arch": (16,), "precision": "fp32"}}


def _env(**kwargs) -> SetToyEnv:
    return SetToyEnv(n_max=4, d1=3, d2=2, **kwargs)


def _params(module: nn.Module) -> list[th.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _ids(params) -> set[int]:
    return {id(p) for p in params}


def _optimized(optimizer: th.optim.Optimizer) -> set[int]:
    return {id(p) for group in optimizer.param_groups for p in group["params"]}


def _obs_batch(env: SetToyEnv, n: int = 5) -> dict[str, np.ndarray]:
    obs = [env.reset(seed=s)[0] for s in range(n)]
    return {k: np.stack([o[k] for o in obs]) for k in obs[0]}


def _actor_loss(model, obs) -> th.Tensor:
    """The policy loss as SB3's SAC.train / TD3.train build it (SAC with a fixed entropy coefficient)."""
    if isinstance(model, SAC):
        actions_pi, log_prob = model.actor.action_log_prob(obs)
        min_q, _ = th.cat(model.critic(obs, actions_pi), dim=1).min(dim=1, keepdim=True)
        return (0.1 * log_prob.reshape(-1, 1) - min_q).mean()
    return -model.critic.q1_forward(obs, model.actor(obs)).mean()


def _filled(cls, n: int = 32, **kwargs):
    """A model whose replay buffer holds ``n`` random transitions and which has made no gradient step yet."""
    model = cls("MultiInputPolicy", _env(), learning_starts=n, batch_size=16, buffer_size=1000, seed=1, **kwargs)
    model.learn(n)  # SB3 trains only once num_timesteps > learning_starts
    return model


def _check_paper_rule_structure(model) -> None:
    encoder = model.critic.features_extractor
    assert model.policy.encoder_training == "critic"
    assert model.actor.features_extractor is encoder  # one encoder, read by the actor
    encoder_ids = _ids(encoder.parameters())
    assert encoder_ids and encoder_ids <= _optimized(model.critic.optimizer)  # owned by the critic optimizer
    assert not encoder_ids & _optimized(model.actor.optimizer)
    assert _optimized(model.actor.optimizer) == _ids(model.actor.parameters())  # ... which holds all actor heads
    groups = {g["name"]: _ids(g["params"]) for g in model.critic.optimizer.param_groups}
    assert groups["encoder"] == encoder_ids and not groups["critic"] & encoder_ids
    target_encoder = model.critic_target.features_extractor
    assert target_encoder is not encoder
    if not isinstance(model, SAC):  # the target actor reads the target critic's encoder: one phi'
        assert model.actor_target.features_extractor is target_encoder
        assert not _ids(target_encoder.parameters()) & _ids(model.actor_target.parameters())


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_learn_and_save_load_round_trip(cls, base, tmp_path):
    env = _env()
    model = cls(
        "MultiInputPolicy",
        env,
        policy_kwargs=SMALL,
        learning_starts=50,
        batch_size=16,
        buffer_size=1000,
        seed=0,
        reward_scale=0.5,
    )
    assert isinstance(model, base) and isinstance(model.actor.features_extractor, ESCExtractor)
    before = _params(model.critic.features_extractor)
    model.learn(300)
    after = _params(model.critic.features_extractor)
    assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))  # the encoder was trained

    batch = _obs_batch(env)
    actions, _ = model.predict(batch, deterministic=True)
    model.save(tmp_path / "model.zip")
    for loader in (cls, base):  # ESAC.load and plain SAC.load both restore the ESC policy and its encoder rule
        loaded = loader.load(tmp_path / "model.zip", env=env)
        assert type(loaded) is cls or loader is base
        assert isinstance(loaded.actor.features_extractor, ESCExtractor)
        _check_paper_rule_structure(loaded)
        np.testing.assert_array_equal(loaded.predict(batch, deterministic=True)[0], actions)
        state, loaded_state = model.policy.state_dict(), loaded.policy.state_dict()
        assert state.keys() == loaded_state.keys()
        assert all(th.equal(state[k], loaded_state[k]) for k in state)
        for name in ("actor", "critic"):  # the optimizers' state was restored into the same parameter groups
            saved, restored = getattr(model, name).optimizer.state_dict(), getattr(loaded, name).optimizer.state_dict()
            assert saved["param_groups"] == restored["param_groups"]
            assert all(th.equal(saved["state"][i]["exp_avg"], restored["state"][i]["exp_avg"]) for i in saved["state"])
    assert cls.load(tmp_path / "model.zip").reward_scale == 0.5


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_paper_defaults(cls, base):
    model = cls("MultiInputPolicy", _env())
    extractor = model.actor.features_extractor
    assert isinstance(extractor, ESCExtractor) and extractor.pooling == "sum"
    assert extractor.encoding_dim == 4 * 3 + 1
    assert [m.out_features for m in extractor.h if isinstance(m, nn.Linear)] == [*PAPER_NET_ARCH, 13]
    assert all(isinstance(m, (nn.Linear, nn.GELU)) for m in extractor.h)
    for net in (model.actor, model.critic):
        layers = [m for n, m in net.named_modules() if not n.startswith("features_extractor")]
        widths = [m.out_features for m in layers if isinstance(m, nn.Linear)]
        assert widths[: len(PAPER_NET_ARCH)] == list(PAPER_NET_ARCH)
        n_nets = 1 if net is model.actor else net.n_critics
        assert sum(isinstance(m, nn.GELU) for m in layers) == len(PAPER_NET_ARCH) * n_nets
    assert model.policy_kwargs["activation_fn"] is nn.GELU
    # The paper's rule: one encoder, trained by the critic loss (written into the saved policy_kwargs).
    assert model.policy_kwargs["encoder_training"] == "critic"
    assert isinstance(model.policy, ESACPolicy if base is SAC else ETD3Policy)
    _check_paper_rule_structure(model)


@pytest.mark.parametrize(("cls", "base"), ALGOS)
@pytest.mark.parametrize("mode", ["critic", "actor", "separate"])
def test_which_loss_reaches_the_encoder(cls, base, mode):
    # Backward passes as SB3's train() builds them: the value loss on replay actions, the policy loss through the actor.
    model = cls("MultiInputPolicy", _env(), policy_kwargs={**SMALL, "encoder_training": mode}, seed=0)
    obs = model.policy.obs_to_tensor(_obs_batch(_env()))[0]
    critic_encoder, actor_encoder = model.critic.features_extractor, model.actor.features_extractor
    assert (critic_encoder is actor_encoder) == (mode != "separate")

    def grads(encoder, loss):
        model.policy.zero_grad(set_to_none=True)
        loss.backward()
        return [p.grad is not None and bool(p.grad.abs().sum() > 0) for p in encoder.parameters()]

    value_loss = sum(q.square().mean() for q in model.critic(obs, th.zeros(5, 2)))
    value_grads = grads(critic_encoder, value_loss)
    assert value_grads == [mode != "actor"] * len(value_grads)  # SB3's shared critic reads it without gradient
    policy_grads = grads(actor_encoder, _actor_loss(model, obs))
    assert policy_grads == [mode != "critic"] * len(policy_grads)  # paper: the policy update treats s as fixed
    assert all(p.grad is not None for n, p in model.actor.named_parameters() if "features_extractor" not in n)
    in_critic_opt = _ids(critic_encoder.parameters()) <= _optimized(model.critic.optimizer)
    in_actor_opt = _ids(actor_encoder.parameters()) <= _optimized(model.actor.optimizer)
    assert (in_critic_opt, in_actor_opt) == {
        "critic": (True, False),
        "actor": (base is not SAC, True),
        "separate": (True, True),
    }[mode]


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_one_gradient_step_moves_the_encoder_by_the_critic_gradient_only(cls, base):
    lr, tau = 0.05, 0.3
    # Deterministic targets for TD3 (DDPG has no delay and no target smoothing already); a fixed alpha for SAC.
    extra = {SAC: {"ent_coef": 0.1}, TD3: {"policy_delay": 1, "target_policy_noise": 0.0, "target_noise_clip": 0.0}, DDPG: {}}[
        base
    ]
    model = _filled(cls, policy_kwargs={**SMALL, "optimizer_class": th.optim.SGD}, learning_rate=lr, tau=tau, **extra)
    before = copy.deepcopy(model.policy)  # keeps the sharing: actor and critic of the copy read one encoder
    encoder = model.critic.features_extractor
    samples, grads = [], {}
    sample = model.replay_buffer.sample
    model.replay_buffer.sample = lambda *a, **k: samples.append(sample(*a, **k)) or samples[-1]

    def record(name):
        return lambda *_: grads.__setitem__(name, [p.grad.clone() for p in encoder.parameters()])

    model.critic.optimizer.register_step_pre_hook(record("critic"))
    model.actor.optimizer.register_step_pre_hook(record("actor"))
    th.manual_seed(7)
    model.train(gradient_steps=1, batch_size=16)

    # The actor step sees the encoder gradient the critic loss left: the policy loss added nothing to it.
    for g_critic, g_actor in zip(grads["critic"], grads["actor"], strict=True):
        assert th.equal(g_critic, g_actor)
    assert all(g.abs().sum() > 0 for g in grads["critic"])
    # SGD: phi_new - phi = -lr * dL_critic/dphi, nothing else moved it (compared as differences, so a step that did
    # not happen cannot hide in the tolerance of the weights).
    for new, old, g in zip(encoder.parameters(), before.critic.features_extractor.parameters(), grads["critic"], strict=True):
        th.testing.assert_close(new.detach() - old, -lr * g, rtol=1e-3, atol=1e-6)

    # The gradient recorded is the value loss's, recomputed on the same batch from the networks before the step.
    data = samples[0]
    if base is SAC:
        th.manual_seed(7)  # SB3's SAC.train draws the policy's actions for obs, then for next_obs
        before.actor.action_log_prob(data.observations)
        with th.no_grad():
            next_actions, next_log_prob = before.actor.action_log_prob(data.next_observations)
            next_q = th.cat(before.critic_target(data.next_observations, next_actions), dim=1).min(dim=1, keepdim=True)[0]
            next_q = next_q - 0.1 * next_log_prob.reshape(-1, 1)
    else:
        with th.no_grad():
            next_q = th.cat(
                before.critic_target(data.next_observations, before.actor_target(data.next_observations)), dim=1
            ).min(dim=1, keepdim=True)[0]
    target = data.rewards + (1 - data.dones) * model.gamma * next_q
    loss = sum(F.mse_loss(q, target) for q in before.critic(data.observations, data.actions))
    loss = 0.5 * loss if base is SAC else loss
    expected = th.autograd.grad(loss, list(before.critic.features_extractor.parameters()))
    for g, e in zip(grads["critic"], expected, strict=True):
        th.testing.assert_close(g, e, rtol=1e-4, atol=1e-8)


@pytest.mark.parametrize(("cls", "base"), ALGOS)
@pytest.mark.parametrize("mode", ["critic", "actor"])
def test_target_encoder_moves_by_tau_per_target_update(cls, base, mode):
    # Closed form of one Polyak update: phi' <- (1 - tau) phi' + tau phi. SB3's shared TD3/DDPG target extractor is
    # averaged twice (with the actor, then the critic): (1 - tau)^2 phi' + (1 - (1 - tau)^2) phi.
    tau = 0.3
    extra = {"policy_delay": 1} if base is TD3 else {}  # SB3 DDPG never delays
    # lr 0.01: one Adam step moves phi by ~0.01, far above the float tolerance, so tau and 2 tau are told apart.
    model = _filled(cls, policy_kwargs={**SMALL, "encoder_training": mode}, tau=tau, learning_rate=0.01, **extra)
    target_before = _params(model.critic_target.features_extractor)
    model.train(gradient_steps=1, batch_size=16)
    online = _params(model.critic.features_extractor)
    keep = (1 - tau) ** (2 if (mode == "actor" and base is not SAC) else 1)
    for new, old, phi in zip(model.critic_target.features_extractor.parameters(), target_before, online, strict=True):
        assert not th.equal(new, old)
        th.testing.assert_close(new.detach(), keep * old + (1 - keep) * phi)
    if base is not SAC:
        assert model.actor_target.features_extractor is model.critic_target.features_extractor


@pytest.mark.parametrize(("cls", "base"), ALGOS)
@pytest.mark.parametrize("mode", ["actor", "separate"])
def test_sb3_options_reproduce_sb3(cls, base, mode):
    kwargs = {"learning_starts": 50, "batch_size": 16, "buffer_size": 1000, "seed": 3}
    # Built and trained one after the other: the seed resets the global generators when a model is built.
    ours = cls("MultiInputPolicy", _env(), policy_kwargs={**SMALL, "encoder_training": mode}, **kwargs)
    ours.learn(150)
    sb3_kwargs = esc_policy_kwargs(
        SMALL["features_extractor_kwargs"], net_arch=SMALL["net_arch"], share_features_extractor=mode == "actor"
    )
    theirs = base("MultiInputPolicy", _env(), policy_kwargs=sb3_kwargs, **kwargs)
    theirs.learn(150)
    assert type(theirs.policy).__name__ == "MultiInputPolicy" and type(ours.policy) is not type(theirs.policy)
    state, sb3_state = ours.policy.state_dict(), theirs.policy.state_dict()
    assert state.keys() == sb3_state.keys()
    assert all(th.equal(state[k], sb3_state[k]) for k in state)
    for name in ("actor", "critic"):
        ours_opt, sb3_opt = getattr(ours, name).optimizer, getattr(theirs, name).optimizer
        assert [len(g["params"]) for g in ours_opt.param_groups] == [len(g["params"]) for g in sb3_opt.param_groups]
    assert (ours.actor.features_extractor is ours.critic.features_extractor) == (mode == "actor")


def test_encoder_training_values():
    def policy(**policy_kwargs):
        return ESAC("MultiInputPolicy", _env(), policy_kwargs={**SMALL, **policy_kwargs}).policy

    with pytest.raises(ValueError, match=r"encoder_training='value'.*'critic', 'actor', 'separate'"):
        policy(encoder_training="value")
    with pytest.raises(ValueError, match="share_features_extractor=False contradicts encoder_training='critic'"):
        policy(encoder_training="critic", share_features_extractor=False)
    with pytest.raises(ValueError, match="share_features_extractor=True contradicts encoder_training='separate'"):
        ETD3("MultiInputPolicy", _env(), policy_kwargs={"encoder_training": "separate", "share_features_extractor": True})
    # share_features_extractor alone says how many encoders: one is trained by the paper's rule.
    assert policy(share_features_extractor=False).encoder_training == "separate"
    assert policy(share_features_extractor=True).encoder_training == "critic"
    assert policy(encoder_training="actor", share_features_extractor=True).encoder_training == "actor"


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_reward_scale_scales_the_buffer_not_the_monitor(cls, base):
    env = Monitor(_env(max_steps=10))
    model = cls("MultiInputPolicy", env, policy_kwargs=SMALL, reward_scale=0.25, learning_starts=100, buffer_size=100, seed=0)
    model.learn(30)
    raw = np.array(env.get_episode_rewards())
    assert raw.shape == (3,) and np.all(raw < 0)
    stored = model.replay_buffer.rewards[:30, 0].reshape(3, 10).sum(axis=1)
    np.testing.assert_allclose(stored, 0.25 * raw, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose([info["r"] for info in model.ep_info_buffer], raw)  # rollout/ep_rew_mean: env units
    for bad in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(ValueError, match="reward_scale"):
            cls("MultiInputPolicy", _env(), policy_kwargs=SMALL, reward_scale=bad)


def test_policy_kwargs_merge_and_other_extractors():
    kwargs = esc_policy_kwargs({"nearest_k": 2}, net_arch=[8])
    assert kwargs["features_extractor_class"] is ESCExtractor
    assert kwargs["features_extractor_kwargs"] == {"net_arch": PAPER_NET_ARCH, "activation_fn": nn.GELU, "nearest_k": 2}
    assert kwargs["net_arch"] == [8] and kwargs["activation_fn"] is nn.GELU
    assert "encoder_training" not in kwargs  # fits SB3's own policies too
    assert esc_policy_kwargs() is not esc_policy_kwargs()  # fresh dicts, callers may mutate them
    model = ETD3("MultiInputPolicy", _env(), policy_kwargs={"features_extractor_kwargs": {"pooling": "max"}})
    assert model.actor.features_extractor.pooling == "max"
    assert len([m for m in model.actor.features_extractor.h if isinstance(m, nn.Linear)]) == 6  # preset h kept
    fp = esc_policy_kwargs({"k": 3}, features_extractor_class=FixedPermutationExtractor)
    assert fp["features_extractor_kwargs"] == {"k": 3}  # ESC-only defaults are not forwarded to another extractor
    model = SAC("MultiInputPolicy", _env(), policy_kwargs=fp)
    assert model.actor.features_extractor.features_dim == 3 * 3 + 2
    model = SAC(ESACPolicy, _env(), policy_kwargs=esc_policy_kwargs(SMALL["features_extractor_kwargs"]))
    _check_paper_rule_structure(model)  # the preset policy on plain SB3 SAC: the paper's rule by default
