"""Distributional Soft Actor-Critic (DSAC-v1 and DSAC-T) as a Stable-Baselines3 off-policy algorithm.

DSAC-v1: Duan et al., "Distributional Soft Actor-Critic: Off-Policy Reinforcement Learning for Addressing Value
Estimation Errors", IEEE TNNLS 2021 (arXiv 2001.02811) -- the DSAC of the E-DSAC paper (arXiv 2109.05540).
DSAC-T: Duan et al., "DSAC-T: Distributional Soft Actor-Critic with Three Refinements", arXiv 2310.05858.

The formulas implemented are those of ``docs/dsac.md``; comments cite them.
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import (
    DictReplayBufferSamples,
    GymEnv,
    MaybeCallback,
    ReplayBufferSamples,
    Schedule,
)
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update
from stable_baselines3.common.vec_env import VecEnv

from sb3_edsac.buffers import DriverLabelledDictReplayBuffer, n_step_dict_buffer
from sb3_edsac.driver_guidance import (
    DriverLabelMixin,
    check_driver_bc_coef,
    check_driver_bc_decay,
    check_driver_bc_filter,
    driver_bc_loss,
)
from sb3_edsac.dsac.losses import bounded_target, critic_objective, gaussian_nll, risk_adjusted_value
from sb3_edsac.dsac.policies import CnnPolicy, DSACActor, DSACPolicy, GaussianCritic, MlpPolicy, MultiInputPolicy
from sb3_edsac.fast_path import check_threads, learner_update
from sb3_edsac.reward_scaling import RewardScaleMixin, check_reward_scale
from sb3_edsac.schedules import as_schedule
from sb3_edsac.target_entropy import check_target_entropy_decay, target_entropy_at
from sb3_edsac.validation import finite_float
from sb3_edsac.warmup import (
    WarmupPolicyMixin,
    check_warmup_handover,
    check_warmup_noise_std,
    check_warmup_start,
    check_warmup_steps,
)

SelfDSAC = TypeVar("SelfDSAC", bound="DSAC")

__all__ = ["DSAC", "VARIANTS"]

#: Presets of the two published variants. Algorithm keys are constructor keywords (``None`` there means "take the
#: preset"); ``policy`` keys go into ``policy_kwargs`` unless the user set them.
VARIANTS: dict[str, dict[str, Any]] = {
    # DSAC-v1 as used by the E-DSAC paper: one critic, sampled target for mean and std, fixed TD bound b = 10,
    # standard-normal draw clipped to [-2, 2], smooth log-std bounds (-0.1, 4) critic / (-5, 1) actor (authors' code).
    "v1": {
        "mean_target": "sample",
        "td_bound": 10.0,
        "td_bound_coef": 3.0,
        "sample_clip": 2.0,
        "grad_scaling": False,
        "grad_eps": 0.1,
        "policy": {
            "n_critics": 1,
            "critic_std": "smooth_log_std",
            "critic_log_std_bounds": (-0.1, 4.0),
            "log_std_min": -5.0,
            "log_std_max": 1.0,
            "log_std_bound": "smooth",
        },
    },
    # DSAC-T: twin critics, expected-value substitution for the mean, std target sampled from the critic with the
    # smaller mean (draw clipped to [-3, 3]), adaptive TD bound 3 * sigma_bar, variance-based gradient scaling (eps 0.1).
    "t": {
        "mean_target": "expected",
        "td_bound": "adaptive",
        "td_bound_coef": 3.0,
        "sample_clip": 3.0,
        "grad_scaling": True,
        "grad_eps": 0.1,
        "policy": {
            "n_critics": 2,
            "critic_std": "softplus",
            "log_std_min": -20.0,
            "log_std_max": 0.5,
            "log_std_bound": "clamp",
        },
    },
}


def check_risk_coef(value: Any) -> float:
    """Validate ``risk_coef`` (a finite float >= 0, in critic standard deviations) and return it as a float.

    :param value: the requested pessimism of the policy objective
    :raises ValueError: when it is not a finite number >= 0
    """
    return finite_float("risk_coef", value, at_least=0.0, hint="0: the papers' risk-neutral policy")


def _parse_auto_ent_coef(value: str) -> float:
    """Initial alpha of ``"auto"`` (1.0) or ``"auto_<init>"``; anything else is an error naming the value."""
    if value == "auto":
        return 1.0
    head, _, tail = value.partition("_")
    try:
        init = float(tail) if head == "auto" else float("nan")
    except ValueError:
        init = float("nan")
    if not init > 0.0:
        raise ValueError(f"ent_coef={value!r}: expected 'auto', 'auto_<init>' with init > 0, or a float")
    return init


class DSAC(DriverLabelMixin, WarmupPolicyMixin, RewardScaleMixin, OffPolicyAlgorithm):
    """Distributional Soft Actor-Critic, variants DSAC-v1 (``variant="v1"``) and DSAC-T (``variant="t"``).

    The critic learns a Gaussian soft-return distribution ``N(mu, sigma^2)`` (DSAC eq. 8). Each gradient step:

    1. Target: ``a', log pi' ~ pi_target(s')``, ``(mu'_j, sigma'_j) = Z_target_j(s', a')``, ``z ~ clip(N(0, 1), +-c)``,
       ``j* = argmin_j mu'_j`` (per sample), sampled target ``y_z = r + g (1 - d)(mu'_j* + z sigma'_j* - alpha log pi')``
       and mean target ``y_q = y_z`` (v1) or ``r + g (1 - d)(min_j mu'_j - alpha log pi')`` (DSAC-T, expected value
       substitution). ``g`` is ``gamma**n`` with n-step returns.
    2. TD bound: ``y_b = sg(mu) + clip(y_z - sg(mu), -b, b)`` with fixed ``b`` (v1, default 10) or
       ``b_i = td_bound_coef * sigma_bar_i`` (DSAC-T), ``sigma_bar_i`` the EMA (rate ``tau_b``) of critic i's
       batch-mean sigma.
    3. Critic loss (v1, DSAC eq. 12 with the bound): ``mean[(mu - y_q)^2 / (2 sg(sigma)^2) + (sg(mu) - y_b)^2 /
       (2 sigma^2) + log sigma]``; with ``grad_scaling`` (DSAC-T eq. 22-23) a surrogate whose gradients are
       ``dL/dmu = -(sigma_bar^2 + eps)(y_q - mu) / (sigma^2 + eps)`` and
       ``dL/dsigma = -(sigma_bar^2 + eps)((mu - y_b)^2 - sigma^2) / (sigma^3 + eps)``.
    4. Every ``policy_delay`` critic updates: actor loss ``mean[alpha log pi(a|s) - min_i mu_i(s, a)]`` (with
       ``risk_coef`` k > 0: ``min_i (mu_i - k sigma_i)``, not in the papers), entropy
       coefficient loss ``-log alpha (sg(log pi) + target_entropy)``, Polyak update of the target critic and actor.

    ``r`` is the reward as stored in the replay buffer, ``reward_scale`` times the env's reward, so ``mu``, ``sigma``,
    ``b`` and the logged ``train/`` values are in scaled reward units, while the episode returns (``Monitor``,
    ``rollout/ep_rew_mean``, evaluations) stay in the env's units.

    ``train/critic_loss`` is always the true Gaussian NLL of the sampled target under the current critic (the DSAC-T
    surrogate's value is not an NLL); the optimised objective is ``train/critic_objective``.

    :param policy: the policy model to use (``"MlpPolicy"``, ``"CnnPolicy"``, ``"MultiInputPolicy"`` or a class)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param variant: ``"v1"`` (DSAC of the E-DSAC paper) or ``"t"`` (DSAC-T); presets in :data:`VARIANTS`, every knob
        below overrides its preset
    :param learning_rate: default learning rate of every optimizer: a float, a callable of the remaining progress
        (1 -> 0), ``"lin_<v>"`` or ``"cos_<start>_<end>"``
    :param actor_learning_rate: learning rate of the actor (default: ``learning_rate``), same forms
    :param critic_learning_rate: learning rate of the critic heads (default: ``learning_rate``), same forms
    :param encoder_learning_rate: learning rate of the critic's features extractor, i.e. the shared encoder with
        ``share_features_extractor=True`` (default: ``critic_learning_rate``), same forms
    :param ent_coef_learning_rate: learning rate of the entropy coefficient (default: ``learning_rate``), same forms
    :param buffer_size: size of the replay buffer (transitions)
    :param learning_starts: how many steps to collect before learning starts
    :param batch_size: minibatch size of each gradient update
    :param tau: Polyak coefficient of the target networks (critic, actor and, when shared, the encoder)
    :param gamma: discount factor
    :param train_freq: update the model every ``train_freq`` steps, or ``(n, "step" | "episode")``
    :param gradient_steps: gradient steps per rollout (``-1``: as many as environment steps); the policy delay counts
        individual gradient steps, so it stays correct for any value
    :param action_noise: optional action noise for exploration
    :param replay_buffer_class: replay buffer class (auto-selected if ``None``)
    :param replay_buffer_kwargs: keyword arguments of the replay buffer
    :param optimize_memory_usage: memory-efficient replay buffer variant
    :param n_steps: n-step returns (the buffer's per-sample discounts ``gamma**n`` replace ``gamma`` in the targets);
        with Dict observations (SB3 refuses them) the buffer is :class:`sb3_edsac.buffers.NStepDictReplayBuffer`
    :param ent_coef: entropy coefficient alpha: ``"auto"`` (learned from 1.0), ``"auto_<init>"`` (learned from
        ``init``; DSAC-T's authors start at e: ``"auto_2.718"``) or a float (fixed)
    :param target_entropy: target entropy of the learned alpha (``"auto"``: ``-dim(action)``; nats)
    :param target_entropy_final: the target entropy reached at the end of ``target_entropy_decay`` (nats; ``None`` =
        constant ``target_entropy``, the paper's setting; :mod:`sb3_edsac.target_entropy`)
    :param target_entropy_decay: ``(start, end)`` env steps over which the target entropy falls linearly from
        ``target_entropy`` to ``target_entropy_final`` (``None`` with ``target_entropy_final=None``)
    :param policy_delay: critic updates per actor / alpha / target update (m = 2 in both papers)
    :param tau_b: EMA rate of ``sigma_bar`` (default: ``tau``)
    :param mean_target: ``"sample"`` (v1) or ``"expected"`` (DSAC-T) target for the mean
    :param td_bound: fixed TD bound ``b`` (float, v1: 10) or ``"adaptive"`` (``td_bound_coef * sigma_bar``, DSAC-T)
    :param td_bound_coef: factor of the adaptive bound (3 in DSAC-T)
    :param sample_clip: clip of the standard-normal draw of the sampled target (v1: 2, DSAC-T: 3)
    :param grad_scaling: DSAC-T's variance-based critic gradient adjustment (else the v1 NLL loss)
    :param grad_eps: epsilon of the gradient adjustment (0.1)
    :param reward_scale: factor (> 0, dimensionless) applied to every reward as it enters the replay buffer, so the
        critic learns ``reward_scale * r`` (the DSAC authors use 0.2 with b = 10); the returns logged stay unscaled
    :param risk_coef: pessimism of the policy objective, in critic standard deviations (>= 0; 0, the default, is the
        papers' risk-neutral ``min_i mu_i``): the actor maximises ``min_i (mu_i - risk_coef sigma_i) - alpha log pi``,
        a lower quantile of the learned Gaussian return (1.645: its 5 % quantile). The critic and its targets are
        unchanged (it still learns the distribution of the soft return); only the policy improvement is risk-averse.
        Not in either paper: a use of the distributional critic for safety (BENCHMARKS.md measures it)
    :param driver_bc_coef: weight lambda (>= 0; critic units per squared scaled action) of a Q-filtered
        behaviour-cloning term toward ``label_policy``'s actions (set on the model before ``learn``, e.g. the IDM + MOBIL
        driver with ``lane_memory=False``), asked at every env step and stored with the transition: the actor loss gains
        ``lambda * mean[1[V(s, a_d) > V(s, a_pi)] ||a_pi - a_d||^2]`` (:mod:`sb3_edsac.driver_guidance`; 0, the default,
        is the papers' actor loss). Needs Dict observations (the labelled buffer is an n-step Dict buffer)
    :param driver_bc_filter: ``"q"`` (the Q-filter above, default) or ``"none"`` (every labelled sample pulls: the
        actor tethered to the driver, deviating where the critic's gain outweighs lambda's pull)
    :param driver_bc_coef_final: lambda at and after the end of ``driver_bc_decay`` (>= 0; ``None`` = a constant
        ``driver_bc_coef``)
    :param driver_bc_decay: ``(start, end)``: the env steps over which lambda moves linearly from ``driver_bc_coef`` to
        ``driver_bc_coef_final`` (``None`` with ``driver_bc_coef_final=None``; a ramp over env steps, so a resumed run
        continues it)
    :param warmup_steps: env steps at the start of training acted by ``warmup_policy`` (set on the model before
        ``learn``, e.g. the IDM + MOBIL driver) instead of the learner; updates still start at ``learning_starts``
        (:mod:`sb3_edsac.warmup`; 0 = none, the paper's setting)
    :param warmup_noise_std: standard deviation of Gaussian noise added to the warm-up policy's actions, in the scaled
        action units [-1, 1] (one number or one per action dimension; 0 = none)
    :param warmup_handover: a per-episode hand-over instead of a block warm-up: ``warmup_policy`` drives only the first
        ``h`` env steps of each episode, ``h`` falling linearly from this value to 0 at ``warmup_steps``, the learner the
        rest (env steps; 0 = the warm-up policy drives the whole warm-up; :mod:`sb3_edsac.warmup`)
    :param warmup_start: env step at which ``warmup_policy`` starts acting (before it SB3's own sampling, uniform until
        ``learning_starts``; 0 = from the first step)
    :param torch_threads: torch threads during each gradient update (restored afterwards): None (the
        ``SB3_EDSAC_TORCH_THREADS`` environment variable, else the process's setting), ``"auto"`` (the CPUs in the
        process's affinity mask) or an int >= 1; see :mod:`sb3_edsac.fast_path`
    :param use_sde: not supported (raises): gSDE noise would have to be shared with the target policy
    :param stats_window_size: window size of the rollout logging (episodes)
    :param tensorboard_log: tensorboard log folder (None: no tensorboard)
    :param policy_kwargs: keyword arguments of the policy (see :class:`~sb3_edsac.dsac.policies.DSACPolicy`);
        they override the variant's policy preset
    :param verbose: 0 no output, 1 info, 2 debug
    :param seed: seed of the pseudo random generators
    :param device: torch device (``"auto"``: GPU if available)
    :param _init_setup_model: build the networks at creation
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: DSACPolicy
    actor: DSACActor
    actor_target: DSACActor
    critic: GaussianCritic
    critic_target: GaussianCritic
    variant: str
    mean_target: str
    td_bound: float | str
    td_bound_coef: float
    sample_clip: float
    grad_scaling: bool
    grad_eps: float
    policy_delay: int
    tau_b: float
    reward_scale: float
    # A class default, so models saved before the knob existed load as risk-neutral.
    risk_coef: float = 0.0
    driver_bc_coef: float = 0.0
    driver_bc_filter: str = "q"
    driver_bc_coef_final: float | None = None
    driver_bc_decay: tuple[int, int] | None = None
    torch_threads: int | str | None

    def __init__(
        self,
        policy: str | type[DSACPolicy],
        env: GymEnv | str,
        variant: str = "t",
        learning_rate: float | str | Schedule = 3e-4,
        actor_learning_rate: float | str | Schedule | None = None,
        critic_learning_rate: float | str | Schedule | None = None,
        encoder_learning_rate: float | str | Schedule | None = None,
        ent_coef_learning_rate: float | str | Schedule | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_entropy: str | float = "auto",
        target_entropy_final: float | None = None,
        target_entropy_decay: tuple[int, int] | None = None,
        policy_delay: int = 2,
        tau_b: float | None = None,
        mean_target: str | None = None,
        td_bound: float | str | None = None,
        td_bound_coef: float | None = None,
        sample_clip: float | None = None,
        grad_scaling: bool | None = None,
        grad_eps: float | None = None,
        reward_scale: float = 1.0,
        risk_coef: float = 0.0,
        driver_bc_coef: float = 0.0,
        driver_bc_filter: str = "q",
        driver_bc_coef_final: float | None = None,
        driver_bc_decay: tuple[int, int] | None = None,
        warmup_steps: int = 0,
        warmup_noise_std: float | tuple[float, ...] = 0.0,
        warmup_handover: int = 0,
        warmup_start: int = 0,
        torch_threads: int | str | None = None,
        use_sde: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant={variant!r}: expected one of {sorted(VARIANTS)}")
        if use_sde:
            raise ValueError(
                "use_sde=True: DSAC does not support gSDE (the target policy would need the online policy's noise "
                "matrix); use action_noise or the default Gaussian exploration"
            )
        reward_scale = check_reward_scale(reward_scale)
        warmup_steps = check_warmup_steps(warmup_steps)
        warmup_noise_std = check_warmup_noise_std(warmup_noise_std)
        warmup_handover = check_warmup_handover(warmup_handover)
        warmup_start = check_warmup_start(warmup_start, warmup_steps)
        target_entropy_final, target_entropy_decay = check_target_entropy_decay(target_entropy_final, target_entropy_decay)
        preset = VARIANTS[variant]
        policy_kwargs = dict(policy_kwargs or {})
        for key, value in preset["policy"].items():
            policy_kwargs.setdefault(key, value)

        super().__init__(
            policy,
            env,
            learning_rate,  # type: ignore[arg-type]  # SB3 says float | Schedule; _setup_lr_schedule parses strings
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            use_sde=False,
            sde_support=False,
            supported_action_spaces=(spaces.Box,),
            support_multi_env=True,
        )
        self.variant = variant
        self.reward_scale = reward_scale
        self.risk_coef = check_risk_coef(risk_coef)
        self.driver_bc_coef = check_driver_bc_coef(driver_bc_coef)
        self.driver_bc_filter = check_driver_bc_filter(driver_bc_filter)
        self.driver_bc_coef_final, self.driver_bc_decay = check_driver_bc_decay(driver_bc_coef_final, driver_bc_decay)
        self.warmup_steps = warmup_steps
        self.warmup_noise_std = warmup_noise_std
        self.warmup_handover = warmup_handover
        self.warmup_start = warmup_start
        self.torch_threads = check_threads(torch_threads)

        def pick(name: str, value: Any) -> Any:
            return preset[name] if value is None else value

        self.mean_target = pick("mean_target", mean_target)
        self.td_bound = pick("td_bound", td_bound)
        self.td_bound_coef = float(pick("td_bound_coef", td_bound_coef))
        self.sample_clip = float(pick("sample_clip", sample_clip))
        self.grad_scaling = bool(pick("grad_scaling", grad_scaling))
        self.grad_eps = float(pick("grad_eps", grad_eps))
        self.policy_delay = policy_delay
        self.tau_b = float(tau if tau_b is None else tau_b)
        self.actor_learning_rate = actor_learning_rate
        self.critic_learning_rate = critic_learning_rate
        self.encoder_learning_rate = encoder_learning_rate
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self._check_arguments()

        self.target_entropy = target_entropy
        self.target_entropy_final = target_entropy_final
        self.target_entropy_decay = target_entropy_decay
        self.log_ent_coef: th.Tensor | None = None
        self.ent_coef = ent_coef
        self.ent_coef_optimizer: th.optim.Adam | None = None

        if _init_setup_model:
            self._setup_model()

    def _check_arguments(self) -> None:
        if self.mean_target not in ("sample", "expected"):
            raise ValueError(f"mean_target={self.mean_target!r}: expected 'sample' or 'expected'")
        if isinstance(self.td_bound, str):
            if self.td_bound != "adaptive":
                raise ValueError(f"td_bound={self.td_bound!r}: expected a positive float or 'adaptive'")
        elif not float(self.td_bound) > 0:
            raise ValueError(f"td_bound={self.td_bound!r}: a fixed TD bound must be > 0")
        if not self.td_bound_coef > 0:
            raise ValueError(f"td_bound_coef={self.td_bound_coef}: must be > 0")
        if not self.sample_clip > 0:
            raise ValueError(f"sample_clip={self.sample_clip}: must be > 0")
        if not self.grad_eps >= 0:
            raise ValueError(f"grad_eps={self.grad_eps}: must be >= 0")
        if not (isinstance(self.policy_delay, int | np.integer) and self.policy_delay >= 1):
            raise ValueError(f"policy_delay={self.policy_delay!r}: must be an integer >= 1")
        if not 0.0 < self.tau_b <= 1.0:
            raise ValueError(f"tau_b={self.tau_b}: must be in (0, 1]")

    def _setup_lr_schedule(self) -> None:
        # One schedule per optimizer group; strings such as "cos_8e-5_4e-5" are accepted everywhere.
        self.lr_schedule = as_schedule(self.learning_rate, "learning_rate")
        critic = (
            self.lr_schedule
            if self.critic_learning_rate is None
            else as_schedule(self.critic_learning_rate, "critic_learning_rate")
        )
        self.lr_schedules: dict[str, Schedule] = {
            "actor": self.lr_schedule
            if self.actor_learning_rate is None
            else as_schedule(self.actor_learning_rate, "actor_learning_rate"),
            "critic": critic,
            "encoder": critic
            if self.encoder_learning_rate is None
            else as_schedule(self.encoder_learning_rate, "encoder_learning_rate"),
            "ent_coef": self.lr_schedule
            if self.ent_coef_learning_rate is None
            else as_schedule(self.ent_coef_learning_rate, "ent_coef_learning_rate"),
        }

    def _setup_model(self) -> None:
        # Also checked here: SB3's load (and so ``--resume --hyperparams risk_coef:...``) sets attributes without __init__.
        self.risk_coef = check_risk_coef(self.risk_coef)
        self.driver_bc_coef = check_driver_bc_coef(self.driver_bc_coef)
        self.driver_bc_filter = check_driver_bc_filter(self.driver_bc_filter)
        self.driver_bc_coef_final, self.driver_bc_decay = check_driver_bc_decay(
            self.driver_bc_coef_final, self.driver_bc_decay
        )
        self._select_labelled_buffer()
        with n_step_dict_buffer(self):
            super()._setup_model()
        self._create_aliases()
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        self.actor_batch_norm_stats = get_parameters_by_name(self.actor, ["running_"])
        self.actor_batch_norm_stats_target = get_parameters_by_name(self.actor_target, ["running_"])
        self._actor_polyak = self.policy.actor_polyak_pairs()

        if self.target_entropy == "auto":
            env = cast(VecEnv, self.env)  # "auto" is resolved for a model built with an env (a loaded one has a float)
            shape = cast(tuple[int, ...], env.action_space.shape)  # the action space is a Box, which has a shape
            self.target_entropy = float(-np.prod(shape).astype(np.float32))
        else:
            self.target_entropy = float(self.target_entropy)

        if isinstance(self.ent_coef, str) and self.ent_coef.startswith("auto"):
            init_value = _parse_auto_ent_coef(self.ent_coef)
            # Optimise log(alpha), as SB3 (https://github.com/rail-berkeley/softlearning/issues/37).
            self.log_ent_coef = th.log(th.ones(1, device=self.device) * init_value).requires_grad_(True)
            self.ent_coef_optimizer = th.optim.Adam(
                [{"params": [self.log_ent_coef], "name": "ent_coef"}], lr=self.lr_schedules["ent_coef"](1)
            )
        else:
            try:
                value = float(self.ent_coef)
            except ValueError as e:
                raise ValueError(f"ent_coef={self.ent_coef!r}: expected 'auto', 'auto_<init>' or a float") from e
            self.ent_coef_tensor = th.tensor(value, device=self.device)

    def _select_labelled_buffer(self) -> None:
        """With driver labels (lambda > 0 somewhere on its ramp): the replay buffer that keeps them (checked, not guessed)."""
        if not self.uses_driver_labels:
            return
        if not isinstance(self.observation_space, spaces.Dict):
            raise ValueError(
                f"driver_bc_coef={self.driver_bc_coef}: the driver labels are kept by a Dict-observation buffer; the "
                f"observation space is {type(self.observation_space).__name__}"
            )
        cls = self.replay_buffer_class
        if cls is None:
            self.replay_buffer_class = DriverLabelledDictReplayBuffer
            self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, "n_steps": self.n_steps, "gamma": self.gamma}
        elif not (isinstance(cls, type) and issubclass(cls, DriverLabelledDictReplayBuffer)):
            raise ValueError(
                f"driver_bc_coef={self.driver_bc_coef}: replay_buffer_class {getattr(cls, '__name__', cls)} keeps no "
                "driver labels (leave it unset, or use sb3_edsac.buffers.DriverLabelledDictReplayBuffer)"
            )

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.actor_target = self.policy.actor_target
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _optimizers(self) -> list[th.optim.Optimizer]:
        optimizers: list[th.optim.Optimizer] = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        return optimizers

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """Set every parameter group's rate from its own schedule (actor, critic, encoder, ent_coef)."""
        progress = self._current_progress_remaining
        self.logger.record("train/learning_rate", self.lr_schedule(progress))
        if not isinstance(optimizers, list):
            optimizers = [optimizers]
        for optimizer in optimizers:
            for group in optimizer.param_groups:
                name = group.get("name")
                schedule = self.lr_schedules.get(name, self.lr_schedule) if name else self.lr_schedule
                group["lr"] = schedule(progress)
        for name, schedule in self.lr_schedules.items():
            self.logger.record(f"train/lr_{name}", schedule(progress))

    def _td_bound(self) -> th.Tensor | float:
        if self.td_bound == "adaptive":
            return self.td_bound_coef * self.critic.sigma_bar  # (n_critics,), DSAC-T: b_i = 3 sigma_bar_i
        return float(self.td_bound)

    def _target_noise(self, like: th.Tensor) -> th.Tensor:
        """The unclipped standard-normal draw ``z`` of the sampled target (dimensionless), shaped like ``like``.

        A method of its own so that tests can substitute a known draw.

        :param like: tensor whose shape, dtype and device the draw takes, ``(batch, 1)``
        :return: ``N(0, 1)`` samples
        """
        return th.randn_like(like)

    @th.no_grad()
    def _targets(
        self, data: ReplayBufferSamples | DictReplayBufferSamples, ent_coef: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """Sampled target ``y_z`` and mean target ``y_q``, each ``(batch, 1)`` (see the class docstring, step 1)."""
        discounts = data.discounts if data.discounts is not None else self.gamma
        # Target policy and target critic (theta', omega' and, with a shared encoder, phi').
        next_features = self.critic_target.features(data.next_observations)
        shared = self.policy.share_features_extractor
        actor_next_features = next_features if shared else self.actor_target.features(data.next_observations)
        next_actions, next_log_prob = self.actor_target.action_log_prob_from_features(actor_next_features)
        mu_next, sigma_next = self.critic_target.from_features(next_features, next_actions)
        idx = th.argmin(mu_next, dim=1, keepdim=True)  # the critic with the smaller mean, per sample (DSAC-T)
        mu_sel = mu_next.gather(1, idx)
        sigma_sel = sigma_next.gather(1, idx)
        z = self._target_noise(mu_sel).clamp(-self.sample_clip, self.sample_clip)  # clipped N(0, 1) draw
        soft = -ent_coef * next_log_prob.reshape(-1, 1)
        not_done = (1.0 - data.dones) * discounts
        y_z = data.rewards + not_done * (mu_sel + z * sigma_sel + soft)
        if self.mean_target == "expected":
            return y_z, data.rewards + not_done * (mu_sel + soft)
        return y_z, y_z

    @learner_update  # the update scope: bf16 feature nets where enabled, the learner's torch threads
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self._optimizers())
        shared = self.policy.share_features_extractor
        logs: dict[str, list[float]] = {
            k: []
            for k in (
                "critic_loss",
                "critic_objective",
                "actor_loss",
                "ent_coef",
                "ent_coef_loss",
                "q_mean",
                "sigma_mean",
                "bc_loss",
                "bc_fraction",
            )
        }
        clip_fractions: list[th.Tensor] = []
        bc_coef = self.current_driver_bc_coef()  # lambda of this train() call (its ramp moves with env steps)
        critic_params = list(self.critic.parameters())

        for _ in range(gradient_steps):
            # Count inside the loop so the delay is right for any gradient_steps (TD3 does the same).
            self._n_updates += 1
            data = self.replay_buffer.sample(  # type: ignore[union-attr]  # SB3's Optional: set by _setup_model
                batch_size, env=self._vec_normalize_env
            )
            ent_coef = th.exp(self.log_ent_coef.detach()) if self.log_ent_coef is not None else self.ent_coef_tensor

            y_z, y_q = self._targets(data, ent_coef)

            features = self.critic.features(data.observations)
            mu, sigma = self.critic.from_features(features, data.actions)  # (batch, n_critics)
            self.critic.update_sigma_bar(sigma, self.tau_b)
            mu_d, sigma_d = mu.detach(), sigma.detach()
            y_b, clipped = bounded_target(y_z, mu, self._td_bound())
            clip_fractions.append(clipped.float().mean())
            objective = critic_objective(mu, sigma, y_q, y_b, self.grad_scaling, self.critic.sigma_bar, self.grad_eps)

            self.critic.optimizer.zero_grad()
            objective.backward()
            self.critic.optimizer.step()

            logs["critic_loss"].append(gaussian_nll(y_z, mu_d, sigma_d).item())
            logs["critic_objective"].append(objective.item())
            logs["q_mean"].append(mu_d.mean().item())
            logs["sigma_mean"].append(sigma_d.mean().item())
            logs["ent_coef"].append(float(ent_coef))

            if self._n_updates % self.policy_delay == 0:
                # Policy update: s = U(O; phi) is fixed (detached) when the critic owns the encoder (E-DSAC).
                actor_features = features.detach() if shared else self.actor.features(data.observations)
                mean_actions, log_std = self.actor.dist_params_from_features(actor_features)  # once, also for the BC term
                actions_pi, log_prob = self.actor.action_log_prob_from_params(mean_actions, log_std)
                log_prob = log_prob.reshape(-1, 1)
                for p in critic_params:  # no gradient into the critic from the actor loss
                    p.requires_grad_(False)
                mu_pi, sigma_pi = self.critic.from_features(features.detach(), actions_pi)
                for p in critic_params:
                    p.requires_grad_(True)
                # Risk-neutral (the papers): min_i mu_i. With risk_coef k: min_i (mu_i - k sigma_i), the policy climbs a
                # lower quantile of the learned return distribution (k = 1.645: its 5 % quantile) instead of its mean.
                actor_loss = (ent_coef * log_prob - risk_adjusted_value(mu_pi, sigma_pi, self.risk_coef)).mean()
                if self.uses_driver_labels:
                    bc_loss, bc_fraction = self._driver_bc(data, features.detach(), th.tanh(mean_actions))
                    actor_loss = actor_loss + bc_coef * bc_loss
                    logs["bc_loss"].append(bc_loss.item())
                    logs["bc_fraction"].append(bc_fraction.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                logs["actor_loss"].append(actor_loss.item())

                if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                    target_entropy = self.current_target_entropy()
                    ent_coef_loss = -(self.log_ent_coef * (log_prob.detach() + target_entropy)).mean()
                    self.ent_coef_optimizer.zero_grad()
                    ent_coef_loss.backward()
                    self.ent_coef_optimizer.step()
                    logs["ent_coef_loss"].append(ent_coef_loss.item())

                # Targets: critic (with the encoder phi' once) and policy, then batch-norm statistics.
                polyak_update(critic_params, self.critic_target.parameters(), self.tau)
                polyak_update(self._actor_polyak[0], self._actor_polyak[1], self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in logs.items():
            if values:
                self.logger.record(f"train/{key}", float(np.mean(values)))
        if clip_fractions:
            self.logger.record("train/td_clip_fraction", th.stack(clip_fractions).mean().item())
        for i, value in enumerate(self.critic.sigma_bar.tolist()):
            self.logger.record(f"train/running_sigma_{i}", value)
        self.logger.record("train/target_entropy", self.current_target_entropy())
        if self.uses_driver_labels:
            self.logger.record("train/bc_coef", bc_coef)

    def _critic_value(self, features: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """The score the actor climbs (:func:`risk_adjusted_value`), ``(batch, 1)``, without gradient."""
        with th.no_grad():
            return risk_adjusted_value(*self.critic.from_features(features, actions), self.risk_coef)

    def _driver_bc(self, data: Any, critic_features: th.Tensor, actor_action: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Behaviour cloning toward the batch's driver labels, Q-filtered or not (:func:`driver_bc_loss`).

        :param data: the sampled batch (:class:`~sb3_edsac.buffers.DriverLabelledSamples`)
        :param critic_features: the critic's features of the batch's observations (detached)
        :param actor_action: the actor's deterministic action ``tanh(mean)`` (scaled units, with gradient), from the
            same forward pass as the policy loss's draw
        :return: ``(loss with gradient into the actor, fraction of the batch pulled toward its label)``
        """
        labels = data.driver_actions
        if self.driver_bc_filter == "none":
            return driver_bc_loss(actor_action, labels, None, None)
        filled = th.where(th.isfinite(labels), labels, th.zeros_like(labels))
        value_driver = self._critic_value(critic_features, filled)
        value_actor = self._critic_value(critic_features, actor_action.detach())
        return driver_bc_loss(actor_action, labels, value_driver, value_actor)

    def current_target_entropy(self) -> float:
        """The alpha loss's target entropy now (nats): ``target_entropy``, or on its way to ``target_entropy_final``."""
        initial = cast(float, self.target_entropy)  # a float since _setup_model
        return target_entropy_at(initial, self.target_entropy_final, self.target_entropy_decay, self.num_timesteps)

    def learn(
        self: SelfDSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfDSAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "actor", "actor_target", "critic", "critic_target", "_actor_polyak"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.ent_coef_optimizer is not None:
            saved_pytorch_variables = ["log_ent_coef"]
            state_dicts.append("ent_coef_optimizer")
        else:
            saved_pytorch_variables = ["ent_coef_tensor"]
        return state_dicts, saved_pytorch_variables
