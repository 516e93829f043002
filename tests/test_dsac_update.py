"""What one DSAC gradient step computes, against closed forms written out in the test for both variants.

The networks are affine (``net_arch=[]``) so every quantity of the update has a short closed form: the critic is
``(mu, raw) = W [s, a] + c`` with ``sigma = exp(smooth(raw))`` (v1) or ``softplus(raw) + 1e-6`` (DSAC-T); the actor is
``mean = W_m s + c_m``, ``log_std = bound(W_s s + c_s)``, ``a = tanh(mean + exp(log_std) eps)``. The target networks are
perturbed so that they differ from the online ones, the normal draw ``z`` of the sampled target is fixed through
``DSAC._target_noise`` and the policies' own draws are reproduced by reseeding torch. The constants of the papers
(draw clip 2 / 3, b = 10 / 3 sigma_bar, eps = 0.1, the log-std bounds) are written here, not read from the model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from helpers import ConstantRewardBandit
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_edsac import DSAC
from sb3_edsac.dsac.policies import smooth_bound

BATCH = 8
GAMMA = 0.9
ALPHA = 0.3
SEED = 11
# The fixed standard-normal draw of the sampled target; entries 0, 2, 5, 6 (not terminal) lie beyond a clip of 2 or 3.
Z = th.tensor([2.5, 0.4, -3.7, -1.2, 1.9, 3.3, -2.2, 0.0])
DONES = th.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
# Two rewards far outside v1's fixed bound b = 10 around the initial means.
REWARDS = th.tensor([0.5, -1.0, 25.0, 3.0, -30.0, 0.0, 2.0, 1.0])
DRAW_CLIP = {"v1": 2.0, "t": 3.0}
CRITIC_LOG_STD = (-0.1, 4.0)  # v1 critic, smooth
ACTOR_LOG_STD = {"v1": (-5.0, 1.0), "t": (-20.0, 0.5)}  # v1 smooth, DSAC-T hard clamp
V1_BOUND, T_BOUND_COEF, T_EPS = 10.0, 3.0, 0.1
LOG_2PI = math.log(2 * math.pi)


# ----------------------------------------------------------------------------------------------------------- closed forms
def _affine(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    return x.double() @ weight.double().T + bias.double()


def _smooth(x: th.Tensor, low: float, high: float) -> th.Tensor:
    """The authors' bound: ``high tanh(x/d)`` above zero, ``|low| tanh(x/d)`` below, ``d = max(|low|, high)``."""
    d = max(-low, high)
    return th.where(x >= 0, high * th.tanh(x / d), -low * th.tanh(x / d))


def _critic(params: list[tuple[th.Tensor, th.Tensor]], obs: th.Tensor, actions: th.Tensor, variant: str):
    """Means and stds ``(batch, n_critics)`` of affine Gaussian critics given as ``[(weight, bias), ...]``."""
    x = th.cat([obs.double(), actions.double()], dim=1)
    mus, sigmas = [], []
    for weight, bias in params:
        out = _affine(x, weight, bias)
        mus.append(out[:, 0])
        raw = out[:, 1]
        sigmas.append(th.exp(_smooth(raw, *CRITIC_LOG_STD)) if variant == "v1" else th.nn.functional.softplus(raw) + 1e-6)
    return th.stack(mus, dim=1), th.stack(sigmas, dim=1)


def _critic_params(critic) -> list[tuple[th.Tensor, th.Tensor]]:
    layers = [q[0] for q in critic.q_networks]
    assert all(len(q) == 1 for q in critic.q_networks)  # net_arch=[]: one affine layer per critic
    return [(layer.weight.detach().double(), layer.bias.detach().double()) for layer in layers]


def _actor_params(actor) -> list[th.Tensor]:
    return [t.detach().double().clone() for t in (actor.mu.weight, actor.mu.bias, actor.log_std.weight, actor.log_std.bias)]


