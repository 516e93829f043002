"""Dotted ``--hyperparams`` keys merge into the zoo's keyword strings: the other entries kept, errors by name."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from torch import nn

from sb3_edsac.harness.zoo.nested_keys import merge_dotted_keys

REPO = Path(__file__).resolve().parent.parent


def _zoo_eval(source: str) -> dict:
    """Evaluate a keyword string as the zoo does (in its own module, where ``nn`` is ``torch.nn``)."""
    import rl_zoo3.exp_manager

    return eval(source, vars(rl_zoo3.exp_manager))  # the zoo's own semantics, on our own config


def _yaml_policy_kwargs() -> str:
    config = yaml.safe_load((REPO / "zoo_configs/reduced_budget/edsac.yml").read_text())
    return config["edsac/Highway-v0"]["policy_kwargs"]


def test_one_entry_changes_and_the_rest_of_the_string_stays():
    original = _yaml_policy_kwargs()
    hp = {"policy_kwargs": original, "policy_kwargs.critic_layer_norm": True, "gamma": 0.99}
    merged = merge_dotted_keys(hp)
    assert set(merged) == {"policy_kwargs", "gamma"} and isinstance(merged["policy_kwargs"], str)
    assert _zoo_eval(merged["policy_kwargs"]) == {**_zoo_eval(original), "critic_layer_norm": True}


def test_deeper_keys_merge_into_the_nested_dict_and_classes_are_written_as_nn():
    original = _yaml_policy_kwargs()
    hp = {
        "policy_kwargs": original,
        "policy_kwargs.features_extractor_kwargs.net_arch": [64, 64],
        "policy_kwargs.activation_fn": nn.ReLU,
    }
    got = _zoo_eval(merge_dotted_keys(hp)["policy_kwargs"])
    want = _zoo_eval(original)
    assert got["activation_fn"] is nn.ReLU and got["net_arch"] == want["net_arch"]
    inner = dict(want.get("features_extractor_kwargs") or {})
    assert got["features_extractor_kwargs"] == {**inner, "net_arch": [64, 64]}


def test_a_missing_parent_is_created_and_a_mapping_parent_is_merged():
    assert _zoo_eval(merge_dotted_keys({"policy_kwargs.n_critics": 2})["policy_kwargs"]) == {"n_critics": 2}
    hp = {"replay_buffer_kwargs": {"a": 1, "b": {"c": 2}}, "replay_buffer_kwargs.b.d": 3}
    assert merge_dotted_keys(hp)["replay_buffer_kwargs"] == {"a": 1, "b": {"c": 2, "d": 3}}


def test_bad_dotted_keys_are_refused_by_name():
    with pytest.raises(ValueError, match=r"policy_kwargs\.\.x"):
        merge_dotted_keys({"policy_kwargs..x": 1})
    with pytest.raises(ValueError, match=r"policy_kwargs\.extractor"):
        merge_dotted_keys({"policy_kwargs": "dict()", "policy_kwargs.extractor": object()})
    with pytest.raises(ValueError, match=r"gamma\.x"):
        merge_dotted_keys({"gamma": 0.99, "gamma.x": 1})
    with pytest.raises(ValueError, match="'b' holds 2"):
        merge_dotted_keys({"kw": {"b": 2}, "kw.b.c": 1})
