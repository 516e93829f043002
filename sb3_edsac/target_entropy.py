"""A target entropy that falls over env steps: less exploration noise late in training.

The learned entropy coefficient alpha holds the actor's entropy at ``target_entropy`` (SAC's constraint, DSAC eq. 15
with ``alpha`` learned as in SAC-v2). A constant target keeps the stochastic policy's noise at one level for the whole
run. On the driving task the steering action is a wheel *increment* per policy step (``[-pi/9, pi/9]`` rad), so the
noise of the stochastic policy integrates into a random walk of the wheel; the learned mean then has to be good under
that walk, and the critic's value of a lateral offset is estimated under it. ``target_entropy_final`` lowers the
target linearly over a span of env steps, so the policy explores broadly early and acts more precisely late; the
deterministic policy that is evaluated is unchanged in kind.

Nothing of the paper: its target entropy is constant (``-dim(A)``). The schedule is a ramp over env steps
(:mod:`sb3_edsac.step_ramps`), so a resumed run (``sb3-edsac train --resume``) continues it instead of starting it
again.
"""

from __future__ import annotations

from typing import Any

from sb3_edsac.step_ramps import check_ramp, ramp_at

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
    return check_ramp("target_entropy_final", final, "target_entropy_decay", decay, unit="nats")


def target_entropy_at(initial: float, final: float | None, decay: tuple[int, int] | None, num_timesteps: int) -> float:
    """The target entropy at env step ``num_timesteps``: ``initial`` before the span, ``final`` after, linear between.

    :param initial: the target entropy before the decay (``target_entropy``, nats)
    :param final: the target entropy at and after the end of the decay (nats); ``None`` = constant ``initial``
    :param decay: ``(start, end)`` env steps of the decay (``None`` with ``final=None``)
    :param num_timesteps: env steps taken so far
    """
    return ramp_at(initial, final, decay, num_timesteps)
