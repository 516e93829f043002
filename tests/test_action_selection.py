"""Critic-guided action selection: the deterministic action among the candidates, the critic's best one taken,
pessimism in critic standard deviations, the minimum over twin critics, reproducible draws, clear errors.

The critics are given hand-set output layers (a real ``nn.Linear`` reading only the action) so the best candidate
is known in closed form; the selection code runs unchanged on them.
"""

from __future__ import annotations

from pathlib import Path

import edsac_envs  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
import torch as th
from helpers import set_action_critics
from stable_baselines3 import SAC

from sb3_edsac import DSAC, EDSAC
from sb3_edsac.dsac.action_selection import CriticGuidedPolicy, CriticSelection
from sb3_edsac.harness.evaluation.cli import main
from sb3_edsac.harness.evaluation.policies import critic_guided, make_policy


def _model(variant: str = "v1") -> DSAC:
    return DSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[16, 16]), variant=variant, seed=3)


def _observations(n: int = 6) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1.0, 1.0, size=(n, 3)).astype(np.float32)


def _scaled(model: DSAC, actions: np.ndarray) -> np.ndarray:
    return model.policy.scale_action(np.asarray(actions, dtype=np.float32))


def test_one_candidate_is_the_models_deterministic_action():
    model = _model()
    obs = _observations()
    expected, _ = model.predict(obs, deterministic=True)
    got, _ = CriticGuidedPolicy(model, n_candidates=1).predict(obs)
    np.testing.assert_array_equal(got, expected)
    single, _ = CriticGuidedPolicy(model, n_candidates=1).predict(obs[0])
    # against the model's own single-observation predict: a batch of one may round differently from a row of a batch
    np.testing.assert_array_equal(single, model.predict(obs[0], deterministic=True)[0])
    # with more candidates the deterministic action is always the first of them (then the actor's draws)
    obs_t, _ = model.policy.obs_to_tensor(obs)
    candidates = CriticGuidedPolicy(model, n_candidates=8).candidates(obs_t).numpy()
    np.testing.assert_allclose(candidates[:, 0], _scaled(model, expected), rtol=0, atol=1e-6)
    assert np.all(np.abs(candidates[:, 1:] - candidates[:, :1]) > 0)


@pytest.mark.parametrize("slope", [1.0, -1.0])
def test_the_critics_best_candidate_is_taken(slope):
    """mu = slope * a: the choice lies on the critic's side of the actor's deterministic action, never the other.

    An argmin, a flipped score or a missing deterministic candidate would put it on the wrong side.
    """
    model = _model()
    set_action_critics(model, [(slope, 0.0)])
    obs = _observations()
    deterministic, _ = model.predict(obs, deterministic=True)
    chosen, _ = CriticGuidedPolicy(model, n_candidates=64).predict(obs)
    gain = slope * (_scaled(model, chosen) - _scaled(model, deterministic))
    assert np.all(gain > 0.0)
    assert np.all(np.abs(_scaled(model, chosen)) <= 1.0)


def test_risk_coef_prices_the_critics_spread():
    """mu = a and sigma = softplus(3 a) growing with a (DSAC-T's std head): risk 0 takes the largest a, risk 10 the
    smallest (a flipped or missing risk term takes the largest in both)."""
    model = _model("t")
    set_action_critics(model, [(1.0, 3.0), (1.0, 3.0)])
    obs = _observations()
    deterministic = _scaled(model, model.predict(obs, deterministic=True)[0])
    neutral = _scaled(model, CriticGuidedPolicy(model, 64, risk_coef=0.0).predict(obs)[0])
    averse = _scaled(model, CriticGuidedPolicy(model, 64, risk_coef=10.0).predict(obs)[0])
    assert np.all(averse < deterministic) and np.all(deterministic < neutral)


def test_twin_critics_score_by_their_minimum():
    """DSAC-T's two critics, mu_1 = a and mu_2 = -a: min_i mu_i = -|a| picks the candidate nearest 0 (a max over the
    critics would pick the farthest)."""
    model = _model("t")
    set_action_critics(model, [(1.0, 0.0), (-1.0, 0.0)])
    guided = CriticGuidedPolicy(model, 32, seed=5)
    obs = _observations()
    obs_t, _ = model.policy.obs_to_tensor(obs)
    candidates = guided.candidates(obs_t)[..., 0].numpy()  # (batch, 32), the draws of seed 5
    guided.reseed(5)
    chosen = _scaled(model, guided.predict(obs)[0])[:, 0]
    nearest = candidates[np.arange(len(obs)), np.abs(candidates).argmin(axis=1)]
    np.testing.assert_allclose(chosen, nearest, rtol=0, atol=1e-6)
    assert np.all(np.abs(chosen) <= np.abs(candidates[:, 0]))  # at least as near as the deterministic action


def test_spread_scales_the_draws_around_the_actors_mean():
    """The pre-squash deviations of the draws are ``spread`` times the actor's: same seed, three times as far."""
    model = _model()
    obs_t, _ = model.policy.obs_to_tensor(_observations())
    narrow = CriticGuidedPolicy(model, 8, seed=2).candidates(obs_t).double()
    wide = CriticGuidedPolicy(model, 8, seed=2, spread=3.0).candidates(obs_t).double()
    mean = th.atanh(narrow[:, :1])
    np.testing.assert_allclose(
        (th.atanh(wide[:, 1:]) - mean).numpy(), 3.0 * (th.atanh(narrow[:, 1:]) - mean).numpy(), atol=2e-4
    )


