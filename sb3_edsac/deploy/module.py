"""The deployable decision module of a trained model: dense encoder + deterministic actor head + action rescaling.

:func:`build_deployable` turns a trained DSAC / E-DSAC / E-SAC / E-TD3 / E-DDPG model (any SB3 SAC-, TD3- or
DDPG-style actor over a set observation) into a self-contained, deterministic ``torch.nn.Module``::

    actions = module(vehicles, mask, ego)   # (B, N_max, d1), (B, N_max), (B, d2) float32 -> (B, 2) physical actions

i.e. the encoder (ESC, fixed permutation, or any dict extractor; :mod:`sb3_edsac.deploy.dense`), the actor's mean
head, ``tanh`` and SB3's rescaling ``low + (a + 1) (high - low) / 2`` (``model.predict`` unscales squashed actions the
same way), so the output is in the env's action units ([dxi rad/step, acc_x_exp m/s^2] for the highway task). Inputs
are the env's observation arrays as they are (already scaled by the env).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.sac.policies import Actor as SACActor
from stable_baselines3.td3.policies import Actor as TD3Actor
from torch import nn

from sb3_edsac.deploy.dense import dense_encoder

__all__ = ["OBS_KEYS", "DeployablePolicy", "SquashedMean", "build_deployable"]

OBS_KEYS: tuple[str, str, str] = ("vehicles", "mask", "ego")
"""Input order of the exported module (the set-observation contract of :mod:`sb3_edsac.encoders.sets`)."""


class DeployablePolicy(nn.Module):
    """Encoder + deterministic actor head + rescaling to physical actions.

    :param encoder: module ``(vehicles, mask, ego) -> features``
    :param head: module ``features -> squashed action in [-1, 1]``
    :param low: action lower bounds (physical units)
    :param high: action upper bounds (physical units)
    """

    low: th.Tensor
    high: th.Tensor

    def __init__(self, encoder: nn.Module, head: nn.Module, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__()
        self.encoder = encoder
        self.head = head
        # copies: th.as_tensor would share memory with the action space's arrays
        self.register_buffer("low", th.tensor(np.array(low, dtype=np.float32)))
        self.register_buffer("high", th.tensor(np.array(high, dtype=np.float32)))

    def forward(self, vehicles: th.Tensor, mask: th.Tensor, ego: th.Tensor) -> th.Tensor:
        """Physical actions ``(B, action_dim)`` for a batch of observations.

        :param vehicles: ``(B, N_max, d1)`` rows
        :param mask: ``(B, N_max)`` mask
        :param ego: ``(B, d2)`` ego/road vector
        :return: the actions in the env's units
        """
        squashed = self.head(self.encoder(vehicles, mask, ego))
        # SB3 BasePolicy.unscale_action: low + 0.5 (a + 1) (high - low)
        return self.low + 0.5 * (squashed + 1.0) * (self.high - self.low)


class SquashedMean(nn.Module):
    """SAC/DSAC deterministic action: ``tanh(mu(latent_pi(features)))``.

    :param latent_pi: the actor's latent net (copied)
    :param mu: the actor's mean layer (copied)
    """

    def __init__(self, latent_pi: nn.Module, mu: nn.Module) -> None:
        super().__init__()
        self.latent_pi, self.mu = copy.deepcopy(latent_pi), copy.deepcopy(mu)

    def forward(self, features: th.Tensor) -> th.Tensor:
        """The squashed mean action.

        :param features: ``(B, features_dim)`` encoder output
        :return: ``(B, action_dim)`` in [-1, 1]
        """
        return th.tanh(self.mu(self.latent_pi(features)))


def build_deployable(model: Any) -> DeployablePolicy:
    """The deterministic decision module of a trained model (CPU, eval mode, no gradients).

    :param model: a DSAC, EDSAC, SAC / TD3 / DDPG (incl. E-SAC / E-TD3 / E-DDPG) model, or its policy
    :return: the module ``forward(vehicles, mask, ego) -> physical actions``
    :raises TypeError: unsupported policy or observation space (names what was found)
    """
    policy = getattr(model, "policy", model)
    actor = getattr(policy, "actor", None)
    obs_space, act_space = policy.observation_space, policy.action_space
    if not isinstance(obs_space, spaces.Dict) or set(obs_space.spaces) != set(OBS_KEYS):
        raise TypeError(f"export needs a Dict observation space with keys {OBS_KEYS}, got {obs_space!r}")
    if not isinstance(act_space, spaces.Box):
        raise TypeError(f"export needs a Box action space, got {act_space!r}")
    head: nn.Module
    if isinstance(actor, SACActor):  # SAC, DSAC (DSACActor subclasses it), TQC
        if getattr(actor, "use_sde", False):
            raise TypeError("export of gSDE actors is not supported (use_sde=True)")
        head = SquashedMean(actor.latent_pi, actor.mu)
    elif isinstance(actor, TD3Actor):  # TD3, DDPG: mu ends with Tanh (squash_output=True)
        head = copy.deepcopy(actor.mu)
    else:
        raise TypeError(
            f"unsupported policy {type(policy).__name__} (actor {type(actor).__name__}): expected a SAC-, "
            "DSAC-, TD3- or DDPG-style actor"
        )
    if not getattr(policy, "squash_output", True):
        raise TypeError("export expects a policy with squashed outputs (SB3 SAC/TD3/DDPG/DSAC)")
    module = DeployablePolicy(dense_encoder(actor.features_extractor, OBS_KEYS), head, act_space.low, act_space.high)
    module = module.to("cpu").eval()
    for p in module.parameters():
        p.requires_grad_(False)
    return module
