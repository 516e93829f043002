"""E-SAC, E-TD3 and E-DDPG (E-DSAC paper, Appendix "extension"): SB3's own SAC, TD3 and DDPG with the ESC encoder.

Nothing here changes an algorithm: the ESC extractor (:class:`sb3_edsac.encoders.ESCExtractor`) is plugged in
through ``policy_kwargs`` only, with the paper's networks (feature net, actor and critics: 5 hidden x 128, GELU).
One-line usage, either way::

    model = SAC("MultiInputPolicy", env, policy_kwargs=esc_policy_kwargs())   # plain SB3 class + preset
    model = ESAC("MultiInputPolicy", env)                                      # same thing, defaults only
    model = ESAC.load("esac.zip", env=env)                                     # SAC.load works as well

How the encoder is trained differs from E-DSAC (paper eq. of the encoder gradient: phi is updated by the value
loss; the policy update treats s = U_ESC(O; phi) as fixed):

- ``share_features_extractor=False`` (SB3's default for SAC/TD3/DDPG, and the default here): actor and critic each
  own an ESC encoder, each trained by its own loss (the actor's by the policy loss, the critic's by the critic
  loss); the target critic (and, for TD3/DDPG, the target actor) holds a Polyak-averaged copy.
- ``share_features_extractor=True`` in SB3: one encoder shared by actor and critic, but trained by the ACTOR loss
  only: the critic computes its features under ``torch.set_grad_enabled(False)`` (SAC also leaves the encoder out
  of the critic optimizer). For TD3/DDPG the target actor and target critic also share one target encoder that is
  Polyak-updated twice per target update, i.e. with an effective rate of about 2 * tau.
- E-DSAC (:class:`sb3_edsac.edsac.EDSAC`, and DSAC with its critic-trained shared encoder) is neither: one
  shared encoder updated by the critic loss only, the actor reading detached features.

So E-SAC/E-TD3/E-DDPG here are the paper's "encoding versions" in the sense of the ESC state representation on
an unchanged algorithm; with SB3 they train the encoder per network (default) or with the actor loss (shared).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.type_aliases import GymEnv
from torch import nn

from sb3_edsac.encoders.esc import ESCExtractor

__all__ = ["EDDPG", "ESAC", "ETD3", "PAPER_NET_ARCH", "esc_policy_kwargs"]

# Paper Sec. V-C: value, policy and feature NNs have 5 hidden layers x 128 units with GELU.
PAPER_NET_ARCH: tuple[int, ...] = (128, 128, 128, 128, 128)


def esc_policy_kwargs(features_extractor_kwargs: dict[str, Any] | None = None, **overrides: Any) -> dict[str, Any]:
    """``policy_kwargs`` for SB3's SAC/TD3/DDPG ``"MultiInputPolicy"`` with the ESC encoder and the paper's nets.

    Defaults: ``features_extractor_class=ESCExtractor`` with a 5 x 128 GELU feature net (encoding size
    ``N_max * d1 + 1``), actor and critic nets ``net_arch=[128] * 5`` with ``activation_fn=nn.GELU``, and
    ``share_features_extractor=False`` (see the module docstring for what sharing means in SB3).

    :param features_extractor_kwargs: keys merged over the ESC defaults (e.g. ``{"nearest_k": 6}``); when
        ``overrides`` names another ``features_extractor_class``, these kwargs are used alone
    :param overrides: any other SB3 policy keyword, replacing the default (e.g. ``net_arch=[64, 64]``)
    :return: a new dict, ready for ``policy_kwargs``
    """
    extractor_class = overrides.get("features_extractor_class", ESCExtractor)
    extractor_kwargs: dict[str, Any] = {}
    if extractor_class is ESCExtractor:
        extractor_kwargs = {"net_arch": PAPER_NET_ARCH, "activation_fn": nn.GELU}
    extractor_kwargs.update(features_extractor_kwargs or {})
    kwargs: dict[str, Any] = {
        "features_extractor_class": ESCExtractor,
        "net_arch": list(PAPER_NET_ARCH),
        "activation_fn": nn.GELU,
        "share_features_extractor": False,
    }
    kwargs.update(overrides)
    kwargs["features_extractor_kwargs"] = extractor_kwargs
    return kwargs


def _merge(policy_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    user = dict(policy_kwargs or {})
    return esc_policy_kwargs(user.pop("features_extractor_kwargs", None), **user)


class _ESCDefaults:
    """Mixin placed before an SB3 algorithm class: only merges the user's ``policy_kwargs`` over the ESC preset."""

    def __init__(
        self,
        policy: str | type = "MultiInputPolicy",
        env: GymEnv | str | None = None,
        *,
        policy_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(policy, env, policy_kwargs=_merge(policy_kwargs), **kwargs)  # type: ignore[call-arg]


class ESAC(_ESCDefaults, SAC):
    """E-SAC: SB3's :class:`~stable_baselines3.SAC` whose default ``policy_kwargs`` are :func:`esc_policy_kwargs`.

    Adds no algorithm logic. User ``policy_kwargs`` are merged over the preset (``features_extractor_kwargs`` key
    by key). See the module docstring for how SB3's ``share_features_extractor`` trains the encoder (actor loss
    when shared, own loss per network otherwise), unlike E-DSAC's critic-trained encoder.

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`
    :param kwargs: every other :class:`~stable_baselines3.SAC` argument, unchanged
    """


class ETD3(_ESCDefaults, TD3):
    """E-TD3: SB3's :class:`~stable_baselines3.TD3` whose default ``policy_kwargs`` are :func:`esc_policy_kwargs`.

    Adds no algorithm logic. With ``share_features_extractor=True``, SB3's TD3 trains the shared encoder with the
    actor loss and Polyak-updates the shared target encoder twice (effective rate ~2 * tau).

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`
    :param kwargs: every other :class:`~stable_baselines3.TD3` argument, unchanged
    """


class EDDPG(_ESCDefaults, DDPG):
    """E-DDPG: SB3's :class:`~stable_baselines3.DDPG` whose default ``policy_kwargs`` are :func:`esc_policy_kwargs`.

    Adds no algorithm logic (SB3's DDPG is TD3 with one critic and no delay/smoothing; the sharing caveats of
    :class:`ETD3` apply).

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`
    :param kwargs: every other :class:`~stable_baselines3.DDPG` argument, unchanged
    """
