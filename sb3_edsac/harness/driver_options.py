"""The IDM + MOBIL driver's settings on the command line: ``--driver-kwargs JSON`` of ``sb3-edsac train`` and
``sb3-edsac evaluate``.

The JSON object's keys are the driver's numeric keyword arguments (:data:`edsac_envs.drivers.DRIVER_SETTINGS`: the
MOBIL overrides ``politeness``, ``min_acc_gain``, ``max_braking_imposed``, ``keep_right_bias`` in m/s^2 except the
dimensionless politeness, the controller's ``min_lanekeep_time`` (s), ``lateral_gain``, ``heading_gain``, and the
lane choice's ``lookahead_lanes``, a whole number of lanes); any other key, or a value that is not a finite number,
is refused with its name. ``train`` gives them to the warm-up and the label driver (``--warmup-driver idm``),
``evaluate`` to its ``idm`` policies (:class:`IDMDriverSpec`). The competence reference of the fixed-seed evaluations
stays the driver with the env's settings. The env package is imported only when a driver is built or its settings are
checked (it is an optional extra of the plugin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sb3_edsac.validation import numeric_settings

__all__ = ["IDMDriverSpec", "parse_driver_kwargs"]


def parse_driver_kwargs(text: str, option: str = "--driver-kwargs") -> dict[str, float]:
    """The driver settings of a JSON object, validated.

    :param text: the JSON object, e.g. ``'{"max_braking_imposed": 4.0}'``
    :param option: the option's name, for messages
    :return: the settings as floats
    :raises ValueError: not JSON, not an object, an unknown key or a value that is not a finite number, naming it
    """
    from edsac_envs.drivers import DRIVER_SETTINGS

    return numeric_settings(option, text, DRIVER_SETTINGS, "driver setting")


@dataclass(frozen=True)
class IDMDriverSpec:
    """The IDM + MOBIL driver with non-default settings, as a policy spec of the evaluation protocol.

    :param settings: keyword arguments of :class:`~edsac_envs.drivers.IDMMobilDriver` (see :func:`parse_driver_kwargs`)
    """

    settings: dict[str, float] = field(default_factory=dict)

    def build(self, env: Any, **extra: Any) -> Any:
        """The driver bound to ``env``.

        :param env: a gymnasium env with a task core, or a DummyVecEnv of them
        :param extra: further keyword arguments (e.g. ``lane_memory``)
        :return: an :class:`~edsac_envs.drivers.IDMMobilDriver`
        """
        from edsac_envs.drivers import IDMMobilDriver

        kwargs: dict[str, Any] = {**self.settings, **extra}
        return IDMMobilDriver(env, **kwargs)
