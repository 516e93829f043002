"""The one table of algorithm keys -> model classes, used by the zoo, the evaluation loader and (through it) the export.

Keys are rl_zoo3's ``--algo`` keys. :data:`OUR_ALGORITHMS` are the ones :func:`sb3_edsac.harness.zoo.register` adds to
``rl_zoo3.ALGOS``; :data:`BASELINES` are the zoo's own keys for the same classes (the zoo already knows them, and a
saved SAC / TD3 / DDPG / TQC zip loads with them). E-SAC / E-TD3 / E-DDPG subclass SB3's SAC / TD3 / DDPG with the
ESC encoder as default ``policy_kwargs`` (:mod:`sb3_edsac.presets`).

The tables are read-only (``MappingProxyType``): registering an algorithm is a change of this file, not of a running
process.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from types import MappingProxyType

from sb3_contrib import TQC
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_edsac.dsac import DSAC
from sb3_edsac.edsac import EDSAC
from sb3_edsac.presets import EDDPG, ESAC, ETD3

__all__ = ["ALGORITHMS", "ALGO_KEYS", "BASELINES", "OUR_ALGORITHMS", "algo_class", "init_keywords", "normalise_key"]

#: Our algorithms, registered in rl_zoo3 under these keys. ``edsac_m6`` is E-DSAC on the six nearest vehicles (the
#: paper's E-DSAC (M = 6)): the same class as ``edsac``, a separate key so its runs get their own ``logs/edsac_m6/``
#: folder, YAML entry and curve.
OUR_ALGORITHMS: Mapping[str, type[BaseAlgorithm]] = MappingProxyType(
    {
        "dsac": DSAC,
        "edsac": EDSAC,
        "edsac_m6": EDSAC,
        "esac": ESAC,
        "etd3": ETD3,
        "eddpg": EDDPG,
    }
)
#: The baselines, under the keys (and with the classes) rl_zoo3 itself uses for them.
BASELINES: Mapping[str, type[BaseAlgorithm]] = MappingProxyType({"sac": SAC, "td3": TD3, "ddpg": DDPG, "tqc": TQC})
#: Every key: ours first, then the baselines.
ALGORITHMS: Mapping[str, type[BaseAlgorithm]] = MappingProxyType({**OUR_ALGORITHMS, **BASELINES})
#: The keys of :data:`ALGORITHMS`, in order.
ALGO_KEYS: tuple[str, ...] = tuple(ALGORITHMS)


def normalise_key(name: str) -> str:
    """The registry key of a user-written algorithm name: lower case, without hyphens (``"E-DSAC"`` -> ``"edsac"``).

    :param name: an algorithm name as typed on a command line
    :return: the candidate key (not checked against the registry)
    """
    return name.lower().replace("-", "")


def algo_class(name: str) -> type[BaseAlgorithm]:
    """The model class of an algorithm key.

    :param name: a key of :data:`ALGORITHMS`, case-insensitive, hyphens ignored (``"E-DSAC"``, ``"edsac_m6"``, ``"tqc"``)
    :return: the class (its ``load`` classmethod loads a zip saved by that algorithm)
    :raises ValueError: naming the unknown key and listing the known ones
    """
    key = normalise_key(name)
    if key not in ALGORITHMS:
        raise ValueError(f"unknown algo {name!r}; expected one of {', '.join(ALGO_KEYS)}")
    return ALGORITHMS[key]


def init_keywords(cls: type) -> set[str]:
    """Keyword arguments a class's constructor takes, those passed on through ``**kwargs`` to its bases included.

    :param cls: a model class (``EDSAC`` passes its other keywords on to ``DSAC``, which names them)
    :return: the parameter names of every ``__init__`` along the MRO
    """
    inits = [vars(klass)["__init__"] for klass in cls.__mro__ if "__init__" in vars(klass)]
    return {name for init in inits for name in inspect.signature(init).parameters}
