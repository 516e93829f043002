"""A target entropy that falls over env steps: less exploration noise late in training.

The learned entropy coefficient alpha holds the actor's entropy at ``target_entropy`` (SAC's constraint, DSAC eq. 15
with ``alpha`` learned as in SAC-v2). A constant target keeps the stochastic policy's noise at one level for the whole
run. On the driving task the steering action is a wheel *increment* per policy step (``[-pi/9, pi/9]`` rad), so the
noise of the stochastic policy integrates into a random walk of the wheel; the learned mean then has to be good under
that walk, and the critic's value of a lateral offset is estimated under it. ``target_entropy_final`` lowers the
target linearly over a span of env steps, so the policy explores broadly early and acts more precisely late; the
deterministic policy that is evaluated is unchanged in kind.

Nothing of the paper: its target entropy is constant (``-dim(A)``). The schedule is over env steps
(``num_timesteps``), not SB3's ``progress_remaining``, so a resumed run (``sb3-edsac train --resume``) continues it
instead of starting it again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["check_target_entropy_decay", "target_entropy_at"]


def check_target_entropy_decay(final: Any, decay: Any) -> tuple[float | None, tuple[int, int] | None]:
    """Validate ``target_entropy_final`` and ``target_entropy_decay`` together and return them normalised.

    :param final: the target entropy reached at the end of the decay (nats), or ``None`` for a constant target
    :param decay: ``(start, end)``: the env steps over which the target falls linearly from ``target_entropy`` to
        ``final`` (``0 <= start < end``), or ``None`` together with ``final=None``
    :return: ``(final, (start, end))`` as ``(float, (int, int))``, or ``(None, None)``
    :raises ValueError: when only one of the two is given, ``final`` is not a finite number, or the span is not two
        integers with ``0 <= start < end``
    """
    if final is None and decay is None:
        return None, None
    if final is None or decay is None:
        raise ValueError(
            f"target_entropy_final={final!r}, target_entropy_decay={decay!r}: give both (the final target entropy and "
            "the (start, end) env steps over which it is reached) or neither"
        )
    try:
        final_value = float(final)
    except (TypeError, ValueError):
        raise ValueError(f"target_entropy_final={final!r}: expected a number (nats)") from None
    if not np.isfinite(final_value):
        raise ValueError(f"target_entropy_final={final!r}: must be finite")
    if (
        isinstance(decay, str | bytes)
        or not isinstance(decay, Sequence)
        or len(decay) != 2
        or not all(isinstance(x, int | np.integer) and not isinstance(x, bool) for x in decay)
    ):
        raise ValueError(f"target_entropy_decay={decay!r}: expected two integers (start, end) in env steps")
    start, end = int(decay[0]), int(decay[1])
    if not 0 <= start < end:
        raise ValueError(f"target_entropy_decay={decay!r}: expected 0 <= start < end (env steps)")
    return final_value, (start, end)


def target_entropy_at(initial: float, final: float | None, decay: tuple[int, int] | None, num_timesteps: int) -> float:
    """The target entropy at env step ``num_timesteps``: ``initial`` before the span, ``final`` after, linear between.

    :param initial: the target entropy before the decay (``target_entropy``, nats)
    :param final: the target entropy at and after the end of the decay (nats); ``None`` = constant ``initial``
    :param decay: ``(start, end)`` env steps of the decay (``None`` with ``final=None``)
    :param num_timesteps: env steps taken so far
    """
    if final is None or decay is None:
        return initial
    start, end = decay
    fraction = min(max((num_timesteps - start) / (end - start), 0.0), 1.0)
    return initial + (final - initial) * fraction
