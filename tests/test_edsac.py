"""E-DSAC: the encoder is trained by the critic loss only, its target moves once by tau, and saves are complete."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_edsac import DSAC, EDSAC, ESCExtractor, FixedPermutationExtractor
from sb3_edsac.edsac import EDSACPolicy
from sb3_edsac.encoders.esc import PAPER_NET_ARCH
from sb3_edsac.toy_envs import SetToyEnv

SMALL = dict(net_arch=[32, 32], features_extractor_kwargs=dict(net_arch=[32, 32]))


def _env(n_envs: int = 1):
    return make_vec_env(SetToyEnv, n_envs=n_envs, seed=0, env_kwargs=dict(n_max=6, d1=3, d2=2, max_steps=10))


def _encoder(model) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.critic.features_extractor.parameters()]


def _same(a: list[th.Tensor], b: list[th.Tensor]) -> bool:
    return all(th.equal(x, y) for x, y in zip(a, b, strict=True))


def test_defaults_follow_table_ii():
    model = EDSAC("MultiInputPolicy", _env())
    assert model.variant == "v1" and model.batch_size == 256 and model.gamma == 0.99
    assert model.tau == 0.001 and model.policy_delay == 2 and model.target_entropy == -2.0
    assert model.reward_scale == 1.0  # Table II has none; the zoo configs set the driving task's
    assert isinstance(model.policy, EDSACPolicy) and model.policy.share_features_extractor
    assert isinstance(model.critic.features_extractor, ESCExtractor)
    assert model.critic.features_extractor is model.actor.features_extractor
    assert model.lr_schedules["critic"](1.0) == pytest.approx(8e-5) and model.lr_schedules["critic"](0.0) == pytest.approx(
        4e-5
    )
    assert model.lr_schedules["encoder"] is model.lr_schedules["critic"]
    assert model.lr_schedules["actor"](1.0) == pytest.approx(5e-5) and model.lr_schedules["actor"](0.0) == pytest.approx(4e-5)
    assert model.lr_schedules["ent_coef"](1.0) == pytest.approx(1e-4)
    assert [m.out_features for m in model.actor.latent_pi if isinstance(m, th.nn.Linear)] == list(PAPER_NET_ARCH)
    assert isinstance(model.actor.latent_pi[1], th.nn.GELU)
    # the encoder is in the critic optimizer (its own group), never in the actor's
    encoder_ids = {id(p) for p in model.critic.features_extractor.parameters()}
    actor_ids = {id(p) for g in model.actor.optimizer.param_groups for p in g["params"]}
    critic_groups = {g["name"]: {id(p) for p in g["params"]} for g in model.critic.optimizer.param_groups}
    assert not encoder_ids & actor_ids and critic_groups["encoder"] == encoder_ids


def test_reward_scale_scales_the_stored_rewards_not_the_returns():
    """Each 10-step episode's stored rewards sum to reward_scale times its Monitor return."""
    scale = 0.05
    model = EDSAC("MultiInputPolicy", _env(), reward_scale=scale, learning_starts=50, policy_kwargs=SMALL, seed=0)
    model.learn(50)
    stored = model.replay_buffer.rewards[:50, 0].reshape(5, 10).sum(axis=1)
    returns = np.array([ep["r"] for ep in model.ep_info_buffer])
    assert len(returns) == 5 and np.all(returns < 0)
    np.testing.assert_allclose(stored, scale * returns, rtol=1e-5, atol=1e-6)


def test_mlp_policy_is_refused():
    with pytest.raises(ValueError, match="MlpPolicy"):
        EDSAC("MlpPolicy", _env())


@pytest.mark.parametrize("variant", ["v1", "t"])
@pytest.mark.parametrize("updated", ["actor", "critic"])
def test_only_the_critic_loss_trains_the_encoder(updated, variant):
    """Rate 0 for the other network: an actor-only update leaves the encoder unchanged, a critic update moves it."""
    frozen = {"actor": "critic_learning_rate", "critic": "actor_learning_rate"}[updated]
    model = EDSAC(
        "MultiInputPolicy",
        _env(),
        variant=variant,
        learning_rate=1e-3,
        learning_starts=20,
        policy_kwargs=SMALL,
        seed=0,
        **{frozen: 0.0},
    )
    model.learn(20)
    encoder, actor = _encoder(model), [p.detach().clone() for p in model.actor.latent_pi.parameters()]
    model.learn(20, reset_num_timesteps=False)
    assert _same(encoder, _encoder(model)) == (updated == "actor")
    assert _same(actor, [p.detach() for p in model.actor.latent_pi.parameters()]) == (updated == "critic")


