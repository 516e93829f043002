"""edsac/Highway-v0: API checks, determinism, config errors, traffic vs highway-env's IDM, SB3 smoke run."""

from __future__ import annotations

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.config import extend_config
from edsac_envs.core.road import Road
from edsac_envs.core.traffic_interface import EgoPose
from edsac_envs.traffic.idm_mobil import IDMMobilTraffic

SMALL = {"traffic": {"vehicles_count": 20}, "road": {"length": 6000.0}}


def _deep(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _deep(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def make(**kw) -> gym.Env:
    """A small env (20 vehicles, 6 km road) with config overrides deep-merged on top."""
    return gym.make("edsac/Highway-v0", config=_deep(SMALL, kw.pop("config", {})), **kw)


def test_gymnasium_and_sb3_check_env():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make()
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.observation_space["vehicles"].shape == (20, 6)
    assert env.observation_space["ego"].shape == (20,)
    np.testing.assert_allclose(env.action_space.low, [-np.pi / 9, -4.0], rtol=1e-6)
    np.testing.assert_allclose(env.action_space.high, [np.pi / 9, 2.0], rtol=1e-6)


def test_sequence_observation_mode():
    env = make(config={"observation_mode": "sequence"})
    obs, _ = env.reset(seed=1)
    assert isinstance(env.observation_space["vehicles"], gym.spaces.Sequence)
    assert env.observation_space.contains(obs)
    assert obs["vehicles"].shape == (int(obs["ego"][14] * 20), 6)  # M (scaled by 20) rows


def _rollout(seed: int, n: int = 60) -> tuple[list, list]:
    env = make()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    box = env.action_space
    assert isinstance(box, gym.spaces.Box)
    obs_list, rewards = [obs["vehicles"].copy()], []
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(box.low, box.high) * 0.1)
        obs_list.append(obs["vehicles"].copy())
        rewards.append((r, info["failure"]))
        if term or trunc:
            obs, _ = env.reset()
    return obs_list, rewards


def test_determinism_same_seed_same_episode():
    a, ra = _rollout(5)
    b, rb = _rollout(5)
    c, _ = _rollout(6)
    assert ra == rb
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))


def test_info_rewards_failure_and_truncation():
    env = make(config={"max_episode_steps": 5})
    _obs, info = env.reset(seed=0, options={"start_lane": 0})
    assert info["lane"] == 0
    assert set(info["rewards"]) == {"speed", "smooth", "rule", "safe"} and info["failure"] is None
    for _ in range(5):
        _, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        assert r == pytest.approx(sum(info["rewards"].values())) or term
    assert trunc and not term
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))


def test_failures_end_the_episode():
    env = make(config={"traffic": {"vehicles_count": 0}})
    env.reset(seed=0, options={"start_lane": 3})
    # Full left steering drives the ego off the left edge (or crosses a lane too soon first).
    for _ in range(100):
        _, r, term, _, info = env.step(np.array([np.pi / 9, 0.0], dtype=np.float32))
        if term:
            break
    assert term and r == -5000.0 and info["failure"] == "off_road"
    env.reset(seed=0, options={"start_lane": 1})
    for _ in range(100):
        _, r, term, _, info = env.step(np.array([np.pi / 9, 0.0], dtype=np.float32))
        if term:
            break
    assert term and info["failure"] == "lane_change_too_soon"


def test_config_errors_name_the_key():
    with pytest.raises(KeyError, match="vehicles_cont"):
        gym.make("edsac/Highway-v0", config={"traffic": {"vehicles_cont": 3}})
    with pytest.raises(KeyError, match="'lane_count'"):
        gym.make("edsac/Highway-v0", config={"lane_count": 3})
    with pytest.raises(KeyError, match=r"idm\.acc_maxx"):
        gym.make("edsac/Highway-v0", config={"traffic": {"idm": {"acc_maxx": 3}}})
    with pytest.raises(ValueError, match="traffic"):
        gym.make("edsac/Highway-v0", config={"traffic": 3})
    # Nested overrides keep the other defaults (highway-env's shallow update would drop them).
    env = gym.make("edsac/Highway-v0", config={"traffic": {"idm": {"time_gap": 2.0}}})
    assert env.unwrapped.config["traffic"]["idm"]["acc_max"] == 3.0
    assert env.unwrapped.config["traffic"]["idm"]["time_gap"] == 2.0
    base = {"a": 1, "b": {"c": 2}}
    assert extend_config(base, {"b": {"d": 3}, "e": 4}) == {"a": 1, "b": {"c": 2, "d": 3}, "e": 4}
    with pytest.raises(KeyError, match=r"b\.c"):
        extend_config(base, {"b": {"c": 5}})


def test_render_rgb_array_shows_the_scene():
    env = make(render_mode="rgb_array", config={"screen_width": 400, "screen_height": 160})
    env.reset(seed=2)
    frame = env.render()
    assert frame.shape == (160, 400, 3) and frame.dtype == np.uint8
    assert (np.abs(frame.astype(int) - [40, 90, 230]).sum(axis=2) < 10).any()  # the ego is drawn (blue)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5


