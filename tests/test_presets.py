"""E-SAC, E-TD3, E-DDPG: SB3 algorithms with the ESC extractor via policy_kwargs; learn, save/load, defaults."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG, SAC, TD3
from torch import nn

from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor
from sb3_edsac.presets import EDDPG, ESAC, ETD3, PAPER_NET_ARCH, esc_policy_kwargs
from sb3_edsac.toy_envs import SetToyEnv

ALGOS = [(ESAC, SAC), (ETD3, TD3), (EDDPG, DDPG)]
# Small nets keep the learning tests fast; the paper's defaults are checked without training below.
SMALL = {"net_arch": [16, 16], "features_extractor_kwargs": {"net_arch": (16,)}}


def _params(module: nn.Module) -> list[th.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_learn_and_save_load_round_trip(cls, base, tmp_path):
    env = SetToyEnv(n_max=4, d1=3, d2=2)
    model = cls("MultiInputPolicy", env, policy_kwargs=SMALL, learning_starts=50, batch_size=16, seed=0)
    assert isinstance(model, base)
    assert isinstance(model.actor.features_extractor, ESCExtractor)
    before = _params(model.actor.features_extractor)
    model.learn(300)
    after = _params(model.actor.features_extractor)
    assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))  # the encoder was trained

    obs = [env.reset(seed=s)[0] for s in range(5)]
    batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
    actions, _ = model.predict(batch, deterministic=True)
    model.save(tmp_path / "model.zip")
    for loader in (cls, base):  # ESAC.load and plain SAC.load both restore the ESC policy
        loaded = loader.load(tmp_path / "model.zip", env=env)
        assert type(loaded) is cls or loader is base
        assert isinstance(loaded.actor.features_extractor, ESCExtractor)
        np.testing.assert_array_equal(loaded.predict(batch, deterministic=True)[0], actions)
        for a, b in zip(model.policy.state_dict().values(), loaded.policy.state_dict().values(), strict=True):
            assert th.equal(a, b)


@pytest.mark.parametrize(("cls", "base"), ALGOS)
def test_paper_defaults(cls, base):
    model = cls("MultiInputPolicy", SetToyEnv(n_max=4, d1=3, d2=2))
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
    # SB3's default (and ours): actor and critic each own an encoder, trained by their own loss.
    assert model.actor.features_extractor is not model.critic.features_extractor


def test_sb3_share_features_extractor_semantics_as_documented():
    # presets.py documents that SB3's shared extractor is trained by the actor loss (SAC: excluded from the critic
    # optimizer), unlike E-DSAC's critic-trained encoder. Check the claim against the installed SB3.
    model = ESAC("MultiInputPolicy", SetToyEnv(), policy_kwargs={**SMALL, "share_features_extractor": True})
    shared = model.actor.features_extractor
    assert model.critic.features_extractor is shared
    critic_params = {id(p) for group in model.critic.optimizer.param_groups for p in group["params"]}
    actor_params = {id(p) for group in model.actor.optimizer.param_groups for p in group["params"]}
    assert all(id(p) not in critic_params and id(p) in actor_params for p in shared.parameters())


def test_policy_kwargs_merge_and_other_extractors():
    kwargs = esc_policy_kwargs({"nearest_k": 2}, net_arch=[8])
    assert kwargs["features_extractor_class"] is ESCExtractor
    assert kwargs["features_extractor_kwargs"] == {"net_arch": PAPER_NET_ARCH, "activation_fn": nn.GELU, "nearest_k": 2}
    assert kwargs["net_arch"] == [8] and kwargs["activation_fn"] is nn.GELU
    assert esc_policy_kwargs() is not esc_policy_kwargs()  # fresh dicts, callers may mutate them
    model = ETD3("MultiInputPolicy", SetToyEnv(), policy_kwargs={"features_extractor_kwargs": {"pooling": "max"}})
    assert model.actor.features_extractor.pooling == "max"
    assert len([m for m in model.actor.features_extractor.h if isinstance(m, nn.Linear)]) == 6  # preset h kept
    fp = esc_policy_kwargs({"k": 3}, features_extractor_class=FixedPermutationExtractor)
    assert fp["features_extractor_kwargs"] == {"k": 3}  # ESC-only defaults are not forwarded to another extractor
    model = SAC("MultiInputPolicy", SetToyEnv(), policy_kwargs=fp)
    assert model.actor.features_extractor.features_dim == 3 * 3 + 2
