"""Config assembly and validation: shared sections plus each backend's own, declared types of nullable keys.

No SUMO simulation is started: the SUMO env's config is checked through its class methods.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.config import ConfigTypeError, Nullable, merge_config
from edsac_envs.core.road import Road
from edsac_envs.highway_env import EDSACHighwayEnv
from edsac_envs.sumo_env import SumoHighwayEnv, default_sumo_config
from edsac_envs.traffic.idm import default_idm_config, default_mobil_config
from edsac_envs.traffic.idm_mobil import IDMMobilTraffic, default_traffic_config
from edsac_envs.traffic.population import shared_traffic_config


def leaves(cfg: dict[str, Any], path: str = "") -> dict[str, Any]:
    """Dotted path -> value of every non-dict entry."""
    out: dict[str, Any] = {}
    for k, v in cfg.items():
        name = f"{path}.{k}" if path else k
        out.update(leaves(v, name) if isinstance(v, dict) else {name: v})
    return out


@pytest.mark.parametrize("env_class", [EDSACHighwayEnv, SumoHighwayEnv])
def test_every_none_default_key_has_a_declared_type(env_class: type[EDSACHighwayEnv]) -> None:
    defaults, types = leaves(env_class.default_config()), leaves(env_class.config_types())
    nullable = {k for k, v in defaults.items() if v is None}
    assert nullable <= set(types), sorted(nullable - set(types))
    assert set(types) <= set(defaults) and all(isinstance(t, Nullable) for t in types.values())


def test_each_env_adds_its_backend_section_to_the_shared_config() -> None:
    shared = leaves(EDSACHighwayEnv.shared_config())
    assert shared == leaves(SumoHighwayEnv.shared_config())
    numpy_keys = set(leaves(EDSACHighwayEnv.default_config())) - set(shared)
    sumo_keys = set(leaves(SumoHighwayEnv.default_config())) - set(shared)
    assert numpy_keys == {f"traffic.idm.{k}" for k in default_idm_config()} | {
        f"traffic.mobil.{k}" for k in default_mobil_config()
    }
    assert sumo_keys == {f"sumo.{k}" for k in default_sumo_config()}
    assert EDSACHighwayEnv.default_config()["traffic"] == default_traffic_config()
    assert set(EDSACHighwayEnv.shared_config()["traffic"]) == set(shared_traffic_config())


@pytest.mark.parametrize(
    "override,key",
    [
        ({"traffic": {"vehicles_count": "many"}}, "traffic.vehicles_count"),
        ({"traffic": {"vehicles_count": 2.5}}, "traffic.vehicles_count"),
        ({"traffic": {"vehicles_count": True}}, "traffic.vehicles_count"),
        ({"traffic": {"vehicles_density": "dense"}}, "traffic.vehicles_density"),
        ({"road": {"seed": "zero"}}, "road.seed"),
        ({"road": {"curvature_profile": 3}}, "road.curvature_profile"),
        ({"start_lane": 1.5}, "start_lane"),
        ({"start_speed_kmh": "fast"}, "start_speed_kmh"),
        ({"start_lane": {"lane": 1}}, "start_lane"),
        ({"start_lane_weights": 1.0}, "start_lane_weights"),
    ],
)
def test_ill_typed_nullable_keys_name_the_key(override: dict, key: str) -> None:
    with pytest.raises(ConfigTypeError, match=f"'{re.escape(key)}' must be None or"):
        gym.make("edsac/Highway-v0", config=override)


def test_nullable_keys_take_none_or_their_type() -> None:
    env: Any = gym.make(
        "edsac/Highway-v0", config={"traffic": {"vehicles_count": 12}, "start_speed_kmh": 80, "road": {"length": 6000.0}}
    )
    cfg = env.unwrapped.config
    assert cfg["traffic"]["vehicles_count"] == 12 and cfg["start_speed_kmh"] == 80.0
    assert isinstance(cfg["start_speed_kmh"], float)
    env.unwrapped.configure({"traffic": {"vehicles_count": None}, "start_speed_kmh": None})
    assert cfg is not env.unwrapped.config and env.unwrapped.config["traffic"]["vehicles_count"] is None
    with pytest.raises(ConfigTypeError, match=r"traffic\.vehicles_count"):  # still typed after a None
        env.unwrapped.configure({"traffic": {"vehicles_count": "many"}})
    env.close()


def test_sumo_section_types_without_starting_sumo() -> None:
    base, types = SumoHighwayEnv.default_config(), SumoHighwayEnv.config_types()
    merged = merge_config(base, {"sumo": {"context_radius": 120, "cache_dir": Path("/tmp/x"), "sumo_home": None}}, types=types)
    assert merged["sumo"]["context_radius"] == 120.0 and merged["sumo"]["cache_dir"] == Path("/tmp/x")
    for bad, key in (
        ({"context_radius": "far"}, "sumo.context_radius"),
        ({"cache_dir": 3}, "sumo.cache_dir"),
        ({"lateral_resolution": "fine"}, "sumo.lateral_resolution"),
    ):
        with pytest.raises(ConfigTypeError, match=re.escape(key)):
            merge_config(base, {"sumo": bad}, types=types)
    with pytest.raises(KeyError, match=r"traffic\.idm"):  # the numpy backend's section does not exist on SUMO
        merge_config(base, {"traffic": {"idm": {"acc_max": 2.0}}}, types=types)


def test_nullable_marker() -> None:
    assert Nullable(int) == Nullable(int) and Nullable(int) != Nullable(float) and repr(Nullable(str)) == "Nullable(str)"
    assert Nullable(os.PathLike).check("k", "a/b") == "a/b"
    with pytest.raises(TypeError, match="Nullable takes"):
        Nullable(dict)
    # Keys whose default is None and that are not declared still accept anything (the old rule).
    assert merge_config({"x": None}, {"x": {"any": "thing"}}) == {"x": {"any": "thing"}}


def test_backend_vehicle_count_reads_the_validated_config() -> None:
    """The type checks live in the config now; the backend only computes the count."""
    cfg = default_traffic_config()
    road = Road([(6000.0, 0.0)])
    assert IDMMobilTraffic({**cfg, "vehicles_count": 7}).vehicle_count(road) == 7
    with pytest.raises(ValueError, match="both None"):
        IDMMobilTraffic({**cfg, "vehicles_count": None, "vehicles_density": None}).vehicle_count(road)
    with pytest.raises(ValueError, match=">= 0"):
        IDMMobilTraffic({**cfg, "vehicles_count": -1}).vehicle_count(road)


def _start_lanes(weights: list[float] | None, seeds: range) -> list[int]:
    """The ego's start lane for each seed (no warm-up: the lane is drawn before the traffic)."""
    env: Any = gym.make("edsac/Highway-v0", config={"start_lane_weights": weights, "traffic": {"warmup_time": 0.0}})
    lanes = []
    for seed in seeds:
        env.reset(seed=seed)
        lanes.append(env.unwrapped.task.lane)
    env.close()
    return lanes


