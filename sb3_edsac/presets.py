"""E-SAC, E-TD3 and E-DDPG (E-DSAC paper, Appendix "extension"): SB3's SAC, TD3 and DDPG with the ESC encoder.

The algorithms are SB3's, unchanged (``train`` is SB3's); the presets bring the ESC extractor
(:class:`sb3_edsac.encoders.ESCExtractor`) with the paper's networks (feature net, actor and critics: 5 hidden x 128,
GELU), the policies of :mod:`sb3_edsac.preset_policies` and ``reward_scale``. One-line usage::

    model = ESAC("MultiInputPolicy", env)                  # paper rule: critic-trained encoder, defaults only
    model = SAC(ESACPolicy, env, policy_kwargs=esc_policy_kwargs())   # the same networks with plain SB3's SAC
    model = ESAC.load("esac.zip", env=env)                 # SAC.load works as well (it drops reward_scale)

Who trains the encoder (``policy_kwargs["encoder_training"]``, see :mod:`sb3_edsac.preset_policies`):

- ``"critic"`` (default): the paper builds E-SAC/E-TD3/E-DDPG "on similar ideas" as E-DSAC: one encoder, owned by
  the critic optimizer and trained by the value loss only (paper eq. of the encoder gradient); the policy update treats
  s = U_ESC(O; phi) as fixed (the actor reads it detached); the target critic (and, for TD3/DDPG, the target actor)
  reads one target encoder, Polyak-averaged once per target update.
- ``"actor"``: SB3's ``share_features_extractor=True``: one encoder trained by the actor loss only; for TD3/DDPG its
  target copy moves at about 2 * tau (SB3 averages it with the actor and again with the critic).
- ``"separate"``: SB3's default ``share_features_extractor=False``: one encoder per network, each trained by its own
  network's loss.

:func:`esc_policy_kwargs` holds no ``encoder_training`` key, so it also fits SB3's own policies
(``SAC("MultiInputPolicy", env, policy_kwargs=esc_policy_kwargs())`` is ``"separate"``).
"""

from __future__ import annotations

from typing import Any, ClassVar

from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv
from torch import nn

from sb3_edsac.buffers import n_step_dict_buffer
from sb3_edsac.encoders.esc import PAPER_NET_ARCH, ESCExtractor
from sb3_edsac.fast_path import learner_update
from sb3_edsac.preset_policies import ENCODER_TRAINING, ESACPolicy, ETD3Policy
from sb3_edsac.reward_scaling import RewardScaleMixin, check_reward_scale
from sb3_edsac.warmup import (
    WarmupPolicyMixin,
    check_warmup_handover,
    check_warmup_noise_std,
    check_warmup_start,
    check_warmup_steps,
)

__all__ = [
    "EDDPG",
    "ENCODER_TRAINING",
    "ESAC",
    "ETD3",
    "PAPER_NET_ARCH",
    "ESACPolicy",
    "ETD3Policy",
    "esc_policy_kwargs",
]


