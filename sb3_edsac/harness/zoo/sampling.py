"""Optuna hyper-parameter search of the zoo (``-optimize``) for our algorithms.

:func:`sample_dsac_params` / :func:`convert_dsac_params` are the zoo-format sampler and converter of DSAC and E-DSAC;
E-SAC / E-TD3 / E-DDPG reuse the zoo's SAC / TD3 / DDPG ones (:data:`ZOO_SAMPLER_OF`). :func:`install` puts them into
the zoo's ``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER`` tables.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from typing import Any

__all__ = ["DSAC_KEYS", "ZOO_SAMPLER_OF", "convert_dsac_params", "install", "sample_dsac_params"]

#: Algorithm keys searched with :func:`sample_dsac_params`.
DSAC_KEYS: tuple[str, ...] = ("dsac", "edsac", "edsac_m6")
#: (our key, the zoo key whose sampler and converter it reuses). They return ``policy_kwargs=net_arch`` only, which the
#: presets merge over the ESC defaults, so the encoder survives a trial.
ZOO_SAMPLER_OF: tuple[tuple[str, str], ...] = (("esac", "sac"), ("etd3", "td3"), ("eddpg", "ddpg"))


def convert_dsac_params(params: dict[str, Any]) -> dict[str, Any]:
    """Optuna trial parameters -> DSAC / E-DSAC keywords (also used by ``--trial-id``).

    Rates become ``cos_<start>_<start * lr_end_ratio>`` strings (the paper anneals every rate with a cosine).
    ``policy_kwargs`` is left alone so the YAML's encoder (ESC, fixed permutation) survives the trial.

    :param params: the raw trial parameters sampled by :func:`sample_dsac_params`
    :return: keywords for the algorithm constructor
    """
    ratio = float(params.get("lr_end_ratio", 1.0))

    def cos(value: float) -> str:
        """The cosine schedule string from ``value`` to ``value * lr_end_ratio``.

        :param value: the start rate
        :return: ``"cos_<start>_<end>"``
        """
        return f"cos_{value:.6g}_{value * ratio:.6g}"

    out: dict[str, Any] = {
        "gamma": 1.0 - float(params["one_minus_gamma"]),
        "batch_size": 2 ** int(params["batch_size_pow"]),
        "tau": float(params["tau"]),
        "policy_delay": int(params["policy_delay"]),
        "learning_rate": cos(float(params["critic_lr"])),
        "critic_learning_rate": cos(float(params["critic_lr"])),
        "actor_learning_rate": cos(float(params["actor_lr"])),
        "ent_coef_learning_rate": cos(float(params["alpha_lr"])),
        "train_freq": int(params["train_freq"]),
        "gradient_steps": int(params["train_freq"]),  # one gradient step per collected transition
    }
    return out


def sample_dsac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """Optuna sampler for ``dsac`` / ``edsac``: discount, batch, Polyak rate, update delay m, per-network rates.

    Ranges are centred on Table II (value/feature 8e-5, policy 5e-5, alpha 1e-4, tau 1e-3, m = 2, batch 256).

    :param trial: the Optuna trial (``optuna.Trial``; typed ``Any`` so that this module does not need optuna)
    :param n_actions: action dimension (unused; the zoo's sampler signature)
    :param n_envs: number of envs (unused)
    :param additional_args: the zoo's extra arguments (unused)
    :return: constructor keywords (see :func:`convert_dsac_params`)
    """
    params = {
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 1e-3, 0.03, log=True),
        "batch_size_pow": trial.suggest_int("batch_size_pow", 6, 9),
        "tau": trial.suggest_float("tau", 5e-4, 0.02, log=True),
        "policy_delay": trial.suggest_int("policy_delay", 1, 3),
        "critic_lr": trial.suggest_float("critic_lr", 1e-5, 1e-3, log=True),
        "actor_lr": trial.suggest_float("actor_lr", 1e-5, 1e-3, log=True),
        "alpha_lr": trial.suggest_float("alpha_lr", 1e-5, 1e-3, log=True),
        "lr_end_ratio": trial.suggest_float("lr_end_ratio", 0.1, 1.0),
        "train_freq": trial.suggest_int("train_freq", 1, 4),
    }
    return convert_dsac_params(params)


def install(samplers: MutableMapping[str, Any], converters: MutableMapping[str, Any]) -> None:
    """Add our algorithms to the zoo's Optuna tables (idempotent).

    :param samplers: ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` (modified in place)
    :param converters: ``rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER`` (modified in place)
    """
    for key in DSAC_KEYS:
        samplers[key] = sample_dsac_params
        converters[key] = convert_dsac_params
    for key, base in ZOO_SAMPLER_OF:
        samplers[key] = samplers[base]
        converters[key] = converters[base]