def test_the_danger_gate_keeps_the_actors_action_where_it_scores_well():
    """mu = a + 10 (the deterministic action scores about 10): a gate below that keeps it, a gate above it chooses
    as the ungated selection does (a gate that compared the wrong way round would do the opposite)."""
    model = _model()
    set_action_critics(model, [(1.0, 0.0)])
    with th.no_grad():
        model.policy.critic.q_networks[0].bias[0] = 10.0
    obs = _observations()
    deterministic, _ = model.predict(obs, deterministic=True)
    ungated, _ = CriticGuidedPolicy(model, 16).predict(obs)
    kept, _ = CriticGuidedPolicy(model, 16, danger_below=5.0).predict(obs)
    chosen, _ = CriticGuidedPolicy(model, 16, danger_below=15.0).predict(obs)
    np.testing.assert_array_equal(kept, deterministic)
    np.testing.assert_array_equal(chosen, ungated)
    assert not np.array_equal(ungated, deterministic)


def test_draws_restart_with_the_episode_seed():
    """The protocol's adapter reseeds the candidates at every episode: the same seed gives the same actions."""
    model = _model()
    set_action_critics(model, [(1.0, 0.0)])
    env = gym.make("Pendulum-v1")
    adapter = make_policy(CriticGuidedPolicy(model, 8), env)
    obs = _observations(1)[0]

    def episode(seed: int) -> np.ndarray:
        adapter.reset(seed)
        return np.stack([adapter.act(obs) for _ in range(5)])

    first, again, other = episode(11), episode(11), episode(12)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    env.close()


def test_bad_settings_are_refused_by_name():
    model = _model()
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="n_candidates"):
            CriticGuidedPolicy(model, bad)
    with pytest.raises(ValueError, match="risk_coef"):
        CriticGuidedPolicy(model, 4, risk_coef=-1.0)
    with pytest.raises(ValueError, match="risk_coef with n_candidates=1"):
        CriticSelection(1, 2.0)
    with pytest.raises(ValueError, match="spread, danger_below with n_candidates=1"):
        CriticSelection(1, spread=2.0, danger_below=0.0)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="spread"):
            CriticGuidedPolicy(model, 4, spread=bad)
    with pytest.raises(ValueError, match="danger_below"):
        CriticGuidedPolicy(model, 4, danger_below=float("inf"))
    with pytest.raises(ValueError, match="deterministic=False"):
        CriticGuidedPolicy(model, 4).predict(_observations(), deterministic=False)
    with pytest.raises(TypeError, match="DSAC"):
        CriticGuidedPolicy(SAC("MlpPolicy", "Pendulum-v1"), 4)
    assert critic_guided("rule", CriticSelection(8)) == "rule"  # the rule-based drivers have no critic: unchanged


@pytest.fixture(scope="module")
def edsac_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    env = gym.make("edsac/Highway-v0")
    path = tmp_path_factory.mktemp("model") / "edsac_tiny.zip"
    small = {"net_arch": [16], "features_extractor_kwargs": {"net_arch": [16]}}
    EDSAC("MultiInputPolicy", env, seed=0, policy_kwargs=small).save(path)
    env.close()
    return path


def test_evaluate_cli_with_critic_candidates(edsac_zip: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """E-DSAC's dict observations through the encoder, the summary saying what chose the actions, bad flags refused."""
    out = tmp_path / "eval"
    args = ["--policy", f"edsac={edsac_zip}", "--episodes", "1", "--duration", "1", "--no-plots", "--quiet"]
    flags = ["--critic-candidates", "4", "--critic-risk", "1", "--critic-spread", "2", "--critic-danger-below", "30"]
    assert main([*args, *flags, "--out", str(out)]) == 0
    summary = (out / "summary.md").read_text()
    assert "the best of 4 actions" in summary and "mu_i - 1 sigma_i" in summary
    assert "std x 2" in summary and "scores below 30" in summary
    assert "| metric | edsac |" in summary  # the label the user gave, not the wrapper's class name
    assert main([*args, "--critic-risk", "1", "--out", str(tmp_path / "bad")]) == 2
    assert "n_candidates=1" in capsys.readouterr().err


def test_edsac_one_encoder_pass_gives_the_same_choice(edsac_zip: Path) -> None:
    """E-DSAC's actor reads the critic's encoder, so predict computes it once: the same action as the two-pass path
    (candidates and scores each encoding the observation)."""
    model = EDSAC.load(edsac_zip, device="cpu")
    env = gym.make("edsac/Highway-v0")
    obs, _ = env.reset(seed=4)
    env.close()
    guided = CriticGuidedPolicy(model, 16, risk_coef=1.0, seed=9)
    assert model.policy.actor.features_extractor is model.policy.critic.features_extractor
    chosen, _ = guided.predict(obs)
    guided.reseed(9)
    obs_t, _ = model.policy.obs_to_tensor(obs)
    actions = guided.candidates(obs_t)
    best = actions[0, guided.scores(obs_t, actions)[0].argmax()].numpy()
    np.testing.assert_allclose(chosen, model.policy.unscale_action(best[None])[0], rtol=0, atol=1e-6)
