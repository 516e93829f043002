"""Warm-up drivers for training (``sb3-edsac train --warmup-driver NAME``): the rule driver acts first.

:data:`WARMUP_DRIVERS` names the drivers a model's ``warmup_policy`` (:mod:`sb3_edsac.warmup`) can be built from, and
:func:`attach_warmup_driver` builds one on the model's training env. Only the IDM + MOBIL driver of
``edsac/Highway-v0`` (``"idm"``): it reads each sub-env's task core, so the training envs must live in this process
(a ``DummyVecEnv``, the zoo's default on that env). SUMO's own driver takes the ego out of the learner's hands for
whole episodes and is not offered. The same option gives a model with ``driver_bc_coef > 0`` its label driver.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sb3_edsac.harness.driver_options import IDMDriverSpec

__all__ = ["WARMUP_DRIVERS", "attach_warmup_driver"]

WARMUP_DRIVERS: tuple[str, ...] = ("idm",)
"""Names accepted by ``--warmup-driver``."""


def attach_warmup_driver(model: Any, name: str, settings: Mapping[str, float] | None = None) -> Any:
    """Set ``model.warmup_policy`` to the driver ``name`` bound to the model's training env, and with driver labels
    (``driver_bc_coef`` or its ramp's final value above 0) ``model.label_policy`` to the same driver deciding afresh at
    each step (no lane memory: its label for a scene does not depend on who drove into it;
    :mod:`sb3_edsac.driver_guidance`).

    :param model: a model with ``warmup_steps`` (DSAC, E-DSAC and the E-SAC / E-TD3 / E-DDPG presets) and its env
    :param name: one of :data:`WARMUP_DRIVERS`
    :param settings: keyword arguments of both drivers (:func:`~sb3_edsac.harness.driver_options.parse_driver_kwargs`;
        ``None``: the env's settings)
    :return: the warm-up driver (``None`` when only labels are asked for: ``warmup_steps = 0``)
    :raises ValueError: an unknown name, a model without ``warmup_steps``, one with neither ``warmup_steps`` nor
        ``driver_bc_coef`` above 0, or training envs outside this process
    """
    if name not in WARMUP_DRIVERS:
        raise ValueError(f"warmup driver {name!r}: expected one of {list(WARMUP_DRIVERS)}")
    if not hasattr(model, "warmup_steps"):
        raise ValueError(f"warmup driver {name!r}: {type(model).__name__} has no warmup_steps (use an sb3_edsac algorithm)")
    labels = bool(getattr(model, "uses_driver_labels", False))
    if int(model.warmup_steps) <= 0 and not labels:
        raise ValueError(
            f"warmup driver {name!r}: the model's warmup_steps is {model.warmup_steps} and it has no driver_bc_coef; "
            "give the warm-up length, e.g. --hyperparams warmup_steps:20000, or driver_bc_coef:1.0 for labels only"
        )
    env = model.get_env()
    if env is None or not hasattr(env, "envs"):
        raise ValueError(
            f"warmup driver {name!r} reads each training env's task core: it needs the envs in this process "
            f"(DummyVecEnv, --vec-env dummy), got {type(env).__name__}"
        )
    spec = IDMDriverSpec(dict(settings or {}))
    if labels:
        model.label_policy = spec.build(env, lane_memory=False)
    if int(model.warmup_steps) > 0:
        model.warmup_policy = spec.build(env)
    return model.warmup_policy