def test_idm_matches_highway_env_idm_vehicle():
    """Same leader scenario (single straight lane, two 5 m cars, leader brakes then cruises) in both simulators."""
    from highway_env.road.road import Road as HWRoad
    from highway_env.road.road import RoadNetwork
    from highway_env.vehicle.behavior import IDMVehicle

    dt, steps = 0.1, 200
    net = RoadNetwork.straight_road_network(1, length=10000, speed_limit=50.0)
    hw = HWRoad(network=net, np_random=np.random.RandomState(0))
    lane = net.get_lane(("0", "1", 0))
    follower = IDMVehicle(hw, lane.position(0.0, 0.0), speed=30.0, target_speed=30.0, enable_lane_change=False)
    leader = IDMVehicle(hw, lane.position(40.0, 0.0), speed=25.0, target_speed=20.0, enable_lane_change=False)
    hw.vehicles = [follower, leader]

    road = Road([(10000.0, 0.0)], n_lanes=1, speed_ranges_kmh=((0.0, 180.0),))
    idm = {**IDMMobilTraffic().config["idm"], "time_gap": IDMVehicle.TIME_WANTED}  # highway-env's 1.5 s, not our 1.0 s
    traffic = IDMMobilTraffic(
        {
            "mobil": {**IDMMobilTraffic().config["mobil"], "enabled": False},
            "idm": idm,
            "window_behind": 1e5,
            "window_ahead": 1e5,
        }
    )
    traffic.set_vehicles(
        road,
        s=np.array([0.0, 40.0]),
        d=0.0,
        speed=np.array([30.0, 25.0]),
        v_pref=np.array([30.0, 20.0]),
        length=5.0,
        width=2.0,
    )
    far = EgoPose(x=-5e4, y=0.0, heading=0.0, speed=0.0, length=5.0, width=2.0, s=-5e4, d=0.0)
    ours, theirs = [], []
    for _ in range(steps):
        hw.act()
        hw.step(dt)
        traffic.step(far, dt)
        theirs.append([follower.speed, leader.position[0] - follower.position[0]])
        ours.append([traffic.speed[0], traffic.s[1] - traffic.s[0]])
    ours, theirs = np.array(ours), np.array(theirs)
    assert theirs[:, 0].min() < 21.0  # the scenario does exercise braking
    np.testing.assert_allclose(ours[:, 0], theirs[:, 0], atol=0.05)
    np.testing.assert_allclose(ours[:, 1], theirs[:, 1], atol=0.1)


def test_traffic_window_recycling_and_lane_changes():
    env = make(config={"traffic": {"vehicles_count": 40}})
    env.reset(seed=3, options={"start_lane": 3})
    base = env.unwrapped
    ids0 = set(base.backend.ids.tolist())
    changed = 0
    for _ in range(300):
        _, _, term, trunc, _ = env.step(np.array([0.0, 0.0], dtype=np.float32))
        changed += int(base.backend.changing.sum())
        assert base.backend.n == 40
        rel = base.backend.s - base.task.s
        assert rel.min() > -base.config["traffic"]["window_behind"] - 80 and rel.max() < 450 + 80
        if term or trunc:
            break
    assert changed > 0  # MOBIL lane changes happened, executed over several steps
    assert set(base.backend.ids.tolist()) != ids0  # vehicles were recycled with new ids
    # Trucks only in their lanes.
    trucks = base.backend.kind == 3
    assert np.all(np.isin(base.backend.target[trucks], [0, 1]))


def test_sb3_sac_smoke_run():
    from stable_baselines3 import SAC

    env = make(config={"traffic": {"vehicles_count": 10}})
    model = SAC(
        "MultiInputPolicy",
        env,
        learning_starts=50,
        batch_size=32,
        buffer_size=500,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(200)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_reference_driver_drives_safely_and_changes_lanes():
    from edsac_envs.drivers import IDMMobilDriver

    env = make(config={"traffic": {"vehicles_count": 0}, "start_speed_kmh": 70.0})
    driver = IDMMobilDriver(env)
    obs, _ = env.reset(seed=0, options={"start_lane": 1})
    lanes = []
    for _ in range(300):
        action, _ = driver.predict(obs, deterministic=True)
        assert env.action_space.contains(action)
        obs, _, term, _trunc, info = env.step(action)
        assert not term, info["failure"]
        lanes.append(info["lane"])
    # Empty road: lane 2's higher limit (120 vs 100 km/h) pulls it left once; lane 3 has the same limit, so the
    # keep-right bias keeps it in lane 2, centred, at 120 km/h.
    assert lanes[0] == 1 and lanes[-1] == 2 and np.all(np.diff(lanes) >= 0)
    assert info["speed"] == pytest.approx(120 / 3.6, abs=1.0)
    assert abs(env.unwrapped.task.d - 1.875) < 0.2
    env = make()
    driver = IDMMobilDriver(env)
    obs, _ = env.reset(seed=1, options={"start_lane": 0})
    for _ in range(200):
        obs, _, term, _, info = env.step(driver.predict(obs)[0])
        assert not term, info["failure"]
