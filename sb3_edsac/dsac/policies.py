"""Policies for DSAC: a squashed-Gaussian actor (with a target copy) and Gaussian return-distribution critics.

The critic models the soft return as ``Z(s, a) ~ N(mu(s, a), sigma(s, a)^2)`` (DSAC, Duan et al. 2021, eq. 8;
DSAC-T, arXiv 2310.05858, Sec. III). Each critic is one MLP with two outputs, the mean and an unconstrained value
that is mapped to a positive standard deviation (``critic_std``).

Feature extractors. ``share_features_extractor`` means something different here than in SB3's SAC:

- ``share_features_extractor=True`` (E-DSAC, Sec. III of arXiv 2109.05540): actor and critic read one extractor,
  owned by the **critic** optimizer and trained by the value loss only (eq. of the encoder gradient); the actor reads
  its output detached (the state ``s = U(O; phi)`` is treated as fixed in the policy update). The target critic and
  the target actor share one target extractor ``phi'``, Polyak-averaged exactly once per target update.
- ``share_features_extractor=False`` (default, as SB3): actor and critic each own an extractor, each trained by its own
  loss; each target network has its own copy.

SB3's SAC/TD3 with ``share_features_extractor=True`` instead train the shared extractor with the *actor* loss.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac.policies import Actor
from torch import nn

if TYPE_CHECKING:
    from typing_extensions import Unpack

    #: The positional arguments SB3 passes to a policy (the rest come by keyword): a policy subclass that forwards
    #: ``*args`` typed as this may also pass its own defaults by keyword.
    PolicyArgs = tuple[spaces.Space, spaces.Box, Schedule]

__all__ = [
    "CnnPolicy",
    "DSACActor",
    "DSACPolicy",
    "GaussianCritic",
    "MlpPolicy",
    "MultiInputPolicy",
    "critic_mlp",
    "smooth_bound",
]

LOG_STD_BOUNDS = ("clamp", "smooth")
CRITIC_STD_TYPES = ("softplus", "smooth_log_std")


def smooth_bound(x: th.Tensor, low: float, high: float) -> th.Tensor:
    """Squash ``x`` smoothly into ``(low, high)`` with ``low < 0 < high``, as DSAC-v1's authors bound log-stds.

    With ``d = max(|low|, high)``: ``high * tanh(x / d)`` for ``x >= 0`` and ``|low| * tanh(x / d)`` for ``x < 0``,
    i.e. the authors' ``clamp_min(high tanh(x/d), 0) + clamp_max(-low tanh(x/d), 0)``. The critic's ``(-0.1, 4)``
    gives ``d = 4``; the actor's ``(-5, 1)`` gives ``d = 5`` (slope 1 below zero, 0.2 above).

    :param x: unconstrained values
    :param low: lower bound (negative), same units as ``x``
    :param high: upper bound (positive), same units as ``x``
    :return: bounded values, same shape as ``x``
    """
    t = th.tanh(x / max(-low, high))
    return th.clamp_min(high * t, 0.0) + th.clamp_max(-low * t, 0.0)


def critic_mlp(
    input_dim: int, output_dim: int, net_arch: list[int], activation_fn: type[nn.Module], layer_norm: bool = False
) -> nn.Sequential:
    """One critic's MLP: SB3's ``create_mlp`` layers, or with ``layer_norm`` a LayerNorm after each hidden Linear.

    With ``layer_norm`` each hidden layer is ``Linear -> LayerNorm -> activation`` (the order of RLPD, Ball et al. 2023,
    and BRO, Nauman et al. 2024, where it bounds the critic's features and keeps high-replay training stable); the
    output layer stays a plain Linear so the mean is unbounded. Not in the DSAC or E-DSAC papers. Without it the
    layers (and so the state_dict keys) are exactly ``create_mlp``'s, so models saved before the option load unchanged.

    :param input_dim: input size (features + action dimension)
    :param output_dim: output size (2: the mean and the raw std of one Gaussian critic)
    :param net_arch: hidden layer sizes
    :param activation_fn: activation function
    :param layer_norm: a LayerNorm (with learned scale and shift) after each hidden Linear
    """
    if not layer_norm:
        return nn.Sequential(*create_mlp(input_dim, output_dim, net_arch, activation_fn))
    layers: list[nn.Module] = []
    for size_in, size_out in zip([input_dim, *net_arch[:-1]], net_arch):
        layers += [nn.Linear(size_in, size_out), nn.LayerNorm(size_out), activation_fn()]
    layers.append(nn.Linear(net_arch[-1] if net_arch else input_dim, output_dim))
    return nn.Sequential(*layers)


class DSACActor(Actor):
    """SB3's squashed Gaussian actor with configurable log-std bounds and optionally detached features.

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param net_arch: hidden layer sizes
    :param features_extractor: network that extracts features from observations
    :param features_dim: number of features
    :param activation_fn: activation function
    :param normalize_images: whether to divide images by 255
    :param log_std_min: lower bound of the log standard deviation of the pre-squash Gaussian
    :param log_std_max: upper bound of the log standard deviation
    :param log_std_bound: ``"clamp"`` (hard clamp, SB3 and DSAC-T) or ``"smooth"`` (DSAC-v1's tanh bound)
    :param detach_features: read features without gradient (the extractor is owned and trained by the critic)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.GELU,
        normalize_images: bool = True,
        log_std_min: float = -20.0,
        log_std_max: float = 0.5,
        log_std_bound: str = "clamp",
        detach_features: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            net_arch,
            features_extractor,
            features_dim,
            activation_fn=activation_fn,
            use_sde=False,
            normalize_images=normalize_images,
        )
        if log_std_bound not in LOG_STD_BOUNDS:
            raise ValueError(f"log_std_bound={log_std_bound!r}: expected one of {LOG_STD_BOUNDS}")
        if not log_std_min < log_std_max:
            raise ValueError(f"log_std_min={log_std_min} must be < log_std_max={log_std_max}")
        if log_std_bound == "smooth" and not log_std_min < 0.0 < log_std_max:
            raise ValueError(f"log_std_bound='smooth' needs log_std_min < 0 < log_std_max, got ({log_std_min}, {log_std_max})")
        self.log_std_min = float(log_std_min)
        self.log_std_max = float(log_std_max)
        self.log_std_bound = log_std_bound
        self.detach_features = detach_features

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("use_sde", "log_std_init", "full_std", "use_expln", "clip_mean"):
            data.pop(key, None)
        data.update(
            log_std_min=self.log_std_min,
            log_std_max=self.log_std_max,
            log_std_bound=self.log_std_bound,
            detach_features=self.detach_features,
        )
        return data

    def features(self, obs: PyTorchObs) -> th.Tensor:
        """Features of ``obs`` as the actor sees them (detached when the critic owns the extractor)."""
        with th.set_grad_enabled(th.is_grad_enabled() and not self.detach_features):
            return self.extract_features(obs, self.features_extractor)

    def dist_params_from_features(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and bounded log-std of the pre-squash Gaussian, from already extracted features."""
        latent_pi = self.latent_pi(features)
        mean_actions = self.mu(latent_pi)
        log_std = self.log_std(latent_pi)  # type: ignore[operator]  # use_sde=False: an nn.Linear
        if self.log_std_bound == "smooth":
            log_std = smooth_bound(log_std, self.log_std_min, self.log_std_max)
        else:
            log_std = th.clamp(log_std, self.log_std_min, self.log_std_max)
        return mean_actions, log_std

    def get_action_dist_params(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor, dict[str, th.Tensor]]:
        mean_actions, log_std = self.dist_params_from_features(self.features(obs))
        return mean_actions, log_std, {}

    def action_log_prob_from_features(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Reparameterised squashed action in [-1, 1] and its log-probability (shape ``(batch,)``)."""
        return self.action_log_prob_from_params(*self.dist_params_from_features(features))

    def action_log_prob_from_params(self, mean_actions: th.Tensor, log_std: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """:meth:`action_log_prob_from_features` from the Gaussian's already computed mean and bounded log-std."""
        # use_sde=False: SB3's Actor built the squashed Gaussian (its attribute's type is the gSDE distribution's)
        dist = cast(SquashedDiagGaussianDistribution, self.action_dist)
        return dist.log_prob_from_params(mean_actions, log_std)


class GaussianCritic(BaseModel):
    """``n_critics`` Gaussian return distributions ``N(mu_i(s, a), sigma_i(s, a)^2)``.

    The running mean of each critic's batch-mean sigma (``sigma_bar``, DSAC-T's ``omega``) is a registered buffer, so
    it follows the device and survives save/load; Polyak updates only touch parameters.

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param net_arch: hidden layer sizes of each critic
    :param features_extractor: network that extracts features from observations
    :param features_dim: number of features
    :param activation_fn: activation function
    :param normalize_images: whether to divide images by 255
    :param n_critics: number of critics (1 for DSAC-v1, 2 for DSAC-T's twin value distributions)
    :param share_features_extractor: the extractor is shared with the actor (it is still trained by this critic)
    :param critic_std: ``"softplus"`` (sigma = softplus(raw) + min_std, DSAC-T) or ``"smooth_log_std"``
        (log sigma smoothly bounded to ``critic_log_std_bounds``, DSAC-v1)
    :param critic_log_std_bounds: bounds of log sigma for ``"smooth_log_std"``
    :param min_std: floor added to the softplus std (keeps 1/sigma finite)
    :param layer_norm: a LayerNorm after each hidden layer of each critic (:func:`critic_mlp`; not in the papers)
    """

    features_extractor: BaseFeaturesExtractor
    sigma_bar: th.Tensor
    sigma_bar_initialized: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.GELU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_std: str = "softplus",
        critic_log_std_bounds: tuple[float, float] = (-0.1, 4.0),
        min_std: float = 1e-6,
        layer_norm: bool = False,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        if critic_std not in CRITIC_STD_TYPES:
            raise ValueError(f"critic_std={critic_std!r}: expected one of {CRITIC_STD_TYPES}")
        if n_critics < 1:
            raise ValueError(f"n_critics={n_critics}: need at least one critic")
        action_dim = get_action_dim(self.action_space)
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.n_critics = n_critics
        self.share_features_extractor = share_features_extractor
        self.critic_std = critic_std
        self.critic_log_std_bounds = (float(critic_log_std_bounds[0]), float(critic_log_std_bounds[1]))
        self.min_std = float(min_std)
        self.layer_norm = bool(layer_norm)
        self.q_networks = nn.ModuleList(
            critic_mlp(features_dim + action_dim, 2, net_arch, activation_fn, self.layer_norm) for _ in range(n_critics)
        )
        self.register_buffer("sigma_bar", th.zeros(n_critics))
        self.register_buffer("sigma_bar_initialized", th.zeros((), dtype=th.bool))

    def features(self, obs: PyTorchObs) -> th.Tensor:
        """Extracted features, with gradient: the critic loss trains the extractor it holds."""
        return self.extract_features(obs, self.features_extractor)

    def from_features(self, features: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Means and standard deviations, each of shape ``(batch, n_critics)``."""
        x = th.cat([features, actions], dim=1)
        out = th.stack([q(x) for q in self.q_networks], dim=1)  # (batch, n_critics, 2)
        mean, raw = out[..., 0], out[..., 1]
        if self.critic_std == "softplus":
            std = nn.functional.softplus(raw) + self.min_std
        else:
            std = th.exp(smooth_bound(raw, *self.critic_log_std_bounds))
        return mean, std

    def forward(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.from_features(self.features(obs), actions)

    @th.no_grad()
    def update_sigma_bar(self, std: th.Tensor, tau_b: float) -> None:
        """EMA of the batch-mean sigma per critic (DSAC-T eq. 21), initialised from the first batch."""
        batch_mean = std.detach().mean(dim=0)
        if not bool(self.sigma_bar_initialized):
            self.sigma_bar.copy_(batch_mean)
            self.sigma_bar_initialized.fill_(True)
        else:
            self.sigma_bar.mul_(1.0 - tau_b).add_(tau_b * batch_mean)


class DSACPolicy(BasePolicy):
    """Actor, target actor, Gaussian critics and target critics for DSAC.

    :param observation_space: observation space
    :param action_space: action space (Box)
    :param lr_schedule: learning-rate schedule used to build the optimizers (DSAC then sets each group's rate)
    :param net_arch: hidden sizes, a list for both or ``dict(pi=[...], qf=[...])``; default ``[256, 256, 256]``
        (DSAC-T's networks)
    :param activation_fn: activation function (GELU, as the DSAC authors)
    :param log_std_min: lower bound of the actor's log-std
    :param log_std_max: upper bound of the actor's log-std
    :param log_std_bound: ``"clamp"`` or ``"smooth"`` actor log-std bounding
    :param critic_std: ``"softplus"`` or ``"smooth_log_std"`` critic std head (see :class:`GaussianCritic`)
    :param critic_log_std_bounds: log-std bounds for ``"smooth_log_std"``
    :param features_extractor_class: features extractor class
    :param features_extractor_kwargs: keyword arguments for the extractor
    :param normalize_images: whether to divide images by 255
    :param optimizer_class: optimizer class
    :param optimizer_kwargs: optimizer keyword arguments (without the learning rate)
    :param n_critics: number of Gaussian critics
    :param share_features_extractor: one critic-trained extractor for actor and critic (E-DSAC), see module docstring
    :param critic_layer_norm: a LayerNorm after each hidden layer of the critics and target critics
        (:func:`critic_mlp`; not in the papers, off by default); the actor is unchanged
    """

    actor: DSACActor
    actor_target: DSACActor
    critic: GaussianCritic
    critic_target: GaussianCritic

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.GELU,
        log_std_min: float = -20.0,
        log_std_max: float = 0.5,
        log_std_bound: str = "clamp",
        critic_std: str = "softplus",
        critic_log_std_bounds: tuple[float, float] = (-0.1, 4.0),
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        if not isinstance(critic_layer_norm, bool | np.bool_):
            raise TypeError(f"critic_layer_norm={critic_layer_norm!r}: expected True or False")
        if net_arch is None:
            net_arch = [256, 256, 256]
        if isinstance(net_arch, dict):
            unknown = set(net_arch) - {"pi", "qf"}
            if unknown:
                raise ValueError(f"net_arch has unknown keys {sorted(unknown)}: expected 'pi' and 'qf'")
            actor_arch, critic_arch = list(net_arch.get("pi", [])), list(net_arch.get("qf", []))
        else:
            actor_arch, critic_arch = list(net_arch), list(net_arch)
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.share_features_extractor = share_features_extractor
        self.actor_kwargs: dict[str, Any] = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "net_arch": actor_arch,
            "activation_fn": activation_fn,
            "normalize_images": normalize_images,
            "log_std_min": log_std_min,
            "log_std_max": log_std_max,
            "log_std_bound": log_std_bound,
            "detach_features": share_features_extractor,
        }
        self.critic_kwargs: dict[str, Any] = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "net_arch": critic_arch,
            "activation_fn": activation_fn,
            "normalize_images": normalize_images,
            "n_critics": n_critics,
            "share_features_extractor": share_features_extractor,
            "critic_std": critic_std,
            "critic_log_std_bounds": tuple(critic_log_std_bounds),
            "layer_norm": bool(critic_layer_norm),
        }
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        lr = lr_schedule(1)
        self.actor = self.make_actor()
        if self.share_features_extractor:
            # E-DSAC: the critic owns the one extractor; the actor optimizer must not touch it.
            self.critic = self.make_critic(features_extractor=self.actor.features_extractor)
            actor_params = [p for n, p in self.actor.named_parameters() if not n.startswith("features_extractor.")]
        else:
            self.critic = self.make_critic(features_extractor=None)
            actor_params = list(self.actor.parameters())
        encoder_params = list(self.critic.features_extractor.parameters())
        head_params = [p for n, p in self.critic.named_parameters() if not n.startswith("features_extractor.")]
        groups = [{"params": head_params, "name": "critic"}]
        if encoder_params:
            groups.append({"params": encoder_params, "name": "encoder"})
        # A concrete optimizer class (Adam by default) takes lr; the base class Optimizer that SB3 declares does not.
        make_optimizer: Callable[..., th.optim.Optimizer] = self.optimizer_class
        self.critic.optimizer = make_optimizer(groups, lr=lr, **self.optimizer_kwargs)
        self.actor.optimizer = make_optimizer(
            [{"params": actor_params, "name": "actor"}],
            lr=lr,
            **self.optimizer_kwargs,
        )

        self.critic_target = self.make_critic(features_extractor=None)
        self.critic_target.load_state_dict(self.critic.state_dict())
        # With a shared extractor the target actor reads the target critic's extractor phi' (one copy, one Polyak update).
        self.actor_target = self.make_actor(self.critic_target.features_extractor if self.share_features_extractor else None)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.set_training_mode(False)
        self.actor_target.set_training_mode(False)
        for p in (*self.critic_target.parameters(), *self.actor_target.parameters()):
            p.requires_grad_(False)

    def actor_polyak_pairs(self) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
        """(online, target) actor parameters to Polyak-average; without the shared extractor (the critic's pass does it)."""
        if not self.share_features_extractor:
            return list(self.actor.parameters()), list(self.actor_target.parameters())
        online = [p for n, p in self.actor.named_parameters() if not n.startswith("features_extractor.")]
        target = [p for n, p in self.actor_target.named_parameters() if not n.startswith("features_extractor.")]
        return online, target

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            log_std_min=self.actor_kwargs["log_std_min"],
            log_std_max=self.actor_kwargs["log_std_max"],
            log_std_bound=self.actor_kwargs["log_std_bound"],
            critic_std=self.critic_kwargs["critic_std"],
            critic_log_std_bounds=self.critic_kwargs["critic_log_std_bounds"],
            n_critics=self.critic_kwargs["n_critics"],
            share_features_extractor=self.share_features_extractor,
            critic_layer_norm=self.critic_kwargs["layer_norm"],
            lr_schedule=self._dummy_schedule,
            optimizer_class=self.optimizer_class,
            optimizer_kwargs=self.optimizer_kwargs,
            features_extractor_class=self.features_extractor_class,
            features_extractor_kwargs=self.features_extractor_kwargs,
        )
        return data

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> DSACActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return DSACActor(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> GaussianCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return GaussianCritic(**critic_kwargs).to(self.device)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self.actor(observation, deterministic)

    def set_training_mode(self, mode: bool) -> None:
        """Train/eval mode for the online networks (targets always stay in eval mode).

        :param mode: True for training mode
        """
        self.actor.set_training_mode(mode)
        self.critic.set_training_mode(mode)
        self.training = mode


MlpPolicy = DSACPolicy


class CnnPolicy(DSACPolicy):
    """:class:`DSACPolicy` with SB3's ``NatureCNN`` extractor by default (image observations)."""

    def __init__(
        self, *args: Unpack[PolicyArgs], features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any
    ) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(DSACPolicy):
    """:class:`DSACPolicy` with SB3's ``CombinedExtractor`` by default (Dict observations)."""

    def __init__(
        self,
        *args: Unpack[PolicyArgs],
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)