def _actor(params: list[th.Tensor], obs: th.Tensor, eps: th.Tensor, variant: str) -> tuple[th.Tensor, th.Tensor]:
    """Squashed-Gaussian action ``(batch, dim)`` and its log-density ``(batch,)`` (change of variables through tanh)."""
    w_m, c_m, w_s, c_s = params
    mean, raw = _affine(obs, w_m, c_m), _affine(obs, w_s, c_s)
    low, high = ACTOR_LOG_STD[variant]
    log_std = _smooth(raw, low, high) if variant == "v1" else raw.clamp(low, high)
    eps = eps.double()
    action = th.tanh(mean + log_std.exp() * eps)
    log_prob = (-0.5 * eps**2 - log_std - 0.5 * LOG_2PI).sum(dim=1) - th.log(1 - action**2 + 1e-6).sum(dim=1)
    return action, log_prob


def _expected_targets(model: DSAC, batch: ReplayBufferSamples, eps_next: th.Tensor, variant: str):
    """``y_z`` (sampled) and ``y_q`` (mean target), ``(batch, 1)``, from the target actor and target critics."""
    a_next, logp_next = _actor(_actor_params(model.actor_target), batch.next_observations, eps_next, variant)
    mu_n, sigma_n = _critic(_critic_params(model.critic_target), batch.next_observations, a_next, variant)
    j = mu_n.argmin(dim=1, keepdim=True)  # DSAC-T: the target critic with the smaller mean, per sample
    z = Z.double().clamp(-DRAW_CLIP[variant], DRAW_CLIP[variant]).reshape(-1, 1)
    not_done = GAMMA * (1 - batch.dones.double())
    soft = -ALPHA * logp_next.reshape(-1, 1)
    y_z = batch.rewards.double() + not_done * (mu_n.gather(1, j) + z * sigma_n.gather(1, j) + soft)
    if variant == "v1":
        return y_z, y_z  # v1: the mean is regressed on the sampled target too
    return y_z, batch.rewards.double() + not_done * (mu_n.min(dim=1, keepdim=True).values + soft)


# ------------------------------------------------------------------------------------------------------------- fixtures
def _model(variant: str, **kwargs) -> DSAC:
    kwargs = {"ent_coef": ALPHA, "policy_delay": 10**6, "gamma": GAMMA, **kwargs}
    env = ConstantRewardBandit()
    model = DSAC("MlpPolicy", env, variant=variant, learning_starts=0, policy_kwargs=dict(net_arch=[]), seed=0, **kwargs)
    model.set_logger(Logger(folder=None, output_formats=[]))
    # Target networks that differ from the online ones (as they do after any training).
    g = th.Generator().manual_seed(1)
    with th.no_grad():
        for p in (*model.critic_target.parameters(), *model.actor_target.parameters()):
            p.add_(0.5 * th.randn(p.shape, generator=g))
    return model


def _batch(seed: int = 0) -> ReplayBufferSamples:
    g = th.Generator().manual_seed(seed)
    return ReplayBufferSamples(
        observations=th.rand(BATCH, 3, generator=g) * 2 - 1,
        actions=th.rand(BATCH, 2, generator=g) * 1.8 - 0.9,
        next_observations=th.rand(BATCH, 3, generator=g) * 2 - 1,
        dones=DONES.reshape(-1, 1).clone(),
        rewards=REWARDS.reshape(-1, 1).clone(),
        discounts=None,
    )


def _fix_draw(model: DSAC, monkeypatch) -> list[tuple[int, ...]]:
    shapes: list[tuple[int, ...]] = []

    def draw(like: th.Tensor) -> th.Tensor:
        shapes.append(tuple(like.shape))
        return Z.reshape(like.shape).to(like)

    monkeypatch.setattr(model, "_target_noise", draw)
    return shapes


def _policy_draws(n: int) -> list[th.Tensor]:
    """The ``n`` standard-normal action draws ``(batch, 2)`` the policies make after ``th.manual_seed(SEED)``."""
    th.manual_seed(SEED)
    return [th.randn(BATCH, 2) for _ in range(n)]


def _close(actual: th.Tensor, expected: th.Tensor) -> None:
    th.testing.assert_close(actual.double(), expected.double(), rtol=1e-4, atol=1e-5)


