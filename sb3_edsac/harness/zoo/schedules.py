"""Learning-rate schedules in the zoo: real ``cos_<start>_<end>`` cosines and the per-optimizer rate keys.

The zoo turns any ``xxx_<float>`` string into a linear schedule (and crashes on two numbers); it has no hook for
that, so :func:`install` replaces ``ExperimentManager._preprocess_schedules`` by :func:`preprocess_schedules`, which
handles our strings and hands the rest to the zoo's own function. The zoo's function is kept on the class itself
(:data:`ZOO_PREPROCESS_ATTR`): the patch and what it replaced live in one place, the patched class.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from sb3_edsac.schedules import as_schedule

if TYPE_CHECKING:
    from rl_zoo3.exp_manager import ExperimentManager

__all__ = ["LR_KEYS", "ZOO_PREPROCESS_ATTR", "ZOO_SCHEDULE_KEYS", "install", "preprocess_schedules"]

#: Learning-rate keywords understood by :func:`preprocess_schedules` (the first is the zoo's own).
LR_KEYS: tuple[str, ...] = (
    "learning_rate",
    "actor_learning_rate",
    "critic_learning_rate",
    "encoder_learning_rate",
    "ent_coef_learning_rate",
)
#: Keys the zoo's ``_preprocess_schedules`` turns into schedules.
ZOO_SCHEDULE_KEYS: tuple[str, ...] = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")
#: Attribute of rl_zoo3's ``ExperimentManager`` that holds the zoo's ``_preprocess_schedules`` once :func:`install` ran.
ZOO_PREPROCESS_ATTR = "_sb3_edsac_zoo_preprocess_schedules"


def _zoo_preprocess() -> Callable[[dict[str, Any]], dict[str, Any]]:
    """The zoo's own ``_preprocess_schedules``, whether or not :func:`install` patched the class."""
    from rl_zoo3.exp_manager import ExperimentManager  # optional extra (zoo): imported only when a run needs it

    original: Callable[[dict[str, Any]], dict[str, Any]] = getattr(
        ExperimentManager, ZOO_PREPROCESS_ATTR, ExperimentManager._preprocess_schedules
    )
    return original


def preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """The zoo's ``_preprocess_schedules`` plus real cosine schedules and the per-optimizer rate keys.

    ``"cos_<start>_<end>"`` -> :class:`~sb3_edsac.schedules.CosineSchedule` (the paper's cosine annealing, Table II);
    ``"lin_<v>"`` -> linear to 0 (the zoo's meaning, unchanged); numbers -> constant. The keys of :data:`LR_KEYS`
    other than ``learning_rate`` (DSAC / E-DSAC only) go through :func:`sb3_edsac.schedules.as_schedule` too, so a
    malformed string fails here with the key in the message. The saved ``config.yml`` keeps the raw strings.

    :param hyperparams: one YAML entry after the zoo's overrides (modified in place)
    :return: the same dict, schedules as callables
    :raises ValueError: naming the key and the value for a malformed schedule string
    """
    ours: dict[str, Any] = {}
    for key in LR_KEYS:
        value = hyperparams.get(key)
        if key != "learning_rate" and value is not None:
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
        elif isinstance(value, str) and value.startswith("cos_"):
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
    for key in ZOO_SCHEDULE_KEYS:
        value = hyperparams.get(key)
        if isinstance(value, str) and (len(value.split("_")) != 2 or value.startswith("cos_")):
            # The zoo would crash with "not enough/too many values to unpack" (or silently go linear for cos_).
            ours[key] = as_schedule(hyperparams.pop(key), name=key)
    hyperparams = _zoo_preprocess()(hyperparams)
    hyperparams.update(ours)
    return hyperparams


def install(experiment_manager: type[ExperimentManager]) -> None:
    """Make :func:`preprocess_schedules` the ``_preprocess_schedules`` of the zoo's ExperimentManager (idempotent).

    :param experiment_manager: ``rl_zoo3.exp_manager.ExperimentManager`` (patched in place; the zoo's function is kept
        under :data:`ZOO_PREPROCESS_ATTR`)
    """
    if hasattr(experiment_manager, ZOO_PREPROCESS_ATTR):
        return
    setattr(experiment_manager, ZOO_PREPROCESS_ATTR, staticmethod(experiment_manager._preprocess_schedules))
    patched = staticmethod(preprocess_schedules)
    experiment_manager._preprocess_schedules = patched  # type: ignore[method-assign]  # rl_zoo3 has no hook for schedules
