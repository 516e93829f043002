"""The algorithm registry: every key loads what its algorithm saved, the zoo and the loaders agree with it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from sb3_contrib import TQC
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_edsac import DSAC, EDDPG, EDSAC, ESAC, ETD3
from sb3_edsac.harness import registry, zoo
from sb3_edsac.harness.evaluation.loading import ALGO_NAMES, detect_algo, load_model
from sb3_edsac.toy_envs import SetToyEnv

# Written out here, not read from the registry: the test must fail when the registry maps a key to another class.
EXPECTED: dict[str, tuple[type[Any], str]] = {  # key -> (class that trains it, key detect_algo reports)
    "dsac": (DSAC, "dsac"),
    "edsac": (EDSAC, "edsac"),
    "edsac_m6": (EDSAC, "edsac"),  # E-DSAC on the 6 nearest vehicles: same class, own zoo key
    "esac": (ESAC, "esac"),
    "etd3": (ETD3, "etd3"),
    "eddpg": (EDDPG, "eddpg"),
    "sac": (SAC, "sac"),
    "td3": (TD3, "td3"),
    "ddpg": (DDPG, "ddpg"),
    "tqc": (TQC, "tqc"),
}
OURS = ("dsac", "edsac", "edsac_m6", "esac", "etd3", "eddpg")
ESC_SMALL: dict[str, object] = {"net_arch": [8], "features_extractor_kwargs": {"net_arch": [8]}}


def _small_kwargs(cls: type[OffPolicyAlgorithm]) -> dict[str, object]:
    """Tiny nets: the ESC algorithms take encoder sizes, the others the SB3 default extractor.

    :param cls: the algorithm
    :return: its ``policy_kwargs``
    """
    return ESC_SMALL if cls in (EDSAC, ESAC, ETD3, EDDPG) else {"net_arch": [8]}


def test_keys_are_the_zoo_keys_and_the_loader_names() -> None:
    assert set(registry.ALGORITHMS) == set(EXPECTED)
    assert tuple(registry.OUR_ALGORITHMS) == OURS and set(registry.BASELINES) == {"sac", "td3", "ddpg", "tqc"}
    assert dict(zoo.ALGO_CLASSES) == dict(registry.OUR_ALGORITHMS)
    assert set(ALGO_NAMES) == set(EXPECTED)


@pytest.mark.parametrize("key", list(EXPECTED))
def test_every_key_loads_a_model_saved_by_its_algorithm(tmp_path: Path, key: str) -> None:
    cls, detected = EXPECTED[key]
    model = cls(
        "MultiInputPolicy",
        SetToyEnv(n_max=4, d1=3, d2=2, max_steps=5),
        buffer_size=10,
        seed=0,
        policy_kwargs=_small_kwargs(cls),
        device="cpu",
    )
    model.save(tmp_path / "model.zip")
    assert registry.algo_class(key) is cls
    loaded = registry.algo_class(key).load(tmp_path / "model.zip", device="cpu")
    assert type(loaded) is cls
    # the evaluation loader: the key it detects resolves to the same class, and an explicit key loads the zip too
    assert detect_algo(tmp_path / "model.zip") == detected
    assert type(load_model(tmp_path / "model.zip")) is cls
    assert type(load_model(tmp_path / "model.zip", algo=key)) is cls


def test_names_are_case_insensitive_and_ignore_hyphens() -> None:
    assert registry.algo_class("E-DSAC") is EDSAC and registry.algo_class("TQC") is TQC
    assert registry.algo_class("EDSAC_M6") is EDSAC


def test_unknown_key_names_it_and_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown algo 'ppo2'") as info:
        registry.algo_class("ppo2")
    assert all(key in str(info.value) for key in EXPECTED)
    with pytest.raises(ValueError, match="'ppo2'"):
        load_model(Path(__file__), algo="ppo2")  # the name is checked before the file is read


def test_tables_are_read_only() -> None:
    with pytest.raises(TypeError):
        registry.ALGORITHMS["ppo"] = SAC  # type: ignore[index]  # the point: assignment must fail
    with pytest.raises(TypeError):
        zoo.ALGO_CLASSES["ppo"] = SAC  # type: ignore[index]  # the point: assignment must fail


def test_register_puts_the_registry_into_the_zoo() -> None:
    import rl_zoo3  # optional extra (zoo)
    from rl_zoo3 import hyperparams_opt

    zoo.register()
    for key, cls in registry.ALGORITHMS.items():  # ours added, the baselines the zoo's own classes
        assert rl_zoo3.ALGOS[key] is cls, key
    for key in OURS:
        assert key in hyperparams_opt.HYPERPARAMS_SAMPLER and key in hyperparams_opt.HYPERPARAMS_CONVERTER
    assert hyperparams_opt.HYPERPARAMS_SAMPLER["etd3"] is hyperparams_opt.HYPERPARAMS_SAMPLER["td3"]
    assert hyperparams_opt.HYPERPARAMS_SAMPLER["edsac_m6"] is zoo.sample_dsac_params
