"""Policies of E-SAC, E-TD3 and E-DDPG: SB3's SAC/TD3 ``MultiInputPolicy`` with a choice of who trains the encoder.

``encoder_training`` names which loss trains the features extractor (the ESC encoder U_ESC(O; phi)):

- ``"critic"`` (default, the E-DSAC paper's rule, which its appendix carries over to E-SAC/E-TD3/E-DDPG): one
  encoder, registered in the critic and owned by the critic optimizer, so phi is updated by the value loss only
  (paper eq. of the encoder gradient); the actor reads it without gradient, i.e. the policy update treats
  s = U_ESC(O; phi) as fixed. The target critic holds the target encoder phi'; for TD3/DDPG the target actor reads
  that same phi', so phi' is Polyak-averaged exactly once per target update (at rate tau).
- ``"actor"``: SB3's ``share_features_extractor=True``: one encoder trained by the *actor* loss only (SB3's critic
  reads it under ``torch.set_grad_enabled(False)``; SAC also leaves it out of the critic optimizer). For TD3/DDPG the
  target actor and target critic share one target encoder that SB3 Polyak-updates twice per target update, i.e. at
  an effective rate of about 2 * tau.
- ``"separate"``: SB3's default ``share_features_extractor=False``: actor and critic each own an encoder, each
  trained by its own loss; every target network holds its own Polyak-averaged copy.

``share_features_extractor`` only says whether there is one encoder: when ``encoder_training`` is not given,
``False`` means ``"separate"`` and ``True`` (or nothing) means ``"critic"``; a contradicting pair is an error.
``"actor"`` and ``"separate"`` build exactly SB3's networks and optimizers.

How ``"critic"`` works inside SB3's unchanged ``SAC.train`` / ``TD3.train``:

- the actor holds the critic's encoder as a plain attribute, not as a registered submodule, so ``actor.parameters()``
  (SB3's actor optimizer and the actor Polyak pairs of ``TD3.train``) excludes phi (and phi'); ``actor.state_dict()``
  lacks the encoder, so save and load the policy or the model, not the actor alone;
- the critic reads features with gradient except in a pass whose actions carry a gradient: that is SB3's SAC policy
  loss ``critic(obs, actions_pi)``, where the paper's rule treats s as fixed; the value loss passes replay actions
  (no gradient). TD3/DDPG compute their policy loss with ``q1_forward``, which SB3 already runs without feature
  gradients.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac import policies as sac_policies
from stable_baselines3.td3 import policies as td3_policies
from torch import nn

__all__ = [
    "ENCODER_TRAINING",
    "CriticEncoderCritic",
    "ESACActor",
    "ESACPolicy",
    "ETD3Actor",
    "ETD3Policy",
    "resolve_encoder_training",
]

#: Values of ``encoder_training``: the loss that trains the encoder (see the module docstring).
ENCODER_TRAINING: tuple[str, ...] = ("critic", "actor", "separate")


def resolve_encoder_training(encoder_training: str | None, share_features_extractor: bool | None = None) -> str:
    """The ``encoder_training`` mode from the two keywords (``share_features_extractor`` only counts the encoders).

    :param encoder_training: ``"critic"``, ``"actor"``, ``"separate"`` or ``None`` (decided by
        ``share_features_extractor``: ``False`` gives ``"separate"``, ``True`` or ``None`` gives ``"critic"``)
    :param share_features_extractor: whether actor and critic read one encoder, or ``None`` when not given
    :return: one of :data:`ENCODER_TRAINING`
    :raises ValueError: on an unknown mode, or a ``share_features_extractor`` that contradicts it
    """
    if encoder_training is None:
        return "critic" if share_features_extractor is None or share_features_extractor else "separate"
    if encoder_training not in ENCODER_TRAINING:
        raise ValueError(f"encoder_training={encoder_training!r}: expected one of {ENCODER_TRAINING}")
    if share_features_extractor is not None and bool(share_features_extractor) != (encoder_training != "separate"):
        raise ValueError(
            f"share_features_extractor={share_features_extractor!r} contradicts encoder_training={encoder_training!r} "
            "(only 'separate' has one encoder per network): give encoder_training alone"
        )
    return encoder_training


class _ReadsCriticEncoder:
    """Mixin for SB3 actors whose encoder belongs to the critic: held unregistered, read without gradient.

    Not registering the encoder keeps it out of ``actor.parameters()``: out of the actor optimizer (the paper's rule:
    phi is updated by the value loss only) and out of SB3's actor Polyak pairs (phi' is averaged once, with the
    critic's parameters).
    """

    # No features_extractor declaration here: the SB3 actor it is mixed into declares it (BaseModel and BasePolicy
    # give it different types, which no declaration of a mixin can match).

    def _hand_encoder_to_critic(self) -> None:
        encoder = self._modules.pop("features_extractor")  # type: ignore[attr-defined]  # a mixin of nn.Module
        self.__dict__["features_extractor"] = encoder  # a plain attribute: nn.Module does not track it

    def extract_features(self, obs: PyTorchObs, features_extractor: BaseFeaturesExtractor) -> th.Tensor:
        """Features of ``obs`` without gradient: the policy update treats s = U_ESC(O; phi) as fixed (paper).

        :param obs: observation batch
        :param features_extractor: the critic's encoder
        :return: features, shape ``(batch, features_dim)``
        """
        with th.no_grad():
            return super().extract_features(obs, features_extractor)  # type: ignore[misc]  # a mixin of SB3's actor


class ESACActor(_ReadsCriticEncoder, sac_policies.Actor):
    """SB3's SAC actor reading the critic's encoder detached (``encoder_training="critic"``).

    :param args: positional arguments of :class:`stable_baselines3.sac.policies.Actor`
    :param kwargs: keyword arguments of :class:`stable_baselines3.sac.policies.Actor` (``features_extractor`` is the
        critic's encoder)
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hand_encoder_to_critic()


class ETD3Actor(_ReadsCriticEncoder, td3_policies.Actor):
    """SB3's TD3/DDPG actor reading the critic's encoder detached (``encoder_training="critic"``).

    :param args: positional arguments of :class:`stable_baselines3.td3.policies.Actor`
    :param kwargs: keyword arguments of :class:`stable_baselines3.td3.policies.Actor` (``features_extractor`` is the
        critic's encoder, or for the target actor the target critic's)
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hand_encoder_to_critic()


class CriticEncoderCritic(ContinuousCritic):
    """SB3's Q critic that owns the encoder and trains it with the value loss (``encoder_training="critic"``).

    Same networks and arguments as :class:`~stable_baselines3.common.policies.ContinuousCritic`; only the gradient
    of the features differs (see :meth:`forward`).
    """

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        """Q-values of every critic, each ``(batch, 1)``.

        Paper rule: phi is updated by the value loss; a pass whose ``actions`` carry a gradient is a policy-loss pass
        (SB3's SAC: ``critic(obs, actions_pi)``), where s = U_ESC(O; phi) is fixed, so its features get no gradient.

        :param obs: observation batch
        :param actions: action batch, in [-1, 1]
        :return: one tensor per critic
        """
        with th.set_grad_enabled(th.is_grad_enabled() and not actions.requires_grad):
            features = self.extract_features(obs, self.features_extractor)
        qvalue_input = th.cat([features, actions], dim=1)
        return tuple(q_net(qvalue_input) for q_net in self.q_networks)


class _EncoderTrainingMixin:
    """The ``encoder_training`` keyword and the ``"critic"`` networks, shared by the SAC and TD3 policies."""

    _reader_actor_class: ClassVar[type[nn.Module]]
    encoder_training: str
    share_features_extractor: bool
    actor: Any
    critic: ContinuousCritic
    critic_target: ContinuousCritic
    actor_kwargs: dict[str, Any]
    critic_kwargs: dict[str, Any]
    optimizer_class: type[th.optim.Optimizer]
    optimizer_kwargs: dict[str, Any]
    device: th.device
    # Methods of SB3's BaseModel, which this mixes into:
    make_features_extractor: Callable[[], BaseFeaturesExtractor]
    _update_features_extractor: Callable[..., dict[str, Any]]

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        *,
        encoder_training: str | None = None,
        share_features_extractor: bool | None = None,
        **kwargs: Any,
    ) -> None:
        mode = resolve_encoder_training(encoder_training, share_features_extractor)
        self.encoder_training = mode  # before SB3's __init__, which builds the networks
        super().__init__(  # type: ignore[call-arg]  # a mixin of SB3's policy (mypy sees object.__init__)
            observation_space, action_space, lr_schedule, share_features_extractor=mode != "separate", **kwargs
        )

    def _build(self, lr_schedule: Schedule) -> None:
        """SB3's networks for ``"actor"``/``"separate"``; for ``"critic"`` the critic-owned encoder (see below)."""
        if self.encoder_training != "critic":
            super()._build(lr_schedule)  # type: ignore[misc]  # a mixin of SB3's SAC/TD3 policy
            return
        self._build_critic_owned(lr_schedule)
        self._build_target_actor()

    def _build_target_actor(self) -> None:
        """Hook for algorithms with a target actor (TD3/DDPG); SAC has none."""

    def _build_critic_owned(self, lr_schedule: Schedule) -> None:
        """The ``"critic"`` networks both algorithms share: one encoder phi held by the critic, the actor reading it,
        the optimizers, and the target critic with its own copy phi' (in eval mode)."""
        encoder = self.make_features_extractor()
        self.critic = self.make_critic(features_extractor=encoder)
        self.actor = self.make_actor(features_extractor=encoder)
        self._make_optimizers(lr_schedule)
        self.critic_target = self.make_critic(features_extractor=None)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.set_training_mode(False)

    def _make_optimizers(self, lr_schedule: Schedule) -> None:
        """Actor optimizer over the actor heads; critic optimizer over the critic heads and the encoder (phi)."""
        lr = lr_schedule(1)
        # A concrete optimizer class (Adam by default) takes lr; the base class Optimizer that SB3 declares does not.
        make_optimizer: Callable[..., th.optim.Optimizer] = self.optimizer_class
        self.actor.optimizer = make_optimizer(
            [{"params": list(self.actor.parameters()), "name": "actor"}], lr=lr, **self.optimizer_kwargs
        )
        heads = [p for n, p in self.critic.named_parameters() if not n.startswith("features_extractor.")]
        groups: list[dict[str, Any]] = [{"params": heads, "name": "critic"}]
        encoder = list(self.critic.features_extractor.parameters())
        if encoder:  # a FlattenExtractor has none
            groups.append({"params": encoder, "name": "encoder"})
        self.critic.optimizer = make_optimizer(groups, lr=lr, **self.optimizer_kwargs)

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Any:
        """The actor; with ``"critic"`` it reads ``features_extractor`` (the critic's encoder), which is required.

        :param features_extractor: the encoder to read, or ``None`` for a new one (not with ``"critic"``)
        :return: the actor, on the policy's device
        """
        if self.encoder_training != "critic":
            return super().make_actor(features_extractor)  # type: ignore[misc]  # a mixin of SB3's SAC/TD3 policy
        if features_extractor is None:
            raise ValueError("encoder_training='critic': the actor reads the critic's encoder, pass it as features_extractor")
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return self._reader_actor_class(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        """The critic; with ``"critic"`` a :class:`CriticEncoderCritic` that trains the encoder it holds.

        :param features_extractor: the encoder to hold, or ``None`` for a new one
        :return: the critic, on the policy's device
        """
        if self.encoder_training != "critic":
            return super().make_critic(features_extractor)  # type: ignore[misc]  # a mixin of SB3's SAC/TD3 policy
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return CriticEncoderCritic(**critic_kwargs).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()  # type: ignore[misc]  # a mixin of SB3's SAC/TD3 policy
        data.update(encoder_training=self.encoder_training, share_features_extractor=self.share_features_extractor)
        return data


class ESACPolicy(_EncoderTrainingMixin, sac_policies.MultiInputPolicy):
    """SB3's SAC ``MultiInputPolicy`` with ``encoder_training`` (default ``"critic"``, the paper's rule).

    :param observation_space: observation space (a ``Dict`` for the ESC encoder; any space its extractor reads)
    :param action_space: action space (Box)
    :param lr_schedule: learning-rate schedule (SAC sets every optimizer's rate from it)
    :param encoder_training: ``"critic"`` (paper), ``"actor"`` (SB3 shared) or ``"separate"`` (SB3 default), see
        :mod:`sb3_edsac.preset_policies`; ``None`` follows ``share_features_extractor``
    :param share_features_extractor: whether there is one encoder; must agree with ``encoder_training`` when both
        are given
    :param kwargs: every other :class:`stable_baselines3.sac.policies.SACPolicy` argument
    """

    _reader_actor_class: ClassVar[type[nn.Module]] = ESACActor
    actor: sac_policies.Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    # SAC has no target actor: the target critic holds the target encoder phi', averaged with the critic.


class ETD3Policy(_EncoderTrainingMixin, td3_policies.MultiInputPolicy):
    """SB3's TD3/DDPG ``MultiInputPolicy`` with ``encoder_training`` (default ``"critic"``, the paper's rule).

    :param observation_space: observation space (a ``Dict`` for the ESC encoder; any space its extractor reads)
    :param action_space: action space (Box)
    :param lr_schedule: learning-rate schedule (TD3 sets every optimizer's rate from it)
    :param encoder_training: ``"critic"`` (paper), ``"actor"`` (SB3 shared, target encoder at ~2 tau) or
        ``"separate"`` (SB3 default), see :mod:`sb3_edsac.preset_policies`; ``None`` follows
        ``share_features_extractor``
    :param share_features_extractor: whether there is one encoder; must agree with ``encoder_training`` when both
        are given
    :param kwargs: every other :class:`stable_baselines3.td3.policies.TD3Policy` argument
    """

    _reader_actor_class: ClassVar[type[nn.Module]] = ETD3Actor
    actor: td3_policies.Actor
    actor_target: td3_policies.Actor
    critic: ContinuousCritic
    critic_target: ContinuousCritic

    def _build_target_actor(self) -> None:
        # The target actor reads the target critic's phi': one copy, Polyak-averaged once (with the critic's
        # parameters), not twice as SB3's shared target extractor.
        self.actor_target = self.make_actor(features_extractor=self.critic_target.features_extractor)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.actor_target.set_training_mode(False)