def test_start_lane_weights_set_the_random_start_lane() -> None:
    assert set(_start_lanes([1.0, 0.0, 0.0, 0.0], range(8))) == {0}
    assert set(_start_lanes([0.0, 0.0, 0.0, 5.0], range(8))) == {3}  # any scale; lane 0 is the rightmost
    lanes = np.array(_start_lanes([3.0, 1.0, 0.0, 0.0], range(80)))
    assert set(lanes) == {0, 1} and 0.6 < np.mean(lanes == 0) < 0.9  # 3 : 1 (binomial std 0.05 around 0.75)
    assert len(set(_start_lanes(None, range(40)))) == 4  # the default stays uniform over all lanes


def test_start_lane_overrides_the_weights() -> None:
    env: Any = gym.make(
        "edsac/Highway-v0", config={"start_lane_weights": [1.0, 0.0, 0.0, 0.0], "traffic": {"warmup_time": 0.0}}
    )
    env.reset(seed=0, options={"start_lane": 2})
    assert env.unwrapped.task.lane == 2
    env.close()


@pytest.mark.parametrize("weights", [[1.0, 1.0], [1.0, -1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0], [1.0, float("nan"), 1.0, 1.0]])
def test_bad_start_lane_weights_name_the_key(weights: list[float]) -> None:
    with pytest.raises(ValueError, match="start_lane_weights must be 4"):  # highway-env resets in __init__
        gym.make("edsac/Highway-v0", config={"start_lane_weights": weights})
    env: Any = gym.make("edsac/Highway-v0")
    with pytest.raises(ValueError, match="start_lane_weights must be 4"):  # and on a reconfigured env
        env.reset(seed=0, options={"config": {"start_lane_weights": weights}})
    env.close()


def _drive(config: dict, action: list[float], steps: int) -> tuple[float, list[float]]:
    """The ego vehicle's final velocity (km/h, simulated) and the applied acc_x_exp of each step, for a constant action
    on an empty road."""
    env: Any = gym.make("edsac/Highway-v0", config={"traffic": {"vehicles_count": 0, "warmup_time": 0.0}, **config})
    env.reset(seed=0, options={"start_lane": 1})
    applied = []
    for _ in range(steps):
        _, _, terminated, _, info = env.step(np.array(action, dtype=np.float32))
        applied.append(float(info["action"][1]))
        assert not terminated
    ego_kmh = float(env.unwrapped.task.ego.u) * 3.6
    env.close()
    return ego_kmh, applied


def test_lateral_only_mode_holds_the_ego_vehicle_at_the_set_velocity() -> None:
    """``speed_hold_kmh``: full throttle or full brake from the policy, the ego vehicle still settles at the held
    velocity (a flipped controller sign would run away); without it the same actions change the velocity. Every number
    here is a simulated vehicle state, nothing is timed."""
    for start_kmh, action in ((30.0, [0.0, 2.0]), (12.0, [0.0, -4.0])):
        ego_kmh, applied = _drive({"speed_hold_kmh": 20.0, "start_speed_kmh": start_kmh}, action, 150)
        assert abs(ego_kmh - 20.0) < 0.5, (start_kmh, ego_kmh)
        first_command = np.clip(20.0 / 3.6 - start_kmh / 3.6, -4.0, 2.0)  # P-control (m/s^2), clipped
        assert applied[0] == pytest.approx(first_command, abs=1e-6)
    ego_kmh_free, applied = _drive({"start_speed_kmh": 30.0}, [0.0, 2.0], 50)
    assert ego_kmh_free > 50.0 and set(applied) == {2.0}
    with pytest.raises(ValueError, match="speed_hold_kmh must be a positive speed"):
        gym.make("edsac/Highway-v0", config={"speed_hold_kmh": -5.0})
