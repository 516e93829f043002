"""E-DSAC: Encoding Distributional Soft Actor-Critic (Duan et al., arXiv 2109.05540).

DSAC (the paper's DSAC-v1 by default) whose state is the permutation-invariant ESC encoding of a variable-size set
of surrounding vehicles, with the encoder trained by the critic loss (see :mod:`sb3_edsac.edsac.policies`).
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule

from sb3_edsac.dsac.dsac import DSAC
from sb3_edsac.edsac.policies import EDSACPolicy, MultiInputPolicy

__all__ = ["EDSAC"]

SelfEDSAC = TypeVar("SelfEDSAC", bound="EDSAC")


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

    Only the defaults that differ from :class:`~sb3_edsac.dsac.DSAC` are listed; every other DSAC keyword
    (``buffer_size``, ``train_freq``, ``ent_coef``, ``td_bound``, ``reward_scale``, ``policy_kwargs``, ``seed``, ...) is
    accepted unchanged and documented there.

    :param policy: ``"MultiInputPolicy"`` (:class:`~sb3_edsac.edsac.policies.EDSACPolicy`) or a policy class
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param variant: ``"v1"`` (the paper's DSAC) or ``"t"`` (DSAC-T)
    :param learning_rate: default rate of every optimizer (cosine 8e-5 -> 4e-5)
    :param actor_learning_rate: policy rate (cosine 5e-5 -> 4e-5)
    :param critic_learning_rate: value rate (cosine 8e-5 -> 4e-5); the feature net follows it unless
        ``encoder_learning_rate`` is given (Table II: "value and feature")
    :param ent_coef_learning_rate: alpha rate (cosine 1e-4 -> 4e-5)
    :param tau: Polyak coefficient of all target networks, the encoder's included (0.001)
    :param kwargs: any other keyword of :class:`~sb3_edsac.dsac.DSAC`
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
        ent_coef_learning_rate: float | str | Schedule | None = "cos_1e-4_4e-5",
        tau: float = 0.001,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            policy,
            env,
            variant=variant,
            learning_rate=learning_rate,
            actor_learning_rate=actor_learning_rate,
            critic_learning_rate=critic_learning_rate,
            ent_coef_learning_rate=ent_coef_learning_rate,
            tau=tau,
            **kwargs,
        )

    def learn(
        self: SelfEDSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "EDSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfEDSAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
