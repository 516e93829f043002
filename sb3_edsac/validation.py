"""Validation of numeric hyper-parameters and JSON-object options, errors naming the key.

One rule for "a finite float, maybe bounded" (:func:`finite_float`), one for "a JSON object" (:func:`json_object`,
the command lines' ``--env-config``) and one for "a JSON object of named numbers" (:func:`numeric_settings`, the
``--driver-kwargs`` and ``--shield-kwargs`` of the command lines).

Used by the algorithms' ``check_*`` functions (``reward_scale``, ``risk_coef``, ``target_entropy_final``) and the
critic-guided selection's settings, so every such key is refused the same way: ``<name> must be a finite float
[> / >= bound][ (hint)], got <value>``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["finite_float", "json_object", "numeric_settings"]


def finite_float(name: str, value: Any, *, above: float | None = None, at_least: float | None = None, hint: str = "") -> float:
    """``value`` as a finite float, strictly above ``above`` and / or at least ``at_least`` when given.

    :param name: the key, for the message
    :param value: the given value
    :param above: exclusive lower bound
    :param at_least: inclusive lower bound
    :param hint: what the value means, appended to the message in parentheses
    :return: the float
    :raises ValueError: naming ``name`` and ``value`` (booleans are refused too: ``True`` is no scale)
    """
    bound = "".join([f" > {above:g}" if above is not None else "", f" >= {at_least:g}" if at_least is not None else ""])
    message = f"{name} must be a finite float{bound}{f' ({hint})' if hint else ''}, got {value!r}"
    if isinstance(value, bool):
        raise ValueError(message)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if not math.isfinite(number) or (above is not None and number <= above) or (at_least is not None and number < at_least):
        raise ValueError(message)
    return number


def json_object(name: str, text: str) -> dict[str, Any]:
    """``text`` parsed as a JSON object.

    :param name: the option, for the message
    :param text: the JSON text
    :return: the object
    :raises ValueError: naming ``name`` when ``text`` is not JSON or not an object
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{name} is not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{name} must be a JSON object, got {type(value).__name__}")
    return value


def numeric_settings(option: str, text: str, allowed: Sequence[str], what: str = "setting") -> dict[str, float]:
    """``text`` parsed as a JSON object whose keys are some of ``allowed`` and whose values are finite numbers.

    :param option: the option, for the messages
    :param text: the JSON text, e.g. ``'{"max_braking_imposed": 4.0}'``
    :param allowed: the accepted keys
    :param what: what a key is, for the messages (``"driver setting"``)
    :return: the settings as floats
    :raises ValueError: not JSON, not an object, an unknown key or a value that is not a finite number, naming it
    """
    out: dict[str, float] = {}
    for key, value in json_object(option, text).items():
        if key not in allowed:
            raise ValueError(f"{option}: unknown {what} {key!r}; expected some of {list(allowed)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"{option}: {key}={value!r} is not a finite number")
        out[key] = float(value)
    return out
