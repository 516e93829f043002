"""Linear ramps over env steps: a coefficient that moves from its initial to a final value over a span of env steps.

A ramp is given by the initial value, a final value and a span ``(start, end)`` of env steps: the initial value before
``start``, the final value from ``end`` on, linear in between. It is over env steps (``num_timesteps``), not SB3's
``progress_remaining``, so a resumed run (``sb3-edsac train --resume``) continues it instead of starting it again, and
the span means the same whatever ``total_timesteps`` a ``learn`` call is given. Used by the falling target entropy
(:mod:`sb3_edsac.target_entropy`) and the driver guidance's weight (:mod:`sb3_edsac.driver_guidance`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_edsac.validation import finite_float

__all__ = ["check_ramp", "ramp_at"]


def check_ramp(
    final_name: str, final: Any, span_name: str, span: Any, *, at_least: float | None = None, unit: str = ""
) -> tuple[float | None, tuple[int, int] | None]:
    """Validate a ramp's final value and span together and return them normalised.

    :param final_name: the keyword of the final value, for messages
    :param final: the value reached at the end of the span, or ``None`` for no ramp (a constant)
    :param span_name: the keyword of the span, for messages
    :param span: ``(start, end)``: the env steps over which the value moves linearly to ``final``
        (``0 <= start < end``), or ``None`` together with ``final=None``
    :param at_least: inclusive lower bound of ``final`` (e.g. 0 for a weight)
    :param unit: the final value's unit, for messages
    :return: ``(final, (start, end))`` as ``(float, (int, int))``, or ``(None, None)``
    :raises ValueError: naming the key when only one of the two is given, ``final`` is not a finite number (or below
        ``at_least``), or the span is not two integers with ``0 <= start < end``
    """
    if final is None and span is None:
        return None, None
    if final is None or span is None:
        raise ValueError(
            f"{final_name}={final!r}, {span_name}={span!r}: give both (the final value and the (start, end) env steps "
            "over which it is reached) or neither"
        )
    final_value = finite_float(final_name, final, at_least=at_least, hint=unit)
    if (
        isinstance(span, str | bytes)
        or not isinstance(span, Sequence)
        or len(span) != 2
        or not all(isinstance(x, int | np.integer) and not isinstance(x, bool) for x in span)
    ):
        raise ValueError(f"{span_name}={span!r}: expected two integers (start, end) in env steps")
    start, end = int(span[0]), int(span[1])
    if not 0 <= start < end:
        raise ValueError(f"{span_name}={span!r}: expected 0 <= start < end (env steps)")
    return final_value, (start, end)


def ramp_at(initial: float, final: float | None, span: tuple[int, int] | None, num_timesteps: int) -> float:
    """The ramp's value at env step ``num_timesteps``: ``initial`` before the span, ``final`` after, linear between.

    :param initial: the value before the span
    :param final: the value at and after the end of the span; ``None`` = constant ``initial``
    :param span: ``(start, end)`` env steps (``None`` with ``final=None``)
    :param num_timesteps: env steps taken so far
    """
    if final is None or span is None:
        return initial
    start, end = span
    fraction = min(max((num_timesteps - start) / (end - start), 0.0), 1.0)
    return initial + (final - initial) * fraction
