"""Learning-rate schedules (picklable) and the string syntax shared by the algorithms, the CLI and the zoo YAML.

A schedule maps SB3's ``progress_remaining`` (1.0 at the start of ``learn``, 0.0 at the end) to a value.
The E-DSAC paper (Table II) anneals every learning rate with cosine annealing from a start to an end value.

String forms accepted wherever a learning rate is (see :func:`as_schedule`):

- ``"lin_<v>"``: linear from ``v`` to 0 (RL-Zoo's convention);
- ``"cos_<start>_<end>"``: cosine annealing from ``start`` to ``end``;
- a plain number as a string, e.g. ``"3e-4"``: constant.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from stable_baselines3.common.type_aliases import Schedule

__all__ = ["ConstantSchedule", "CosineSchedule", "LinearSchedule", "as_schedule", "cosine_schedule", "linear_schedule"]


class ConstantSchedule:
    """A constant value (picklable, unlike a lambda).

    :param value: the value returned for every progress
    """

    def __init__(self, value: float) -> None:
        self.value = float(value)

    def __call__(self, progress_remaining: float) -> float:
        return self.value

    def __repr__(self) -> str:
        return f"ConstantSchedule({self.value})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ConstantSchedule) and other.value == self.value

    def __hash__(self) -> int:
        return hash(("const", self.value))


class LinearSchedule:
    """Linear interpolation from ``start`` (progress 1) to ``end`` (progress 0).

    :param start: value at the start of training
    :param end: value at the end of training (RL-Zoo's ``lin_<v>`` uses 0)
    """

    def __init__(self, start: float, end: float = 0.0) -> None:
        self.start = float(start)
        self.end = float(end)

    def __call__(self, progress_remaining: float) -> float:
        return self.end + (self.start - self.end) * progress_remaining

    def __repr__(self) -> str:
        return f"LinearSchedule({self.start}, {self.end})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LinearSchedule) and (other.start, other.end) == (self.start, self.end)

    def __hash__(self) -> int:
        return hash(("lin", self.start, self.end))


class CosineSchedule:
    """Cosine annealing from ``start`` (progress 1) to ``end`` (progress 0), as in the paper's Table II.

    ``value = end + (start - end) * (1 + cos(pi * t)) / 2`` with ``t = 1 - progress_remaining`` the elapsed fraction.

    :param start: value at the start of training
    :param end: value at the end of training
    """

    def __init__(self, start: float, end: float) -> None:
        self.start = float(start)
        self.end = float(end)

    def __call__(self, progress_remaining: float) -> float:
        elapsed = min(max(1.0 - progress_remaining, 0.0), 1.0)
        return self.end + (self.start - self.end) * 0.5 * (1.0 + math.cos(math.pi * elapsed))

    def __repr__(self) -> str:
        return f"CosineSchedule({self.start}, {self.end})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CosineSchedule) and (other.start, other.end) == (self.start, self.end)

    def __hash__(self) -> int:
        return hash(("cos", self.start, self.end))


def cosine_schedule(start: float, end: float) -> CosineSchedule:
    """Cosine annealing from ``start`` to ``end`` over the whole ``learn`` call (picklable).

    :param start: initial value (e.g. a learning rate)
    :param end: final value
    :return: the schedule
    """
    return CosineSchedule(start, end)


def linear_schedule(start: float, end: float = 0.0) -> LinearSchedule:
    """Linear schedule from ``start`` to ``end`` (picklable).

    :param start: initial value
    :param end: final value
    :return: the schedule
    """
    return LinearSchedule(start, end)


def as_schedule(value: float | str | Callable[[float], float], name: str = "learning_rate") -> Schedule:
    """Turn a float, a callable or a schedule string into a schedule.

    :param value: a number, a callable ``progress_remaining -> value``, ``"lin_<v>"``, ``"cos_<start>_<end>"``
        or a number written as a string
    :param name: the keyword the value came from, used in error messages
    :return: a callable schedule
    :raises ValueError: for a malformed string, naming ``name`` and the value
    """
    if callable(value):
        return value
    if isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: expected a number, a schedule or a 'lin_<v>' / 'cos_<start>_<end>' string")
    if isinstance(value, int | float):
        return ConstantSchedule(float(value))
    if isinstance(value, str):
        parts = value.split("_")
        try:
            if parts[0] == "lin" and len(parts) == 2:
                return LinearSchedule(float(parts[1]))
            if parts[0] == "cos" and len(parts) == 3:
                return CosineSchedule(float(parts[1]), float(parts[2]))
            if len(parts) == 1:
                return ConstantSchedule(float(value))
        except ValueError:
            pass
        raise ValueError(f"{name}={value!r}: expected a number, 'lin_<v>' or 'cos_<start>_<end>' (e.g. 'cos_8e-5_4e-5')")
    raise ValueError(f"{name}={value!r}: unsupported type {type(value).__name__}")