# ---------------------------------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("variant", ["v1", "t"])
def test_targets_match_closed_form(variant, monkeypatch):
    """y_z and y_q: target actor (not the online one), -alpha log pi', (1 - d), gamma, clipped draw, argmin critic."""
    model = _model(variant)
    shapes = _fix_draw(model, monkeypatch)
    batch = _batch()
    (eps_next,) = _policy_draws(1)
    y_z_expected, y_q_expected = _expected_targets(model, batch, eps_next, variant)
    if variant == "t":  # the batch exercises the per-sample choice: each target critic is the smaller one somewhere
        a_next, _ = _actor(_actor_params(model.actor_target), batch.next_observations, eps_next, variant)
        mu_n, _ = _critic(_critic_params(model.critic_target), batch.next_observations, a_next, variant)
        live = DONES == 0
        assert (mu_n[live, 0] < mu_n[live, 1]).any() and (mu_n[live, 0] > mu_n[live, 1]).any()

    th.manual_seed(SEED)
    y_z, y_q = model._targets(batch, th.tensor(ALPHA))
    assert shapes == [(BATCH, 1)]
    _close(y_z, y_z_expected)
    _close(y_q, y_q_expected)
    # terminal transitions bootstrap nothing
    assert th.equal(y_z[DONES == 1], batch.rewards[DONES == 1])


def _critic_step(model: DSAC, batch: ReplayBufferSamples, variant: str, sigma_bar_before, tau_b: float):
    """Run one critic-only gradient step on ``batch``, check it against the closed forms; return (sigma_bar, clipped)."""
    online = _critic_params(model.critic)
    mu, sigma = _critic(online, batch.observations, batch.actions, variant)
    (eps_next,) = _policy_draws(1)
    y_z, y_q = _expected_targets(model, batch, eps_next, variant)
    # running mean of each critic's batch-mean sigma, initialised from the first batch
    batch_mean = sigma.mean(dim=0)
    sigma_bar = batch_mean if sigma_bar_before is None else (1 - tau_b) * sigma_bar_before + tau_b * batch_mean
    bound = V1_BOUND if variant == "v1" else T_BOUND_COEF * sigma_bar
    y_b = mu + th.minimum(th.maximum(y_z - mu, -th.as_tensor(bound)), th.as_tensor(bound))
    clipped = (y_z - mu).abs() > bound
    n = BATCH
    if variant == "v1":
        loss = ((mu - y_q) ** 2 / (2 * sigma**2) + (mu - y_b) ** 2 / (2 * sigma**2) + th.log(sigma)).mean(dim=0).sum()
        d_mu = (mu - y_q) / sigma**2 / n
        d_sigma = (1 / sigma - (mu - y_b) ** 2 / sigma**3) / n
    else:
        w = sigma_bar**2 + T_EPS
        loss = None  # the surrogate's value is not a loss; its gradients are the definition
        d_mu = -w * (y_q - mu) / (sigma**2 + T_EPS) / n
        d_sigma = -w * ((mu - y_b) ** 2 - sigma**2) / (sigma**3 + T_EPS) / n
    nll = (0.5 * LOG_2PI + th.log(sigma) + (y_z - mu) ** 2 / (2 * sigma**2)).mean()

    seen: list[tuple[th.Tensor, th.Tensor]] = []
    forward = model.critic.from_features

    def spy(features: th.Tensor, actions: th.Tensor):
        m, s = forward(features, actions)
        if m.requires_grad:
            m.retain_grad()
            s.retain_grad()
            seen.append((m, s))
        return m, s

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(model.critic, "from_features", spy)
        patch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: batch)
        th.manual_seed(SEED)
        model.train(gradient_steps=1, batch_size=BATCH)

    assert len(seen) == 1  # no actor step
    (mu_seen, sigma_seen) = seen[0]
    _close(mu_seen, mu)
    _close(sigma_seen, sigma)
    _close(mu_seen.grad, d_mu)
    _close(sigma_seen.grad, d_sigma)
    _close(model.critic.sigma_bar, sigma_bar)
    logged = model.logger.name_to_value
    for i, value in enumerate(sigma_bar.tolist()):
        assert logged[f"train/running_sigma_{i}"] == pytest.approx(value, rel=1e-5)
    assert logged["train/td_clip_fraction"] == pytest.approx(clipped.double().mean().item())
    assert logged["train/critic_loss"] == pytest.approx(nll.item(), rel=1e-5)
    if loss is not None:
        assert logged["train/critic_objective"] == pytest.approx(loss.item(), rel=1e-5)
    return sigma_bar, clipped


