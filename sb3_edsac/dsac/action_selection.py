"""Critic-guided action selection at deployment: the actor proposes, the learned return distribution chooses.

A DSAC / E-DSAC model holds, besides its actor, a critic of the whole return distribution ``N(mu_i(s, a),
sigma_i(s, a)^2)`` (DSAC-v1 eq. 9, DSAC-T's twin critics). The paper deploys the actor's deterministic action
``tanh(mean(s))`` and uses the critic only in training. :class:`CriticGuidedPolicy` is a deployment option that is
not in the papers: at every step it draws ``n_candidates - 1`` actions from the actor's own squashed Gaussian
(the training-time exploration distribution, so candidates stay where the critic was trained), adds the
deterministic action, and takes the candidate with the largest

    score(a) = min_i (mu_i(s, a) - risk_coef * sigma_i(s, a)),

the same pessimistic objective the actor climbs with ``DSAC(risk_coef=...)`` (``risk_coef`` 0: the papers'
risk-neutral ``min_i mu_i``). With ``n_candidates = 1`` it is exactly the model's deterministic ``predict``.
``spread`` widens the draws (the actor's std times ``spread``, so proposals reach actions the trained actor rarely
takes, such as hard braking); ``danger_below`` makes the choice a gate: the deterministic action is kept while its
own score is at least that value and the best candidate is taken only below it (the critic's mean falls from ~45 to
below ~10 in the 2-4 s before a failure on this project's driving task, ``benchmarks/critic_std.py``).
The online critic is used (the one the actor was trained against). Scores are in the critic's units (the scaled
rewards, ``reward_scale`` times the env's). Candidate draws come from a seeded ``torch.Generator``; :meth:`reseed`
restarts them (the evaluation protocol reseeds at every episode), so an evaluation is reproducible.

It needs the critic at run time: :mod:`sb3_edsac.harness.export` exports the actor alone and does not carry it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th

from sb3_edsac.dsac.dsac import DSAC, check_risk_coef
from sb3_edsac.dsac.losses import risk_adjusted_value
from sb3_edsac.validation import finite_float

__all__ = ["CriticGuidedPolicy", "CriticSelection", "check_candidates", "check_danger_below", "check_spread"]


def check_candidates(value: Any) -> int:
    """Validate ``n_candidates`` (an integer >= 1; 1 = the actor's deterministic action alone) and return it.

    :param value: the candidate count
    :return: it as an int
    :raises ValueError: naming the value
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 1:
        raise ValueError(f"n_candidates must be an integer >= 1 (1: the actor's deterministic action), got {value!r}")
    return int(value)


def check_spread(value: Any) -> float:
    """Validate ``spread`` (a finite float > 0, a factor on the actor's standard deviation) and return it.

    :raises ValueError: naming the value
    """
    return finite_float("spread", value, above=0.0, hint="1: the actor's own std")


def check_danger_below(value: Any) -> float | None:
    """Validate ``danger_below`` (``None`` or a finite float, in critic units) and return it.

    :raises ValueError: naming the value
    """
    return None if value is None else finite_float("danger_below", value, hint="None: always choose")


class CriticGuidedPolicy:
    """A DSAC / E-DSAC model whose actions are chosen among actor proposals by the distributional critic.

    SB3's ``predict`` signature, so it drops in wherever a model is evaluated (``sb3-edsac evaluate
    --critic-candidates K``, :func:`sb3_edsac.harness.evaluation.policies.make_policy`).

    :param model: a trained :class:`~sb3_edsac.dsac.DSAC` (E-DSAC included)
    :param n_candidates: actions scored per step, the deterministic one included (>= 1)
    :param risk_coef: pessimism of the score, in critic standard deviations (>= 0)
    :param seed: seed of the candidate draws (:meth:`reseed` restarts them)
    :param spread: factor on the actor's standard deviation for the draws (> 0; 1: the actor's own distribution)
    :param danger_below: keep the deterministic action while its score is at least this (critic units, the scaled
        rewards); ``None``: always take the best candidate
    :raises TypeError: for a model without a distributional critic (SAC, TD3, the E-SAC / E-TD3 / E-DDPG presets)
    :raises ValueError: for a bad ``n_candidates``, ``risk_coef``, ``spread`` or ``danger_below``, naming the value
    """

    model: DSAC
    n_candidates: int
    risk_coef: float
    spread: float
    danger_below: float | None

    def __init__(
        self,
        model: DSAC,
        n_candidates: int = 16,
        risk_coef: float = 0.0,
        seed: int = 0,
        spread: float = 1.0,
        danger_below: float | None = None,
    ) -> None:
        if not isinstance(model, DSAC):
            raise TypeError(
                f"critic-guided selection needs a DSAC / E-DSAC model (a distributional critic); got {type(model).__name__}"
            )
        self.model = model
        self.n_candidates = check_candidates(n_candidates)
        self.risk_coef = check_risk_coef(risk_coef)
        self.spread = check_spread(spread)
        self.danger_below = check_danger_below(danger_below)
        self.generator = th.Generator(device=model.device)
        self.reseed(seed)
        model.policy.set_training_mode(False)

    @property
    def observation_space(self) -> Any:
        """The model's observation space."""
        return self.model.observation_space

    @property
    def action_space(self) -> Any:
        """The model's action space."""
        return self.model.action_space

    def reseed(self, seed: int) -> None:
        """Restart the candidate draws from ``seed``."""
        self.generator.manual_seed(int(seed))

    @th.no_grad()
    def scores(
        self, observation: dict[str, th.Tensor] | th.Tensor, actions: th.Tensor, features: th.Tensor | None = None
    ) -> th.Tensor:
        """``min_i (mu_i - risk_coef sigma_i)`` of each candidate.

        :param observation: a batch of ``B`` observations as tensors (the policy's ``obs_to_tensor``)
        :param actions: ``(B, K, action_dim)`` candidate actions, squashed to [-1, 1]
        :param features: the critic's features of ``observation`` when already computed
        :return: ``(B, K)`` scores in the critic's (scaled reward) units
        """
        critic = self.model.policy.critic
        b, k, dim = actions.shape
        if features is None:
            features = critic.features(observation)
        mean, std = critic.from_features(features.repeat_interleave(k, dim=0), actions.reshape(b * k, dim))
        return risk_adjusted_value(mean, std, self.risk_coef).reshape(b, k)

    @th.no_grad()
    def candidates(self, observation: dict[str, th.Tensor] | th.Tensor, features: th.Tensor | None = None) -> th.Tensor:
        """The deterministic action first, then ``n_candidates - 1`` draws of the actor's squashed Gaussian.

        :param observation: a batch of ``B`` observations as tensors
        :param features: the actor's features of ``observation`` when already computed
        :return: ``(B, n_candidates, action_dim)`` actions in [-1, 1]
        """
        actor = self.model.policy.actor
        if features is None:
            features = actor.features(observation)
        mean, log_std = actor.dist_params_from_features(features)
        noise = th.randn(
            (mean.shape[0], self.n_candidates - 1, mean.shape[1]),
            generator=self.generator,
            device=mean.device,
            dtype=mean.dtype,
        )
        std = self.spread * log_std.exp()
        pre = th.cat([mean[:, None, :], mean[:, None, :] + std[:, None, :] * noise], dim=1)
        return th.tanh(pre)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The best-scoring candidate action, in the env's units (SB3's ``predict`` signature).

        :param observation: one observation or a batch, as the env returns it
        :param state: passed through (the policy has no recurrent state)
        :param episode_start: unused
        :param deterministic: must be True: the choice is a deterministic rule given the seeded candidate draws
        :return: ``(action, state)``
        :raises ValueError: for ``deterministic=False``
        """
        if not deterministic:
            raise ValueError(
                "CriticGuidedPolicy.predict(deterministic=False): the critic's choice is deterministic given the "
                "seeded draws; sample from the model itself for stochastic actions"
            )
        policy = self.model.policy
        obs, vectorized = policy.obs_to_tensor(observation)
        if self.n_candidates == 1:
            with th.no_grad():
                chosen = policy.actor(obs, deterministic=True)
        else:
            with th.no_grad():
                critic_features = policy.critic.features(obs)
            # E-DSAC's actor reads the critic's encoder: one encoder pass per step serves both
            shared = policy.actor.features_extractor is policy.critic.features_extractor
            actions = self.candidates(obs, critic_features if shared else None)
            scores = self.scores(obs, actions, critic_features)
            best = scores.argmax(dim=1)
            if self.danger_below is not None:  # the gate: the deterministic action (index 0) wherever it scores well
                best = th.where(scores[:, 0] >= self.danger_below, th.zeros_like(best), best)
            chosen = actions[th.arange(actions.shape[0], device=actions.device), best]
        out = policy.unscale_action(chosen.float().cpu().numpy().reshape((-1, *self.action_space.shape)))
        return (out if vectorized else out[0]), state

    def __repr__(self) -> str:
        return (
            f"CriticGuidedPolicy({type(self.model).__name__}, n_candidates={self.n_candidates}, risk_coef={self.risk_coef:g})"
        )


@dataclass(frozen=True)
class CriticSelection:
    """The settings of a critic-guided selection, validated; :meth:`wrap` applies them to a model.

    :param n_candidates: actions scored per step, the deterministic one included (1: the model's own action)
    :param risk_coef: pessimism of the score, in critic standard deviations
    :param spread: factor on the actor's standard deviation for the draws
    :param danger_below: keep the deterministic action while its score is at least this (critic units); ``None``:
        always take the best candidate
    :raises ValueError: a bad value, or settings that need candidates (``risk_coef``, ``spread``, ``danger_below``)
        with ``n_candidates = 1``, naming them
    """

    n_candidates: int = 1
    risk_coef: float = 0.0
    spread: float = 1.0
    danger_below: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_candidates", check_candidates(self.n_candidates))
        object.__setattr__(self, "risk_coef", check_risk_coef(self.risk_coef))
        object.__setattr__(self, "spread", check_spread(self.spread))
        object.__setattr__(self, "danger_below", check_danger_below(self.danger_below))
        if self.n_candidates == 1:
            given = {
                "risk_coef": self.risk_coef != 0.0,
                "spread": self.spread != 1.0,
                "danger_below": self.danger_below is not None,
            }
            if any(given.values()):
                names = ", ".join(name for name, on in given.items() if on)
                raise ValueError(f"{names} with n_candidates=1: one candidate leaves nothing to choose")

    @property
    def active(self) -> bool:
        """Whether the selection changes anything (more than one candidate)."""
        return self.n_candidates > 1

    def wrap(self, model: DSAC, seed: int = 0) -> CriticGuidedPolicy:
        """``model`` with these settings.

        :param model: a DSAC / E-DSAC model
        :param seed: seed of the candidate draws
        :return: the critic-guided policy
        """
        return CriticGuidedPolicy(model, self.n_candidates, self.risk_coef, seed, self.spread, self.danger_below)

    def describe(self) -> str:
        """One line for reports: what chose the actions."""
        gate = "" if self.danger_below is None else f", only where the actor's own action scores below {self.danger_below:g}"
        return (
            f"the best of {self.n_candidates} actions (the actor's deterministic one and {self.n_candidates - 1} draws "
            f"of its Gaussian, std x {self.spread:g}) by the critic's min_i (mu_i - {self.risk_coef:g} sigma_i){gate}"
        )
