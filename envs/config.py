"""Deep-merged, validated highway-env-style configs.

highway-env's ``configure`` is a shallow ``dict.update`` that silently accepts unknown keys and lets a partial nested
dict replace a whole default (docs/library_facts.md). Here every override is merged recursively into a copy of the
defaults, and any key that the defaults do not define raises ``KeyError`` naming its full dotted path
(``"traffic.vehicles_cont"``). A dict given where the default is not a dict (or the reverse) raises ``ValueError``.

Values are type-checked against the defaults' types where that is unambiguous, raising :class:`ConfigTypeError`
(both a ``TypeError`` and a ``ValueError``) naming the dotted path and the bad value: a bool default takes bools; an
int default takes ints (not bools, not floats); a float default takes ints or floats (not bools; stored as float, so
the merged config keeps the defaults' types); a str default takes strs; a list or tuple default takes lists, tuples or
numpy arrays (elements are not checked). ``None`` is accepted for any non-dict key (several keys use it for
"automatic" or "off", e.g. ``road.seed``).

A key whose default is ``None`` has no type to check against, so its type is *declared* in a types table next to the
defaults: a nested dict mirroring the config whose leaves are :class:`Nullable` markers, e.g.
``{"traffic": {"vehicles_count": Nullable(int)}}``, passed as ``merge_config(..., types=...)``; a declared key takes
``None`` or a value of the declared type (the rules above), so ``traffic.vehicles_count: "many"`` raises
:class:`ConfigTypeError` naming the key. A ``None``-default key without a declaration accepts anything.

Configs are assembled from sections: the env's shared sections and each backend's own ones are joined with
``extend_config`` (raising ``KeyError`` if a key already exists, so a section never shadows another's keys silently);
the types tables are joined the same way.

This module is a leaf: it imports nothing of ``edsac_envs``, so every layer (core, traffic backends, envs) may use it.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any

import numpy as np


class ConfigTypeError(TypeError, ValueError):
    """A config value of the wrong type (a ``TypeError`` and, for callers that catch bad input as such, a ``ValueError``)."""


class Nullable:
    """Declared type of a config key whose default is ``None``: the key takes ``None`` or a value of ``kind``.

    :param kind: ``bool``, ``int``, ``float`` (ints accepted, stored as float), ``str`` or ``list`` (lists, tuples or
        numpy arrays), checked like a default of that type (see the module docstring), or ``os.PathLike`` (a ``str``
        or an ``os.PathLike``, kept as given)
    :raises TypeError: for any other ``kind``
    """

    _PROTOTYPES: dict[type, Any] = {bool: False, int: 0, float: 0.0, str: "", list: [], os.PathLike: ""}

    def __init__(self, kind: type) -> None:
        if kind not in self._PROTOTYPES:
            raise TypeError(f"Nullable takes one of {[k.__name__ for k in self._PROTOTYPES]}, got {kind!r}")
        self.kind = kind

    def __repr__(self) -> str:
        """``Nullable(<kind>)``."""
        return f"Nullable({self.kind.__name__})"

    def __eq__(self, other: object) -> bool:
        """Equal markers declare the same kind.

        :param other: the other object
        """
        return isinstance(other, Nullable) and other.kind is self.kind

    def __hash__(self) -> int:
        """Hash of the declared kind."""
        return hash((Nullable, self.kind))

    def check(self, name: str, value: Any) -> Any:
        """``value`` (converted like a default of the declared type) if it is ``None`` or of that type.

        :param name: dotted key path (for the message)
        :param value: the override
        :raises ConfigTypeError: the value is neither ``None`` nor of the declared type
        """
        if isinstance(value, Mapping):
            raise ConfigTypeError(f"config key '{name}' must be None or {self.kind.__name__}, got dict: {value!r}")
        if self.kind is os.PathLike:
            if value is None or isinstance(value, str | os.PathLike):
                return value
            raise ConfigTypeError(
                f"config key '{name}' must be None or a path (str or os.PathLike), got {type(value).__name__}: {value!r}"
            )
        return _checked(name, self._PROTOTYPES[self.kind], value, nullable=True)


def _checked(name: str, default: Any, value: Any, nullable: bool = False) -> Any:
    """``value`` for the non-dict key ``name`` if its type fits ``default``'s (floats: converted to ``float``).

    :param name: dotted key path (for the message)
    :param default: the current or default value, which sets the expected type
    :param value: the override
    :param nullable: ``default`` is the prototype of a :class:`Nullable` key's type (the message says so)
    :raises ConfigTypeError: the value's type does not fit
    """
    if default is None or value is None:
        return value
    is_bool = isinstance(value, bool | np.bool_)
    if isinstance(default, bool):
        ok, want = is_bool, "a bool"
        value = bool(value) if ok else value
    elif isinstance(default, Integral):
        ok, want = isinstance(value, Integral) and not is_bool, "an int"
        value = int(value) if ok else value
    elif isinstance(default, float):
        ok, want = isinstance(value, Real) and not is_bool, "a number (int or float)"
        value = float(value) if ok else value
    elif isinstance(default, str):
        ok, want = isinstance(value, str), "a str"
    elif isinstance(default, list | tuple):
        ok, want = isinstance(value, list | tuple | np.ndarray), "a list"
    else:
        return value
    if not ok:
        want = f"None or {want}" if nullable else f"{want} (default {default!r})"
        raise ConfigTypeError(f"config key '{name}' must be {want}, got {type(value).__name__}: {value!r}")
    return value


def merge_config(
    base: Mapping[str, Any], override: Mapping[str, Any] | None, path: str = "", types: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Return a deep copy of ``base`` with ``override`` merged in recursively.

    :param base: the defaults (defines the allowed keys)
    :param override: user values; ``None`` means no change
    :param path: dotted prefix for error messages (internal)
    :param types: declared types of ``None``-default keys: a nested dict mirroring ``base`` with :class:`Nullable`
        leaves (keys it does not name are checked against their defaults)
    :raises KeyError: an override key that ``base`` does not define (message names the dotted path)
    :raises ValueError: a dict given for a non-dict default or a non-dict for a dict default
    :raises ConfigTypeError: a value whose type does not fit its default's (see the module docstring)
    """
    out = copy.deepcopy(dict(base))
    if override is None:
        return out
    if not isinstance(override, Mapping):
        raise ValueError(f"config{' ' + path if path else ''} must be a dict, got {type(override).__name__}")
    for key, value in override.items():
        name = f"{path}.{key}" if path else str(key)
        if key not in out:
            known = ", ".join(sorted(out))
            raise KeyError(f"unknown config key '{name}' (known keys{' under ' + path if path else ''}: {known})")
        default = out[key]
        declared = types.get(key) if types is not None else None
        if isinstance(default, Mapping):
            if not isinstance(value, Mapping):
                raise ValueError(f"config key '{name}' must be a dict, got {type(value).__name__}: {value!r}")
            out[key] = merge_config(default, value, name, declared if isinstance(declared, Mapping) else None)
        elif isinstance(declared, Nullable):
            out[key] = copy.deepcopy(declared.check(name, value))
        elif isinstance(value, Mapping) and default is not None:
            raise ValueError(f"config key '{name}' must not be a dict (default {default!r}), got {value!r}")
        else:
            out[key] = copy.deepcopy(_checked(name, default, value))
    return out


def extend_config(base: Mapping[str, Any], additions: Mapping[str, Any], path: str = "") -> dict[str, Any]:
    """Deep copy of ``base`` with *new* keys from ``additions`` (nested dicts extend nested dicts).

    Used to join config sections (an env's shared sections and a backend's own) and their types tables.

    :param base: the config (or types table) to extend
    :param additions: the keys to add
    :param path: dotted prefix for error messages (internal)
    :raises KeyError: if a non-dict key of ``additions`` already exists in ``base``
    """
    out = copy.deepcopy(dict(base))
    for key, value in additions.items():
        name = f"{path}.{key}" if path else str(key)
        if key in out:
            if isinstance(out[key], Mapping) and isinstance(value, Mapping):
                out[key] = extend_config(out[key], value, name)
                continue
            raise KeyError(f"config key '{name}' already exists; use merge_config to change its value")
        out[key] = copy.deepcopy(value)
    return out