@pytest.mark.parametrize("variant", ["v1", "t"])
def test_critic_steps_match_closed_form(variant, monkeypatch):
    """Three critic steps: loss, d/dmu and d/dsigma, the bound, and the sigma EMA (rate tau_b, not tau) each time."""
    tau_b = 0.3
    model = _model(variant, tau_b=tau_b, learning_rate=0.05)
    _fix_draw(model, monkeypatch)
    sigma_bar = None
    any_clipped = th.zeros((), dtype=th.bool)
    any_free = th.zeros((), dtype=th.bool)
    for step in range(3):
        sigma_bar, clipped = _critic_step(model, _batch(seed=step), variant, sigma_bar, tau_b)
        any_clipped |= clipped.any()
        any_free |= (~clipped).any()
    assert any_clipped and any_free  # both branches of the bound were exercised
    assert model.critic.n_critics == {"v1": 1, "t": 2}[variant]


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize("risk_coef", [0.0, 0.7])
def test_actor_and_alpha_gradients_match_closed_form(variant, risk_coef, monkeypatch):
    """Actor loss mean[alpha log pi - min_i (mu_i - k sigma_i)] (k = risk_coef; 0 the papers') through the step's
    updated critic; alpha loss -log alpha (log pi + H)."""
    target_entropy = -1.3
    model = _model(variant, policy_delay=1, ent_coef=f"auto_{ALPHA}", target_entropy=target_entropy, risk_coef=risk_coef)
    _fix_draw(model, monkeypatch)
    batch = _batch()
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: batch)
    actor_before = _actor_params(model.actor)
    _, eps_pi = _policy_draws(2)  # the target policy draws first, then the online policy
    th.manual_seed(SEED)
    model.train(gradient_steps=1, batch_size=BATCH)

    # the actor loss reads the critic after this step's critic update; the actor step does not change it
    critic = _critic_params(model.critic)
    leaves = [p.clone().requires_grad_(True) for p in actor_before]
    action, log_prob = _actor(leaves, batch.observations, eps_pi, variant)
    mu_pi, sigma_pi = _critic(critic, batch.observations, action, variant)
    actor_loss = (ALPHA * log_prob - (mu_pi - risk_coef * sigma_pi).min(dim=1).values).mean()
    expected = th.autograd.grad(actor_loss, leaves)
    actor = model.actor
    actual = [p.grad for p in (actor.mu.weight, actor.mu.bias, actor.log_std.weight, actor.log_std.bias)]
    for a, e in zip(actual, expected, strict=True):
        _close(a, e)
    assert model.logger.name_to_value["train/actor_loss"] == pytest.approx(actor_loss.item(), rel=1e-5)
    # d/dlog(alpha) of -log(alpha) (sg(log pi) + target_entropy), batch mean
    _close(model.log_ent_coef.grad, -(log_prob.detach() + target_entropy).mean().reshape(1))


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize("target_entropy", [3.0, -20.0])
def test_alpha_step_moves_toward_the_target_entropy(variant, target_entropy, monkeypatch):
    """Entropy below target (3 > 2 log 2, the most a 2-d squashed policy has) raises alpha; far above it lowers alpha."""
    model = _model(variant, policy_delay=1, ent_coef=f"auto_{ALPHA}", target_entropy=target_entropy)
    _fix_draw(model, monkeypatch)
    batch = _batch()
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: batch)
    _, eps_pi = _policy_draws(2)
    _, log_prob = _actor(_actor_params(model.actor), batch.observations, eps_pi, variant)
    entropy = -log_prob.mean().item()
    assert (entropy < target_entropy) == (target_entropy > 0)  # the premise of each case
    th.manual_seed(SEED)
    model.train(gradient_steps=1, batch_size=BATCH)
    alpha = math.exp(model.log_ent_coef.item())
    assert (alpha > ALPHA) == (entropy < target_entropy) and alpha != ALPHA


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize(("env_steps", "target_entropy"), [(50, -1.3), (100, -1.3), (250, -2.8), (400, -4.3), (10**6, -4.3)])
def test_alpha_loss_reads_the_target_entropy_of_the_env_step(variant, env_steps, target_entropy, monkeypatch):
    """target_entropy -1.3 -> final -4.3 over env steps 100-400: the alpha gradient uses the target at the model's step."""
    model = _model(
        variant,
        policy_delay=1,
        ent_coef=f"auto_{ALPHA}",
        target_entropy=-1.3,
        target_entropy_final=-4.3,
        target_entropy_decay=(100, 400),
    )
    _fix_draw(model, monkeypatch)
    batch = _batch()
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: batch)
    model.num_timesteps = env_steps  # SB3's env-step counter, not a time
    _, eps_pi = _policy_draws(2)
    _, log_prob = _actor(_actor_params(model.actor), batch.observations, eps_pi, variant)
    th.manual_seed(SEED)
    model.train(gradient_steps=1, batch_size=BATCH)
    _close(model.log_ent_coef.grad, -(log_prob.detach() + target_entropy).mean().reshape(1))
    assert model.logger.name_to_value["train/target_entropy"] == pytest.approx(target_entropy)


