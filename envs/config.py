"""Deep-merged, validated highway-env-style configs.

highway-env's ``configure`` is a shallow ``dict.update`` that silently accepts unknown keys and lets a partial nested
dict replace a whole default (REFERENCE.md sec. 5). Here every override is merged recursively into a copy of the
defaults, and any key that the defaults do not define raises ``KeyError`` naming its full dotted path
(``"traffic.vehicles_cont"``). A dict given where the default is not a dict (or the reverse) raises ``ValueError``.

Keys whose default value is ``None`` accept anything. A default that is a dict marked *open* with
:func:`open_dict` accepts new keys (used for free-form mappings); all other dicts are closed.

The SUMO env reuses this module: ``extend_config(EDSACHighwayEnv.default_config(), {...its own keys...})`` adds keys
(raising ``KeyError`` if one already exists, so extensions never shadow the core's keys silently).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

_OPEN = "__open__"


def open_dict(d: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A dict default whose keys are free-form (merging may add keys); the marker is stripped from merged results."""
    out = dict(d or {})
    out[_OPEN] = True
    return out


def _is_open(d: Mapping[str, Any]) -> bool:
    return bool(d.get(_OPEN, False))


def merge_config(base: Mapping[str, Any], override: Mapping[str, Any] | None, path: str = "") -> dict[str, Any]:
    """Return a deep copy of ``base`` with ``override`` merged in recursively.

    :param base: the defaults (defines the allowed keys)
    :param override: user values; ``None`` means no change
    :param path: dotted prefix for error messages (internal)
    :raises KeyError: an override key that ``base`` does not define (message names the dotted path)
    :raises ValueError: a dict given for a non-dict default or a non-dict for a dict default
    """
    out = copy.deepcopy(dict(base))
    if override is None:
        return out
    if not isinstance(override, Mapping):
        raise ValueError(f"config{' ' + path if path else ''} must be a dict, got {type(override).__name__}")
    for key, value in override.items():
        name = f"{path}.{key}" if path else str(key)
        if key == _OPEN:
            continue
        if key not in out:
            if _is_open(out):
                out[key] = copy.deepcopy(value)
                continue
            known = ", ".join(sorted(k for k in out if k != _OPEN))
            raise KeyError(f"unknown config key '{name}' (known keys{' under ' + path if path else ''}: {known})")
        default = out[key]
        if isinstance(default, Mapping):
            if not isinstance(value, Mapping):
                raise ValueError(f"config key '{name}' must be a dict, got {type(value).__name__}: {value!r}")
            out[key] = merge_config(default, value, name)
        elif isinstance(value, Mapping) and default is not None:
            raise ValueError(f"config key '{name}' must not be a dict (default {default!r}), got {value!r}")
        else:
            out[key] = copy.deepcopy(value)
    return out


def extend_config(base: Mapping[str, Any], additions: Mapping[str, Any], path: str = "") -> dict[str, Any]:
    """Deep copy of ``base`` with *new* keys from ``additions`` (nested dicts extend nested dicts).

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


def strip_markers(cfg: Any) -> Any:
    """Copy of ``cfg`` without the open-dict markers (for display and saving)."""
    if isinstance(cfg, Mapping):
        return {k: strip_markers(v) for k, v in cfg.items() if k != _OPEN}
    return cfg
