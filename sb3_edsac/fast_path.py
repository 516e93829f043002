"""The learner's fast path: bf16 autocast of the set encoder's feature net, the update scope, and torch threads.

Mixed precision (``ESCExtractor(..., precision=...)``, see :class:`sb3_edsac.encoders.ESCExtractor`):

- ``"auto"`` (default): bf16 autocast of the feature net h where the hardware computes bf16 natively, float32
  elsewhere. Native means a CUDA device with bf16 support, or a CPU with AMX-BF16 or AVX512-BF16 (``amx_bf16`` /
  ``avx512_bf16`` in ``/proc/cpuinfo``) and oneDNN's bf16 kernels; other CPUs would emulate bf16, which is slower
  than float32, so ``"auto"`` keeps float32 there.
- ``"bf16"``: the same, requested explicitly; where bf16 is not native it falls back to float32 with a
  :class:`FastPathWarning` (once per process and device type) instead of running an emulated, slower bf16.
- ``"fp32"``: float32 everywhere (the reference path).

Only h runs in bf16, and only inside a training update, i.e. inside :func:`update_scope`, which ``DSAC.train`` (and
so ``EDSAC.train``) enters through the :func:`learner_update` decorator: the online encoder's forward and backward
pass and the target encoder's no-grad pass. SB3's own ``train`` methods (SAC, TD3, DDPG) do not enter it and stay
float32 unless wrapped, as E-SAC/E-TD3/E-DDPG wrap theirs (:mod:`sb3_edsac.presets`). The weights stay
float32 (autocast casts them per pass), h's output is cast back to float32 before the pooling, and everything after
it (critic and actor heads, losses, targets, optimizers) is float32. Inference (``predict``, evaluation,
:mod:`sb3_edsac.harness.export`) runs float32, so the exported modules' parity with ``model.predict`` is unchanged. On CPU
the number of rows sent through h is rounded up to one of 32 sizes per octave (zero rows, their outputs dropped):
oneDNN builds a bf16 kernel per matrix shape, and a new row count every update made bf16 slower than float32.

Threads (``torch_threads`` of :func:`update_scope`, or the ``SB3_EDSAC_TORCH_THREADS`` environment variable):
``None`` leaves torch's setting alone (``OMP_NUM_THREADS``, else torch's default), an int sets that many threads for
the duration of each update, ``"auto"`` the number of CPUs in the process's affinity mask
(``len(os.sched_getaffinity(0))``). The previous setting is restored after the update, so the env steps and
``predict`` in between keep the process's setting.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import os
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TypeVar, cast

import torch as th

__all__ = [
    "PRECISIONS",
    "THREADS_ENV",
    "FastPathWarning",
    "autocast",
    "bucket_rows",
    "check_precision",
    "check_threads",
    "cpu_flags",
    "in_update",
    "learner_threads",
    "learner_update",
    "native_bf16",
    "resolve_precision",
    "update_scope",
]

PRECISIONS = ("auto", "bf16", "fp32")
#: Environment variable read when no ``torch_threads`` is given: an int >= 1 or ``"auto"``.
THREADS_ENV = "SB3_EDSAC_TORCH_THREADS"
#: CPU flags of native bf16 matrix arithmetic (Intel AMX tiles, AVX512 dot products).
BF16_CPU_FLAGS = frozenset({"amx_bf16", "avx512_bf16"})

_IN_UPDATE: contextvars.ContextVar[bool] = contextvars.ContextVar("sb3_edsac_in_update", default=False)
_FALLBACK_WARNED: set[str] = set()

F = TypeVar("F", bound=Callable[..., Any])


class FastPathWarning(UserWarning):
    """A fast-path setting was requested where it is not supported; the float32 / default path runs instead."""


@functools.lru_cache(maxsize=1)
def cpu_flags() -> frozenset[str]:
    """The CPU feature flags of ``/proc/cpuinfo`` (Linux); empty where the file cannot be read.

    :return: the flags of the first processor entry, lower case
    """
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def native_bf16(device_type: str) -> bool:
    """Whether ``device_type`` computes bf16 matrix products natively (faster than float32).

    :param device_type: torch device type, ``"cpu"`` or ``"cuda"`` (others: False)
    :return: CUDA: ``torch.cuda.is_bf16_supported()``; CPU: AMX-BF16 or AVX512-BF16 flags and oneDNN bf16 support
    """
    if device_type == "cuda":
        return bool(th.cuda.is_available() and th.cuda.is_bf16_supported())
    if device_type == "cpu":
        if not BF16_CPU_FLAGS & cpu_flags():
            return False
        try:
            return bool(th.backends.mkldnn.is_available() and th.ops.mkldnn._is_mkldnn_bf16_supported())
        except (AttributeError, RuntimeError):
            return False
    return False


def check_precision(precision: str) -> str:
    """Validate a ``precision`` keyword.

    :param precision: ``"auto"``, ``"bf16"`` or ``"fp32"``
    :return: the value
    :raises ValueError: naming the accepted values
    """
    if not isinstance(precision, str) or precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    return precision


def resolve_precision(precision: str, device_type: str) -> str:
    """The precision that actually runs for a requested ``precision`` on ``device_type``.

    :param precision: ``"auto"``, ``"bf16"`` or ``"fp32"``
    :param device_type: torch device type of the tensors (``"cpu"``, ``"cuda"``, ...)
    :return: ``"bf16"`` or ``"fp32"``; ``"bf16"`` requested without native support gives ``"fp32"`` and a
        :class:`FastPathWarning` (once per process and device type)
    """
    check_precision(precision)
    if precision == "fp32":
        return "fp32"
    if native_bf16(device_type):
        return "bf16"
    if precision == "bf16" and device_type not in _FALLBACK_WARNED:
        _FALLBACK_WARNED.add(device_type)
        warnings.warn(
            f"precision='bf16' requested but this {device_type} has no native bf16 matrix arithmetic "
            f"(CPU flags {sorted(BF16_CPU_FLAGS)} or a bf16-capable CUDA device); emulated bf16 would be slower "
            "than float32, so the feature net runs in float32",
            FastPathWarning,
            stacklevel=3,
        )
    return "fp32"


def autocast(device_type: str) -> contextlib.AbstractContextManager[Any]:
    """bf16 autocast for ``device_type``.

    :param device_type: ``"cpu"`` or ``"cuda"``
    :return: the ``torch.autocast`` context
    """
    return th.autocast(device_type=device_type, dtype=th.bfloat16)


def bucket_rows(n: int, per_octave: int = 32) -> int:
    """Round a row count up to one of ``per_octave`` sizes per power of two (at most ~1/per_octave more rows).

    :param n: number of rows (>= 0)
    :param per_octave: sizes per octave (a power of two)
    :return: the bucketed count, ``>= n``; counts below ``2 * per_octave`` are unchanged
    """
    step = 1 << max(int(n).bit_length() - per_octave.bit_length(), 0)
    return -(-int(n) // step) * step


def in_update() -> bool:
    """Whether the caller runs inside :func:`update_scope` (a training update).

    :return: True inside the scope
    """
    return _IN_UPDATE.get()


def check_threads(value: int | str | None, source: str = "torch_threads") -> int | str | None:
    """Validate a thread setting.

    :param value: None, ``"auto"`` or an int >= 1 (strings of digits are accepted)
    :param source: where the value came from, for the error message
    :return: None, ``"auto"`` or the int
    :raises ValueError: naming ``source`` and the accepted values
    """
    if value is None or value == "auto":
        return value
    try:
        n = int(value)
    except (TypeError, ValueError):
        n = 0
    if isinstance(value, bool) or n < 1 or (isinstance(value, float) and value != n):
        raise ValueError(f"{source} must be None, 'auto' or an int >= 1, got {value!r}")
    return n


def learner_threads(torch_threads: int | str | None = None) -> int | None:
    """Number of torch threads for the learner's updates.

    :param torch_threads: None (read :data:`THREADS_ENV`; unset: None), ``"auto"`` (the CPUs in the process's affinity
        mask) or an int >= 1
    :return: the thread count, or None to leave torch's setting alone
    """
    if torch_threads is None:
        env = os.environ.get(THREADS_ENV, "").strip()
        torch_threads = check_threads(env or None, THREADS_ENV)
    else:
        torch_threads = check_threads(torch_threads)
    if torch_threads == "auto":
        try:
            return len(os.sched_getaffinity(0))
        except AttributeError:  # not Linux
            return os.cpu_count() or 1
    return cast(int | None, torch_threads)  # check_threads gave None, "auto" (handled above) or an int


@contextlib.contextmanager
def update_scope(torch_threads: int | str | None = None) -> Iterator[None]:
    """Mark a training update: the feature net may run in bf16 inside it, with the learner's thread count.

    :param torch_threads: see :func:`learner_threads`
    :return: a context manager; the previous thread count is restored on exit
    """
    threads = learner_threads(torch_threads)
    before = th.get_num_threads()
    token = _IN_UPDATE.set(True)
    if threads is not None and threads != before:
        th.set_num_threads(threads)
    try:
        yield
    finally:
        _IN_UPDATE.reset(token)
        if th.get_num_threads() != before:
            th.set_num_threads(before)


def learner_update(method: F) -> F:
    """Decorator for an algorithm's ``train(self, ...)``: run it in :func:`update_scope`.

    The thread setting is the instance's ``torch_threads`` attribute when it has one (else the environment variable).

    :param method: the ``train`` method
    :return: the wrapped method
    """

    @functools.wraps(method)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        with update_scope(getattr(self, "torch_threads", None)):
            return method(self, *args, **kwargs)

    return cast(F, wrapper)  # functools.wraps: same call signature as method