@pytest.mark.parametrize("variant", ["v1", "t"])
def test_actor_step_raises_min_q(variant, monkeypatch):
    """With alpha = 0 one actor step moves the reparameterised actions up the smaller critic mean."""
    model = _model(variant, policy_delay=1, ent_coef=0.0, learning_rate=1e-3)
    _fix_draw(model, monkeypatch)
    batch = _batch()
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: batch)
    actor_before = _actor_params(model.actor)
    _, eps_pi = _policy_draws(2)
    th.manual_seed(SEED)
    model.train(gradient_steps=1, batch_size=BATCH)
    critic = _critic_params(model.critic)

    def min_q(params: list[th.Tensor]) -> float:
        action, _ = _actor(params, batch.observations, eps_pi, variant)
        return _critic(critic, batch.observations, action, variant)[0].min(dim=1).values.mean().item()

    assert min_q(_actor_params(model.actor)) > min_q(actor_before)


@pytest.mark.parametrize("variant", ["v1", "t"])
def test_risk_averse_actor_step_lowers_the_critic_std(variant, monkeypatch):
    """With alpha = 0 and a large risk_coef the actor step follows -sigma: the critic's std at the policy's actions falls
    where the risk-neutral step (same batch, same draws) raises min mu."""
    stds = {}
    for risk_coef in (0.0, 50.0):
        model = _model(variant, policy_delay=1, ent_coef=0.0, learning_rate=1e-3, risk_coef=risk_coef)
        _fix_draw(model, monkeypatch)
        batch = _batch()
        monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, _b=batch, **kwargs: _b)
        actor_before = _actor_params(model.actor)
        _, eps_pi = _policy_draws(2)
        th.manual_seed(SEED)
        model.train(gradient_steps=1, batch_size=BATCH)
        critic = _critic_params(model.critic)

        def std(params: list[th.Tensor], _params=critic, _eps=eps_pi, _obs=batch.observations) -> float:
            action, _ = _actor(params, _obs, _eps, variant)
            return _critic(_params, _obs, action, variant)[1].mean().item()

        stds[risk_coef] = std(_actor_params(model.actor)) - std(actor_before)
    assert stds[50.0] < 0.0
    assert stds[50.0] < stds[0.0]


@pytest.mark.parametrize("value", [-0.5, float("nan"), "high"])
def test_risk_coef_must_be_a_nonnegative_float(value):
    with pytest.raises(ValueError, match="risk_coef"):
        _model("v1", risk_coef=value)


def test_risk_coef_given_at_load_is_checked_and_used(tmp_path):
    """SB3's load sets attributes without __init__ (``--resume --hyperparams risk_coef:...``): checked there too."""
    model = _model("v1")
    model.save(tmp_path / "m.zip")
    assert DSAC.load(tmp_path / "m.zip", risk_coef=1.5).risk_coef == 1.5
    with pytest.raises(ValueError, match="risk_coef"):
        DSAC.load(tmp_path / "m.zip", risk_coef=-1.0)