def test_target_encoder_moves_by_tau_once():
    model = EDSAC("MultiInputPolicy", _env(), learning_rate=1e-3, tau=0.1, learning_starts=10, policy_kwargs=SMALL, seed=0)
    assert model.actor_target.features_extractor is model.critic_target.features_extractor
    model.learn(11)  # _n_updates = 1: no target update yet
    target_before = [p.detach().clone() for p in model.critic_target.features_extractor.parameters()]
    model.learn(1, reset_num_timesteps=False)  # _n_updates = 2: critic step, then one Polyak update
    online = _encoder(model)
    target_after = [p.detach() for p in model.critic_target.features_extractor.parameters()]
    for before, after, on in zip(target_before, target_after, online, strict=True):
        assert th.allclose(after, 0.9 * before + 0.1 * on, atol=1e-7)
    assert not _same(target_before, [t.clone() for t in target_after])


def test_variant_t_and_nearest_k_policy_reads_only_the_k_nearest_rows():
    """E-DSAC (M = 3) on DSAC-T, trained: moving a vehicle outside the 3 nearest leaves the action unchanged."""
    kwargs = dict(SMALL, features_extractor_kwargs=dict(net_arch=[16], nearest_k=3))
    model = EDSAC("MultiInputPolicy", _env(2), variant="t", learning_starts=20, policy_kwargs=kwargs, seed=0)
    model.learn(60)
    assert model.critic.n_critics == 2
    near = [[0.1, -0.2, 0.3], [-0.4, 0.1, -0.5], [0.2, 0.4, 0.9]]
    far = [[5.0, 5.0, 0.1], [-6.0, 4.0, -0.3], [7.0, -7.0, 0.5]]

    def act(rows: list[list[float]]) -> np.ndarray:
        obs = {
            "vehicles": np.array([rows], np.float32),
            "mask": np.ones((1, 6), np.float32),
            "ego": np.array([[0.3, -0.1]], np.float32),
        }
        return model.predict(obs, deterministic=True)[0]

    base = act(near + far)
    np.testing.assert_array_equal(act(near + far[:2] + [[9.0, 9.0, -0.8]]), base)
    assert not np.array_equal(act([[0.1, -0.2, -0.9], *near[1:], *far]), base)  # a near row does count


@pytest.mark.parametrize("extractor", [ESCExtractor, FixedPermutationExtractor])
def test_dsac_with_set_extractors_through_policy_kwargs(extractor):
    """DSAC + FixedPermutationExtractor is the paper's DSAC baseline; DSAC + shared ESC is E-DSAC's training rule."""
    kwargs = dict(net_arch=[32], features_extractor_class=extractor, share_features_extractor=True)
    if extractor is ESCExtractor:
        kwargs["features_extractor_kwargs"] = dict(net_arch=[16])
    model = DSAC("MultiInputPolicy", _env(), variant="v1", learning_starts=20, policy_kwargs=kwargs, seed=0)
    model.learn(50)
    assert isinstance(model.critic.features_extractor, extractor)
    assert model.actor.detach_features


def test_unshared_encoders_are_trained_by_their_own_losses():
    kwargs = dict(SMALL, share_features_extractor=False)
    model = EDSAC("MultiInputPolicy", _env(), learning_rate=1e-3, learning_starts=10, policy_kwargs=kwargs, seed=0)
    assert model.actor.features_extractor is not model.critic.features_extractor
    actor_enc = [p.detach().clone() for p in model.actor.features_extractor.parameters()]
    critic_enc = _encoder(model)
    model.learn(40)
    assert not _same(actor_enc, [p.detach() for p in model.actor.features_extractor.parameters()])
    assert not _same(critic_enc, _encoder(model))


def test_save_load_round_trip_includes_the_encoder(tmp_path):
    model = EDSAC("MultiInputPolicy", _env(), learning_rate=1e-3, learning_starts=20, policy_kwargs=SMALL, seed=0)
    model.learn(60)
    obs = model.get_env().reset()
    actions = model.predict(obs, deterministic=True)[0]
    model.save(tmp_path / "edsac.zip")
    loaded = EDSAC.load(tmp_path / "edsac.zip", env=_env())
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    assert _same(_encoder(model), _encoder(loaded))
    assert loaded.critic.features_extractor is loaded.actor.features_extractor  # sharing survives loading
    assert loaded.actor_target.features_extractor is loaded.critic_target.features_extractor
    assert _same(
        [p.detach() for p in model.critic_target.features_extractor.parameters()],
        [p.detach() for p in loaded.critic_target.features_extractor.parameters()],
    )
    loaded.learn(20)  # keeps training
    policy_path = tmp_path / "policy.pth"
    model.policy.save(policy_path)
    policy = EDSACPolicy.load(policy_path)
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], actions)