def esc_policy_kwargs(features_extractor_kwargs: dict[str, Any] | None = None, **overrides: Any) -> dict[str, Any]:
    """``policy_kwargs`` for a SAC/TD3/DDPG ``"MultiInputPolicy"`` with the ESC encoder and the paper's nets.

    Defaults: ``features_extractor_class=ESCExtractor`` with a 5 x 128 GELU feature net (encoding size
    ``N_max * d1 + 1``), actor and critic nets ``net_arch=list(PAPER_NET_ARCH)`` (5 x 128) with ``activation_fn=nn.GELU``. No
    ``encoder_training`` key (the presets add ``"critic"``; SB3's own policies do not take it).

    :param features_extractor_kwargs: keys merged over the ESC defaults (e.g. ``{"nearest_k": 6}``); when
        ``overrides`` names another ``features_extractor_class``, these kwargs are used alone
    :param overrides: any other policy keyword, replacing the default (e.g. ``net_arch=[64, 64]``,
        ``encoder_training="actor"`` for the preset policies)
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
    }
    kwargs.update(overrides)
    kwargs["features_extractor_kwargs"] = extractor_kwargs
    return kwargs


class _ESCDefaults(WarmupPolicyMixin, RewardScaleMixin):
    """Mixin placed before an SB3 algorithm class: ESC ``policy_kwargs`` (paper's encoder rule) and ``reward_scale``.

    :param policy: policy class or alias (``"MultiInputPolicy"``)
    :param env: environment
    :param reward_scale: factor (> 0, dimensionless) applied to every reward as it enters the replay buffer
    :param warmup_steps: env steps at the start of training acted by ``warmup_policy`` (:mod:`sb3_edsac.warmup`)
    :param warmup_noise_std: Gaussian noise on the warm-up policy's actions (scaled units; :mod:`sb3_edsac.warmup`)
    :param warmup_handover: per-episode hand-over horizon at the start of training (env steps; :mod:`sb3_edsac.warmup`)
    :param warmup_start: env step at which the warm-up policy starts acting (:mod:`sb3_edsac.warmup`)
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`
    :param kwargs: every other argument of the SB3 algorithm
    """

    reward_scale: float

    def __init__(
        self,
        policy: str | type[BasePolicy] = "MultiInputPolicy",
        env: GymEnv | str | None = None,
        *,
        reward_scale: float = 1.0,
        warmup_steps: int = 0,
        warmup_noise_std: float | tuple[float, ...] = 0.0,
        warmup_handover: int = 0,
        warmup_start: int = 0,
        policy_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self.reward_scale = check_reward_scale(reward_scale)  # read when transitions are stored
        self.warmup_steps = check_warmup_steps(warmup_steps)  # read when actions are sampled
        self.warmup_noise_std = check_warmup_noise_std(warmup_noise_std)
        self.warmup_handover = check_warmup_handover(warmup_handover)
        self.warmup_start = check_warmup_start(warmup_start, self.warmup_steps)
        aliases: dict[str, type[BasePolicy]] = getattr(self, "policy_aliases", {})
        policy_class = aliases.get(policy, policy) if isinstance(policy, str) else policy
        merged = _merge(policy_kwargs, isinstance(policy_class, type) and issubclass(policy_class, (ESACPolicy, ETD3Policy)))
        super().__init__(  # type: ignore[call-arg]  # a mixin of SB3's algorithm (mypy sees object.__init__)
            policy, env, policy_kwargs=merged, **kwargs
        )

    def _setup_model(self) -> None:
        with n_step_dict_buffer(self):  # n_steps > 1 on the set observations: SB3 refuses Dict spaces otherwise
            super()._setup_model()  # type: ignore[misc]  # a mixin of SB3's algorithm

    @learner_update  # the fast path inside SB3's own update: bf16 feature net where native, the learner's threads
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3's ``train`` in :func:`sb3_edsac.fast_path.update_scope` (``gradient_steps`` updates of ``batch_size``)."""
        super().train(gradient_steps, batch_size)  # type: ignore[misc]  # a mixin of SB3's algorithm


def _merge(policy_kwargs: dict[str, Any] | None, takes_encoder_training: bool) -> dict[str, Any]:
    user = dict(policy_kwargs or {})
    kwargs = esc_policy_kwargs(user.pop("features_extractor_kwargs", None), **user)
    if takes_encoder_training and "share_features_extractor" not in kwargs:
        # Written out, so a saved model keeps its rule whatever the default becomes (paper: critic-trained encoder).
        kwargs.setdefault("encoder_training", "critic")
    return kwargs


class ESAC(_ESCDefaults, SAC):
    """E-SAC: SB3's :class:`~stable_baselines3.SAC` with :class:`ESACPolicy` and :func:`esc_policy_kwargs`.

    The encoder is trained by the critic loss only (``encoder_training="critic"``, the paper's rule; ``"actor"`` and
    ``"separate"`` give SB3's behaviours, see the module docstring). User ``policy_kwargs`` are merged over the preset
    (``features_extractor_kwargs`` key by key). ``"MlpPolicy"`` and ``"MultiInputPolicy"`` both name
    :class:`ESACPolicy` (the preset always sets the extractor).

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param reward_scale: factor (> 0, dimensionless) applied to every reward as it enters the replay buffer, so the
        critics learn ``reward_scale * r``; ``Monitor`` returns, ``rollout/ep_rew_mean`` and evaluations stay in the
        env's units (:mod:`sb3_edsac.reward_scaling`)
    :param warmup_steps: env steps at the start of training acted by a given ``warmup_policy`` instead of the learner
        (:mod:`sb3_edsac.warmup`; 0 = none)
    :param warmup_noise_std: Gaussian noise on the warm-up policy's actions, scaled units (:mod:`sb3_edsac.warmup`)
    :param warmup_handover: the warm-up policy drives only each episode's first env steps, this many at the start of
        training, none at ``warmup_steps`` (0 = the whole warm-up; :mod:`sb3_edsac.warmup`)
    :param warmup_start: env step at which the warm-up policy starts acting, SB3's sampling before (:mod:`sb3_edsac.warmup`)
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`, plus ``encoder_training="critic"`` unless
        ``encoder_training`` or ``share_features_extractor`` is given
    :param kwargs: every other :class:`~stable_baselines3.SAC` argument, unchanged
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **SAC.policy_aliases,
        "MlpPolicy": ESACPolicy,
        "MultiInputPolicy": ESACPolicy,
    }