@pytest.mark.parametrize("variant", ["v1", "t"])
def test_bandit_critic_mean_converges_to_the_reward(variant):
    """One-step episodes paying r: Q(s, a) = r exactly; the std of this deterministic return falls to its floor."""
    reward = 3.0
    model = DSAC(
        "MlpPolicy",
        ConstantRewardBandit(reward),
        variant=variant,
        learning_rate=5e-3,
        learning_starts=64,
        batch_size=64,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
    )
    model.learn(64 + 300)
    assert model._n_updates == 300
    g = th.Generator().manual_seed(0)
    obs, actions = th.rand(256, 3, generator=g) * 2 - 1, th.rand(256, 2, generator=g) * 2 - 1
    with th.no_grad():
        mu, sigma = model.critic(obs, actions)
    assert (mu - reward).abs().mean().item() < 0.03 * reward
    assert (mu - reward).abs().max().item() < 0.1 * reward
    if variant == "v1":  # log sigma is bounded below by -0.1
        assert sigma.mean().item() == pytest.approx(math.exp(CRITIC_LOG_STD[0]), rel=0.02)
    else:
        assert sigma.mean().item() < 0.05 * reward


@pytest.mark.parametrize("variant", ["v1", "t"])
def test_reward_scale_scales_what_the_critic_learns_not_the_returns(variant):
    """reward_scale c: the buffer holds c r, the target of a terminal step is c r, Monitor's returns stay r."""
    reward, scale = 2.0, 0.1
    model = DSAC(
        "MlpPolicy",
        ConstantRewardBandit(reward),
        variant=variant,
        reward_scale=scale,
        learning_starts=40,
        policy_kwargs=dict(net_arch=[8]),
        seed=0,
    )
    model.learn(40)
    stored = model.replay_buffer.rewards[: model.replay_buffer.size()]
    np.testing.assert_array_equal(stored, np.float32(scale) * np.float32(reward))
    assert [ep["r"] for ep in model.ep_info_buffer] == [reward] * len(model.ep_info_buffer)
    assert len(model.ep_info_buffer) == 40
    data = model.replay_buffer.sample(16)
    assert bool(data.dones.all())
    y_z, y_q = model._targets(data, th.tensor(0.5))
    _close(y_z, th.full((16, 1), scale * reward))
    _close(y_q, th.full((16, 1), scale * reward))


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "big"])
def test_reward_scale_must_be_positive(value):
    with pytest.raises(ValueError, match="reward_scale"):
        DSAC("MlpPolicy", ConstantRewardBandit(), reward_scale=value)


def test_smooth_log_std_bound_divides_by_the_larger_bound():
    """The authors' bound scales x by d = max(|low|, high): d = 5 for the actor's (-5, 1), d = 4 for the critic's."""
    x = th.tensor([-40.0, -3.0, -0.5, 0.0, 0.7, 2.0, 40.0], dtype=th.float64)
    for low, high in ((-5.0, 1.0), (-0.1, 4.0)):
        d = max(-low, high)
        expected = [(high if v >= 0 else -low) * math.tanh(v / d) for v in x.tolist()]
        np.testing.assert_allclose(smooth_bound(x, low, high).numpy(), expected, rtol=1e-12, atol=0)
    # the actor's raw -0.5 stays about -0.5 (slope 1 below zero), not 5 tanh(-0.5) = -2.31
    assert smooth_bound(th.tensor(-0.5), -5.0, 1.0).item() == pytest.approx(5 * math.tanh(-0.1))


def test_v1_networks_apply_the_smooth_bounds():
    """Raw head outputs set through the biases come out of both v1 nets as exp/bounded values of the closed form."""
    model = DSAC("MlpPolicy", ConstantRewardBandit(), variant="v1", policy_kwargs=dict(net_arch=[]), seed=0)
    raw = th.tensor([-0.5, 2.0])
    with th.no_grad():
        model.actor.log_std.weight.zero_()
        model.actor.log_std.bias.copy_(raw)
        layer = model.critic.q_networks[0][0]
        layer.weight.zero_()
        layer.bias.copy_(th.tensor([0.0, -0.5]))
    obs = th.zeros(1, 3)
    _, log_std = model.actor.dist_params_from_features(model.actor.features(obs))
    expected = [5 * math.tanh(-0.5 / 5), 1 * math.tanh(2.0 / 5)]
    np.testing.assert_allclose(log_std[0].detach().numpy(), expected, rtol=1e-6)
    _, sigma = model.critic(obs, th.zeros(1, 2))
    assert sigma.item() == pytest.approx(math.exp(0.1 * math.tanh(-0.5 / 4)), rel=1e-6)
