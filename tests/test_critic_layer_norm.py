"""``critic_layer_norm``: a LayerNorm after each hidden Linear of the critics, nothing else changed."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from helpers import ConstantRewardBandit
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn

from sb3_edsac import DSAC
from sb3_edsac.dsac.policies import critic_mlp


def _model(layer_norm: bool, **kwargs) -> DSAC:
    return DSAC(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=20,
        policy_kwargs=dict(net_arch=[16, 16], critic_layer_norm=layer_norm),
        seed=1,
        **kwargs,
    )


def _critic_outputs(model: DSAC) -> th.Tensor:
    gen = th.Generator().manual_seed(0)
    obs, actions = th.randn(8, 3, generator=gen), th.rand(8, 1, generator=gen) * 2 - 1
    with th.no_grad():
        return th.cat(model.critic(obs, actions), dim=1)


@pytest.mark.parametrize("layer_norm", [True, False])
def test_hidden_layers_are_normalised_before_the_activation(layer_norm):
    """With the LayerNorm right after each hidden Linear, scaling that Linear (weights and bias) by 3 changes nothing.

    Without it (the control) the same scaling changes the critic; a LayerNorm after the activation, or none, would too.
    """
    model = _model(layer_norm)
    before = _critic_outputs(model)
    with th.no_grad():
        hidden = [m for m in model.critic.q_networks[0] if isinstance(m, nn.Linear)][:-1]
        assert len(hidden) == 2
        for layer in hidden:
            layer.weight.mul_(3.0)
            layer.bias.mul_(3.0)
    after = _critic_outputs(model)
    if layer_norm:
        th.testing.assert_close(after, before, rtol=1e-4, atol=1e-5)
    else:
        assert not th.allclose(after[:, 0], before[:, 0], rtol=1e-3, atol=1e-3)


def test_only_the_critics_get_layer_norm_and_the_targets_follow_them():
    """Critic and target critic have one LayerNorm per hidden layer, the actor none; the targets average its weights."""
    model = _model(True, tau=0.5, train_freq=1, gradient_steps=1, policy_delay=1)

    def norms(module: nn.Module) -> list[nn.LayerNorm]:
        return [m for m in module.modules() if isinstance(m, nn.LayerNorm)]

    assert len(norms(model.critic)) == len(norms(model.critic_target)) == 2 * model.critic.n_critics
    assert norms(model.actor) == [] and norms(model.actor_target) == []
    online, target = norms(model.critic)[0], norms(model.critic_target)[0]
    model.learn(40)
    # Polyak with tau 0.5 after every update: the target's gain sits strictly between its start (1) and the online one.
    assert not th.allclose(online.weight, th.ones_like(online.weight))
    gap_online = (online.weight - 1.0).abs().sum()
    gap_target = (target.weight - 1.0).abs().sum()
    assert 0 < gap_target < gap_online


def test_round_trip_keeps_the_layer_norm(tmp_path):
    model = _model(True, variant="t")
    model.learn(40)
    model.save(tmp_path / "m.zip")
    loaded = DSAC.load(tmp_path / "m.zip")
    assert loaded.policy.critic.layer_norm and loaded.policy.critic_target.layer_norm
    th.testing.assert_close(_critic_outputs(loaded), _critic_outputs(model), rtol=0, atol=0)


def test_default_critic_is_create_mlp_so_saved_models_load():
    """Off (the default) the critic is SB3's create_mlp layer for layer: the state_dict keys of older saves."""
    model = DSAC("MlpPolicy", ConstantRewardBandit(), policy_kwargs=dict(net_arch=[8, 8]), seed=0)
    reference = nn.Sequential(*create_mlp(3 + 2, 2, [8, 8], nn.GELU))
    assert list(model.critic.q_networks[0].state_dict()) == list(reference.state_dict())
    assert not model.critic.layer_norm
    with_norm = critic_mlp(5, 2, [8, 8], nn.GELU, layer_norm=True)
    assert [type(m) for m in with_norm] == [nn.Linear, nn.LayerNorm, nn.GELU] * 2 + [nn.Linear]
    x = th.randn(4, 5) * 100.0
    h = with_norm[1](with_norm[0](x))  # the first hidden layer's normalised pre-activations: mean 0, std 1 per row
    np.testing.assert_allclose(h.mean(dim=1).detach().numpy(), 0.0, atol=1e-5)
    np.testing.assert_allclose(h.std(dim=1, unbiased=False).detach().numpy(), 1.0, atol=1e-3)


def test_a_non_boolean_flag_is_refused_by_name():
    with pytest.raises(TypeError, match="critic_layer_norm='yes'"):
        DSAC("MlpPolicy", ConstantRewardBandit(), policy_kwargs=dict(critic_layer_norm="yes"))