class ETD3(_ESCDefaults, TD3):
    """E-TD3: SB3's :class:`~stable_baselines3.TD3` with :class:`ETD3Policy` and :func:`esc_policy_kwargs`.

    The encoder is trained by the critic loss only and the target actor and target critic share one target encoder,
    Polyak-averaged once per (delayed) target update (``encoder_training="critic"``); ``"actor"`` is SB3's shared
    extractor (actor loss, target at ~2 * tau), ``"separate"`` SB3's default.

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param reward_scale: factor (> 0, dimensionless) applied to every reward as it enters the replay buffer
        (:mod:`sb3_edsac.reward_scaling`); logged returns stay in the env's units
    :param warmup_steps: env steps at the start of training acted by a given ``warmup_policy`` instead of the learner
        (:mod:`sb3_edsac.warmup`; 0 = none)
    :param warmup_noise_std: Gaussian noise on the warm-up policy's actions, scaled units (:mod:`sb3_edsac.warmup`)
    :param warmup_handover: the warm-up policy drives only each episode's first env steps, this many at the start of
        training, none at ``warmup_steps`` (0 = the whole warm-up; :mod:`sb3_edsac.warmup`)
    :param warmup_start: env step at which the warm-up policy starts acting, SB3's sampling before (:mod:`sb3_edsac.warmup`)
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`, plus ``encoder_training="critic"`` unless
        ``encoder_training`` or ``share_features_extractor`` is given
    :param kwargs: every other :class:`~stable_baselines3.TD3` argument, unchanged
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **TD3.policy_aliases,
        "MlpPolicy": ETD3Policy,
        "MultiInputPolicy": ETD3Policy,
    }


class EDDPG(_ESCDefaults, DDPG):
    """E-DDPG: SB3's :class:`~stable_baselines3.DDPG` with :class:`ETD3Policy` and :func:`esc_policy_kwargs`.

    SB3's DDPG is TD3 with one critic, no delay and no target smoothing; the encoder options are those of
    :class:`ETD3`.

    :param policy: policy class or alias (``"MultiInputPolicy"`` for set observations)
    :param env: environment with a set observation space
    :param reward_scale: factor (> 0, dimensionless) applied to every reward as it enters the replay buffer
        (:mod:`sb3_edsac.reward_scaling`); logged returns stay in the env's units
    :param warmup_steps: env steps at the start of training acted by a given ``warmup_policy`` instead of the learner
        (:mod:`sb3_edsac.warmup`; 0 = none)
    :param warmup_noise_std: Gaussian noise on the warm-up policy's actions, scaled units (:mod:`sb3_edsac.warmup`)
    :param warmup_handover: the warm-up policy drives only each episode's first env steps, this many at the start of
        training, none at ``warmup_steps`` (0 = the whole warm-up; :mod:`sb3_edsac.warmup`)
    :param warmup_start: env step at which the warm-up policy starts acting, SB3's sampling before (:mod:`sb3_edsac.warmup`)
    :param policy_kwargs: merged over :func:`esc_policy_kwargs`, plus ``encoder_training="critic"`` unless
        ``encoder_training`` or ``share_features_extractor`` is given
    :param kwargs: every other :class:`~stable_baselines3.DDPG` argument, unchanged
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **DDPG.policy_aliases,
        "MlpPolicy": ETD3Policy,
        "MultiInputPolicy": ETD3Policy,
    }
