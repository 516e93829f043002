"""Dotted ``--hyperparams`` keys: change one entry of a keyword dict without repeating the rest of it.

rl_zoo3 replaces a hyper-parameter as a whole, so turning on one policy option from the command line means writing
the YAML's whole ``policy_kwargs`` string again (``--hyperparams policy_kwargs:"dict(net_arch=..., activation_fn=...,
critic_layer_norm=True)"``), and a typo in the copy silently changes the network. A dotted key merges instead::

    sb3-edsac train ... --hyperparams policy_kwargs.critic_layer_norm:True
    sb3-edsac train ... --hyperparams policy_kwargs.features_extractor_kwargs.net_arch:[64,64]

:func:`merge_dotted_keys` folds every ``parent.child[.grandchild...]`` key into ``parent``, keeping what ``parent``
already holds. The zoo keeps ``policy_kwargs`` and the other keyword entries as Python source strings that it
evaluates later (in its own module, where ``nn`` is ``torch.nn``); a string parent therefore stays a string, the
merged expression, so the saved ``config.yml`` records exactly what ran. A parent given as a mapping is merged as
one. Values must be Python literals (numbers, strings, booleans, ``None``, lists / tuples / dicts of them) or a
``torch.nn`` class (written ``nn.ReLU``).
"""

from __future__ import annotations

import ast
from typing import Any

from torch import nn

__all__ = ["merge_dotted_keys"]


def _value_source(key: str, value: Any) -> str:
    """Python source that evaluates to ``value`` in the zoo's namespace.

    :raises ValueError: for a value that is neither a literal nor a ``torch.nn`` class, naming the key
    """
    if isinstance(value, type):
        name = value.__name__
        if getattr(nn, name, None) is value:
            return f"nn.{name}"
    source = repr(value)
    try:
        same = ast.literal_eval(source) == value
    except (ValueError, SyntaxError):
        same = False
    if not same:
        raise ValueError(
            f"--hyperparams {key}: {value!r} is neither a Python literal nor a torch.nn class; "
            f"write it into the whole {key.split('.')[0]} instead"
        )
    return source


def _merged_source(base: str, path: list[str], value: str) -> str:
    """Source of ``base`` (a dict expression) with ``path`` set to ``value``, the other entries kept."""
    head, rest = path[0], path[1:]
    if not rest:
        return f"{{**({base}), {head!r}: {value}}}"
    inner = f"(({base}).get({head!r}) or {{}})"
    return f"{{**({base}), {head!r}: {_merged_source(inner, rest, value)}}}"


def _merge_mapping(key: str, base: dict[str, Any], path: list[str], value: Any) -> dict[str, Any]:
    """A copy of ``base`` with ``path`` set to ``value``; intermediate mappings are copied, missing ones created."""
    out = dict(base)
    head, rest = path[0], path[1:]
    if not rest:
        out[head] = value
        return out
    inner = out.get(head) or {}
    if not isinstance(inner, dict):
        raise ValueError(f"--hyperparams {key}: {head!r} holds {inner!r}, not a mapping to merge into")
    out[head] = _merge_mapping(key, inner, rest, value)
    return out


def merge_dotted_keys(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """Fold each ``parent.child...`` key of ``hyperparams`` into ``parent`` (in key order; modified in place).

    :param hyperparams: one zoo YAML entry after the command line's ``--hyperparams`` were applied
    :return: the same dict, without dotted keys
    :raises ValueError: naming the key, for an empty part (``policy_kwargs..x``), a non-literal value, or a parent
        that is neither a keyword string nor a mapping
    """
    for key in sorted(k for k in hyperparams if "." in k):
        parent, *path = key.split(".")
        if not parent or not all(path):
            raise ValueError(f"--hyperparams {key}: a dotted key is parent.child with no empty part")
        value = hyperparams.pop(key)
        base = hyperparams.get(parent)
        if base is None:
            base = "dict()"  # a new keyword entry, kept as source like the zoo's own
        if isinstance(base, str):
            hyperparams[parent] = _merged_source(base, path, _value_source(key, value))
        elif isinstance(base, dict):
            hyperparams[parent] = _merge_mapping(key, base, path, value)
        else:
            raise ValueError(f"--hyperparams {key}: {parent} is {base!r}, not a keyword dict to merge into")
    return hyperparams
