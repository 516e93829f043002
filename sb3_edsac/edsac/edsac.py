"""E-DSAC: Encoding Distributional Soft Actor-Critic (Duan et al., arXiv 2109.05540).

DSAC (the paper's DSAC-v1 by default) whose state is the permutation-invariant ESC encoding of a variable-size set
of surrounding vehicles, with the encoder trained by the critic loss (see :mod:`sb3_edsac.edsac.policies`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule

from sb3_edsac.dsac.dsac import DSAC
from sb3_edsac.edsac.policies import EDSACPolicy, MultiInputPolicy

__all__ = ["EDSAC"]


class EDSAC(DSAC):
    """E-DSAC with the paper's Table II defaults.

    ``EDSAC("MultiInputPolicy", env)`` trains on a set observation ``Dict(vehicles=(N_max, d1), mask=(N_max,),
    ego=(d2,))``. Defaults (Table II): DSAC-v1, batch 256, Adam with cosine annealing of every rate (value and
    feature 8e-5 -> 4e-5, policy 5e-5 -> 4e-5, alpha 1e-4 -> 4e-5), gamma 0.99, policy/target/alpha update every
    m = 2 value updates, tau = 0.001, target entropy ``-dim(A)`` (= -2 for the paper's action), 5 x 128 GELU nets.
    ``variant="t"`` gives E-DSAC on DSAC-T.

    E-DSAC (M = 6), the paper's variant that encodes only the six nearest vehicles:
    ``policy_kwargs=dict(features_extractor_kwargs=dict(nearest_k=6))``. The paper's DSAC baseline is
    ``DSAC("MultiInputPolicy", env, variant="v1", policy_kwargs=dict(features_extractor_class=FixedPermutationExtractor))``.

    All keywords are those of :class:`~sb3_edsac.dsac.DSAC` (see its docstring for each one); only the defaults differ:

    :param policy: ``"MultiInputPolicy"`` (:class:`~sb3_edsac.edsac.policies.EDSACPolicy`) or a policy class
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param variant: ``"v1"`` (the paper's DSAC) or ``"t"`` (DSAC-T)
    :param learning_rate: default rate of every optimizer (cosine 8e-5 -> 4e-5)
    :param actor_learning_rate: policy rate (cosine 5e-5 -> 4e-5)
    :param critic_learning_rate: value rate (cosine 8e-5 -> 4e-5)
    :param encoder_learning_rate: feature-net rate (default: ``critic_learning_rate``, as Table II)
    :param ent_coef_learning_rate: alpha rate (cosine 1e-4 -> 4e-5)
    :param buffer_size: replay buffer size (transitions)
    :param learning_starts: steps collected before learning starts
    :param batch_size: minibatch size (256)
    :param tau: Polyak coefficient of all target networks (0.001)
    :param gamma: discount factor (0.99)
    :param train_freq: update the model every ``train_freq`` steps
    :param gradient_steps: gradient steps per rollout
    :param action_noise: optional action noise
    :param replay_buffer_class: replay buffer class (DictReplayBuffer is chosen automatically)
    :param replay_buffer_kwargs: replay buffer keyword arguments
    :param optimize_memory_usage: memory-efficient buffer (not available with Dict observations)
    :param n_steps: n-step returns (SB3 does not support them with Dict observations)
    :param ent_coef: entropy coefficient (``"auto"``)
    :param target_entropy: target entropy (``"auto"`` = ``-dim(A)``)
    :param policy_delay: value updates per policy/target/alpha update (m = 2)
    :param tau_b: EMA rate of the running sigma (default ``tau``)
    :param mean_target: override of the variant's mean target
    :param td_bound: override of the variant's TD bound
    :param td_bound_coef: override of the adaptive bound's factor
    :param sample_clip: override of the clip of the target's normal draw
    :param grad_scaling: override of DSAC-T's gradient adjustment
    :param grad_eps: override of the adjustment's epsilon
    :param use_sde: not supported (raises)
    :param stats_window_size: rollout logging window (episodes)
    :param tensorboard_log: tensorboard folder
    :param policy_kwargs: policy keywords (see :class:`~sb3_edsac.edsac.policies.EDSACPolicy`)
    :param verbose: verbosity level
    :param seed: random seed
    :param device: torch device
    :param _init_setup_model: build the networks at creation
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MultiInputPolicy": MultiInputPolicy}
    policy: EDSACPolicy

    def __init__(
        self,
        policy: str | type[EDSACPolicy],
        env: GymEnv | str,
        variant: str = "v1",
        learning_rate: float | str | Schedule = "cos_8e-5_4e-5",
        actor_learning_rate: float | str | Schedule | None = "cos_5e-5_4e-5",
        critic_learning_rate: float | str | Schedule | None = "cos_8e-5_4e-5",
        encoder_learning_rate: float | str | Schedule | None = None,
        ent_coef_learning_rate: float | str | Schedule | None = "cos_1e-4_4e-5",
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.001,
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
        policy_delay: int = 2,
        tau_b: float | None = None,
        mean_target: str | None = None,
        td_bound: float | str | None = None,
        td_bound_coef: float | None = None,
        sample_clip: float | None = None,
        grad_scaling: bool | None = None,
        grad_eps: float | None = None,
        use_sde: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        super().__init__(
            policy,
            env,
            variant=variant,
            learning_rate=learning_rate,
            actor_learning_rate=actor_learning_rate,
            critic_learning_rate=critic_learning_rate,
            encoder_learning_rate=encoder_learning_rate,
            ent_coef_learning_rate=ent_coef_learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_entropy=target_entropy,
            policy_delay=policy_delay,
            tau_b=tau_b,
            mean_target=mean_target,
            td_bound=td_bound,
            td_bound_coef=td_bound_coef,
            sample_clip=sample_clip,
            grad_scaling=grad_scaling,
            grad_eps=grad_eps,
            use_sde=use_sde,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def learn(self, *args: Any, tb_log_name: str = "EDSAC", **kwargs: Any) -> EDSAC:
        return super().learn(*args, tb_log_name=tb_log_name, **kwargs)
