"""Regression tests of the highway env fixes: the reference driver's per-episode state and IDM parameters, the
per-policy-step steering increment, no leftover highway-env config keys, and typed config validation."""

from __future__ import annotations

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.drivers import IDMMobilDriver

EMPTY = {"traffic": {"vehicles_count": 0}, "road": {"length": 6000.0}, "start_speed_kmh": 70.0}
"""Empty 6 km road, ego at 70 km/h: from lane 1 the driver changes to lane 2 (higher limit) once allowed."""


def _empty_env(**config) -> gym.Env:
    """An ``edsac/Highway-v0`` env on :data:`EMPTY` with top-level overrides.

    :param config: top-level config keys replacing those of :data:`EMPTY`
    """
    return gym.make("edsac/Highway-v0", config={**EMPTY, **config})


def _drive_into_lane_change(env: gym.Env, driver: IDMMobilDriver, seed: int = 0) -> dict:
    """Reset in lane 1 and let ``driver`` drive until it has chosen lane 2 but the ego is still in lane 1.

    :param env: an env on :data:`EMPTY`
    :param driver: the driver under test
    :param seed: reset seed
    :return: the last observation
    """
    obs, _ = env.reset(seed=seed, options={"start_lane": 1})
    task = env.unwrapped.task
    for _ in range(100):
        action, _ = driver.predict(obs)
        obs, _, term, _, info = env.step(action)
        assert not term, info["failure"]
        if task.lane == 1 and task.d > task.road.lane_center(1) + 0.3:  # steering left, not yet across
            return obs
    raise AssertionError("the driver never started the lane change to lane 2")


# ---------------------------------------------------------------- driver: per-episode state
def test_driver_reused_over_resets_acts_like_a_fresh_driver():
    """The lane target chosen late in one episode must not steer the ego in the next one."""
    env = _empty_env()
    reused = IDMMobilDriver(env)
    _drive_into_lane_change(env, reused)
    for seed in (1, 2):
        obs, _ = env.reset(seed=seed, options={"start_lane": 1})
        fresh = IDMMobilDriver(env)
        for _ in range(30):  # 3 s: no lane change allowed yet (t_lanekeep < 3.5 s)
            action, _ = reused.predict(obs)
            np.testing.assert_array_equal(action, fresh.predict(obs)[0])
            obs, _, term, _, info = env.step(action)
            assert not term, info["failure"]
            assert info["lane"] == 1
        _drive_into_lane_change(env, reused, seed)  # leave a target behind for the next reset


def test_driver_resets_on_episode_start_flag():
    """``episode_start=True`` forgets the lane target even when the env kept its task object."""
    env = _empty_env()
    driver = IDMMobilDriver(env)
    obs = _drive_into_lane_change(env, driver)
    task = env.unwrapped.task
    # Re-place the ego on lane 1's centre with a fresh lane-keeping clock, in the same task object.
    task.set_ego(task.s, float(task.road.lane_center(1)), task.ego.u)
    fresh_action, _ = IDMMobilDriver(env).predict(obs)
    assert fresh_action[0] == pytest.approx(0.0, abs=1e-3)  # keeps its lane: nothing to steer
    stale_action, _ = driver.predict(obs)  # no flag, same task object: still heading for lane 2
    assert stale_action[0] > 1e-3
    action, _ = driver.predict(obs, episode_start=np.array([True]))
    np.testing.assert_array_equal(action, fresh_action)


def test_driver_detects_a_reset_by_the_step_counter():
    """An env whose reset keeps the task object but sets its step counter back to 0 starts a new episode."""
    env = _empty_env()
    driver = IDMMobilDriver(env)
    obs = _drive_into_lane_change(env, driver)
    base = env.unwrapped
    base.task.set_ego(base.task.s, float(base.task.road.lane_center(1)), base.task.ego.u)
    base.steps = 0
    action, _ = driver.predict(obs)
    np.testing.assert_array_equal(action, IDMMobilDriver(env).predict(obs)[0])


def test_driver_episode_start_per_sub_env_of_a_vec_env():
    """In a VecEnv only the flagged sub-env's state is reset."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([_empty_env, _empty_env])
    driver = IDMMobilDriver(venv)
    for i, e in enumerate(venv.envs):
        e.reset(seed=i, options={"start_lane": 1})
    obs = None
    for _ in range(100):
        actions, _ = driver.predict(obs)
        for e, a in zip(venv.envs, actions):
            e.step(a)
        tasks = [e.unwrapped.task for e in venv.envs]
        if all(t.lane == 1 and t.d > t.road.lane_center(1) + 0.3 for t in tasks):
            break
    else:
        raise AssertionError("the driver never started both lane changes")
    for t in tasks:
        t.set_ego(t.s, float(t.road.lane_center(1)), t.ego.u)
    actions, _ = driver.predict(obs, episode_start=np.array([True, False]))
    assert actions[0, 0] == pytest.approx(0.0, abs=1e-3)  # forgot lane 2: keeps lane 1
    assert actions[1, 0] > 1e-3  # not flagged, same task: still changing to lane 2


# ---------------------------------------------------------------- driver: the env's IDM parameters
def _following_acc(env: gym.Env, driver: IDMMobilDriver, gap: float = 60.0) -> float:
    """acc_x_exp (m/s^2) the driver commands right after a reset in lane 1 behind a leader ``gap`` m ahead at its speed.

    :param env: an env on :data:`EMPTY`
    :param driver: the driver under test
    :param gap: centre distance to the leader (m)
    """
    obs, _ = env.reset(seed=0, options={"start_lane": 1})
    task = env.unwrapped.task
    task.set_traffic(task.make_traffic(s=[task.s + gap], d=[task.d], speed=[task.ego.u]))
    return float(driver.predict(obs)[0][1])


def _idm_expected(task, time_gap: float, gap: float = 60.0) -> float:
    """IDM acceleration (m/s^2) of the ego behind an equal-speed 4.8 m leader ``gap`` m ahead, default IDM otherwise.

    :param task: the env's task core (ego speed, lane limit)
    :param time_gap: IDM time gap (s)
    :param gap: centre distance (m)
    """
    from edsac_envs.traffic.idm_mobil import default_traffic_config, idm_acceleration

    idm = default_traffic_config()["idm"]
    u = np.array([task.ego.u])
    a = idm_acceleration(
        u,
        np.array([task.road.speed_upper[task.lane]]),
        np.array([gap]),
        u,
        np.array([4.8]),
        idm["acc_max"],
        idm["decel_comfort"],
        time_gap,
        idm["jam_distance"],
        idm["delta"],
    )
    return float(np.clip(a[0], -4.0, 2.0))


def test_driver_follows_with_the_env_configured_idm_time_gap():
    accs = {}
    for time_gap in (1.0, 2.5):
        env = gym.make("edsac/Highway-v0", config={**EMPTY, "traffic": {"vehicles_count": 0, "idm": {"time_gap": time_gap}}})
        accs[time_gap] = _following_acc(env, IDMMobilDriver(env))
        assert accs[time_gap] == pytest.approx(_idm_expected(env.unwrapped.task, time_gap), abs=1e-4)
    assert accs[2.5] < accs[1.0] - 1.0  # the longer wanted gap brakes where the short one still accelerates
    assert accs[2.5] < 0.0 < accs[1.0]


def test_driver_uses_each_sub_env_idm_parameters_in_a_vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv

    def make(time_gap: float):
        return lambda: gym.make(
            "edsac/Highway-v0", config={**EMPTY, "traffic": {"vehicles_count": 0, "idm": {"time_gap": time_gap}}}
        )

    venv = DummyVecEnv([make(1.0), make(2.5)])
    driver = IDMMobilDriver(venv)
    for e in venv.envs:
        e.reset(seed=0, options={"start_lane": 1})
        task = e.unwrapped.task
        task.set_traffic(task.make_traffic(s=[task.s + 60.0], d=[task.d], speed=[task.ego.u]))
    actions, _ = driver.predict(None)
    for e, a, time_gap in zip(venv.envs, actions, (1.0, 2.5)):
        assert float(a[1]) == pytest.approx(_idm_expected(e.unwrapped.task, time_gap), abs=1e-4)


def test_driver_falls_back_to_the_default_idm_on_the_sumo_env():
    """The SUMO env's traffic has no IDM section: the driver uses the IDM backend's defaults and still drives."""
    from edsac_envs.traffic.idm_mobil import default_traffic_config

    env = gym.make("edsac/SumoHighway-v0", config={"road": {"length": 6000.0}, "traffic": {"vehicles_count": 5}})
    try:
        assert "idm" not in env.unwrapped.config["traffic"]
        idm = default_traffic_config()["idm"]
        expected = tuple(float(idm[k]) for k in ("acc_max", "decel_comfort", "time_gap", "jam_distance", "delta"))
        assert IDMMobilDriver.idm_parameters(env) == expected
        driver = IDMMobilDriver(env)
        obs, _ = env.reset(seed=0, options={"start_lane": 1})
        for _ in range(5):
            action, _ = driver.predict(obs)
            assert env.action_space.contains(action)
            obs, _, term, trunc, info = env.step(action)
            assert not (term or trunc), info["failure"]
    finally:
        env.close()


# ---------------------------------------------------------------- steering increment per policy step
@pytest.mark.parametrize("sim_hz", [10, 20, 40])
def test_one_step_moves_the_wheel_by_dxi_whatever_the_simulation_frequency(sim_hz):
    env = _empty_env(simulation_frequency=sim_hz, policy_frequency=10)
    env.reset(seed=0, options={"start_lane": 1})
    ego = env.unwrapped.task.ego
    for dxi in (0.1, -0.05, 0.0):
        xi0 = ego.xi
        env.step(np.array([dxi, 0.0], dtype=np.float32))
        assert ego.xi - xi0 == pytest.approx(float(np.float32(dxi)), abs=1e-9)


def _integrate(frames: int, actions: list[tuple[float, float]]) -> list[float]:
    """Ego state after :meth:`DrivingTask.step` at 10 Hz policy / ``10 * frames`` Hz simulation on an empty straight.

    :param frames: frames per policy step
    :param actions: ``[(dxi (rad), acc_x_exp (m/s^2)), ...]``
    :return: x (m), y (m), phi (rad), u (m/s), v (m/s), w (rad/s), xi (rad), acc_x (m/s^2)
    """
    from edsac_envs.core import DrivingTask, Road

    task = DrivingTask(Road([(3000.0, 0.0)]))
    task.set_ego(s=100.0, d=-1.875, speed=20.0)
    for a in actions:
        task.step(np.array(a), None, 0.1 / frames, frames)
    e = task.ego
    return [e.x, e.y, e.phi, e.u, e.v, e.w, e.xi, e.acc_x]


def test_steering_increment_is_spread_over_the_frames():
    """At 20/10 Hz each of the 2 frames turns the wheel by dxi / 2; at 10/10 Hz the single frame by dxi (unchanged)."""
    from edsac_envs.core.vehicle import EgoVehicle, VehicleParams

    actions = [(0.1, 1.0), (0.05, -2.0), (-0.2, 0.5), (0.0, 0.0)]
    for frames in (1, 2):
        ref = EgoVehicle(VehicleParams())
        ref.set_state(100.0, -1.875, 0.0, 20.0)
        for dxi, acc in actions:
            for _ in range(frames):
                ref.step(dxi / frames, acc, 0.1 / frames)
        assert _integrate(frames, actions) == [ref.x, ref.y, ref.phi, ref.u, ref.v, ref.w, ref.xi, ref.acc_x]
    assert _integrate(2, actions)[6] == pytest.approx(sum(a[0] for a in actions), abs=1e-12)


# ---------------------------------------------------------------- no leftover highway-env keys
HIGHWAY_ENV_LEFTOVERS = {
    "manual_control": True,
    "real_time_rendering": True,
    "show_trajectories": True,
    "render_agent": False,
    "offscreen_rendering": True,
}
"""highway-env ``AbstractEnv`` keys (with non-default values) that the E-DSAC envs do not implement."""


@pytest.mark.parametrize("env_id", ["edsac/Highway-v0", "edsac/SumoHighway-v0"])
@pytest.mark.parametrize("key", sorted(HIGHWAY_ENV_LEFTOVERS))
def test_unimplemented_highway_env_keys_are_rejected(env_id, key):
    from edsac_envs.highway_env import EDSACHighwayEnv

    assert key not in EDSACHighwayEnv.default_config()
    with pytest.raises(KeyError, match=f"'{key}'"):  # raised by the config merge, before any simulation starts
        gym.make(env_id, config={key: HIGHWAY_ENV_LEFTOVERS[key]})


def test_rendering_works_without_the_highway_env_keys():
    env = gym.make(
        "edsac/Highway-v0",
        config={"traffic": {"vehicles_count": 5}, "road": {"length": 6000.0}, "screen_width": 200, "screen_height": 80},
        render_mode="rgb_array",
    )
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    assert env.render().shape == (80, 200, 3)
    env.close()


# ---------------------------------------------------------------- config value types
@pytest.mark.parametrize(
    ("config", "path", "value"),
    [
        ({"traffic": {"window_ahead": "far"}}, "traffic.window_ahead", "far"),
        ({"traffic": {"idm": {"time_gap": "1s"}}}, "traffic.idm.time_gap", "1s"),
        ({"traffic": {"vehicle_mix": {"truck": "lots"}}}, "traffic.vehicle_mix.truck", "lots"),
        ({"traffic": {"truck_lanes": 0}}, "traffic.truck_lanes", 0),
        ({"road": {"lanes_count": 4.5}}, "road.lanes_count", 4.5),
        ({"road": {"speed_ranges_kmh": "fast"}}, "road.speed_ranges_kmh", "fast"),
        ({"sensors": {"noise": "yes"}}, "sensors.noise", "yes"),
        ({"sensors": {"noise": 1}}, "sensors.noise", 1),
        ({"max_observed_vehicles": True}, "max_observed_vehicles", True),  # bools are not ints
        ({"reward": {"failure_reward": False}}, "reward.failure_reward", False),  # nor floats
        ({"observation_mode": 3}, "observation_mode", 3),
        ({"simulation_frequency": 20.5}, "simulation_frequency", 20.5),
    ],
)
def test_ill_typed_config_values_name_the_key_and_the_value(config, path, value):
    with pytest.raises(TypeError, match=rf"'{path}'.*{value!r}"):
        gym.make("edsac/Highway-v0", config=config)
    with pytest.raises(ValueError, match=rf"'{path}'"):  # also a ValueError, for callers that catch bad input so
        gym.make("edsac/Highway-v0", config=config)


def test_ill_typed_reset_config_and_sumo_config_are_rejected():
    from edsac_envs.config import merge_config
    from edsac_envs.sumo_env import SumoHighwayEnv

    env = gym.make("edsac/Highway-v0", config={"traffic": {"vehicles_count": 5}, "road": {"length": 6000}})
    with pytest.raises(TypeError, match=r"'traffic\.spawn_gap'"):
        env.reset(seed=0, options={"config": {"traffic": {"spawn_gap": "wide"}}})
    with pytest.raises(TypeError, match=r"'sumo\.recycle_every'.*'often'"):
        merge_config(SumoHighwayEnv.default_config(), {"sumo": {"recycle_every": "often"}})


def test_type_rules_of_merge_config():
    from edsac_envs.config import merge_config

    base = {"f": 1.0, "i": 2, "b": True, "s": "x", "l": [1.0, 2.0], "n": None, "o": {"k": 1}}
    out = merge_config(base, {"f": 3, "i": np.int64(4), "b": np.bool_(False), "s": "y", "l": (5.0,), "n": "anything"})
    assert out["f"] == 3.0 and type(out["f"]) is float  # ints where floats are, stored as float
    assert out["i"] == 4 and type(out["i"]) is int and out["b"] is False and out["l"] == (5.0,)
    assert merge_config(base, {"n": {"a": 1}})["n"] == {"a": 1} and merge_config(base, {"n": 2.5})["n"] == 2.5
    assert merge_config(base, {"f": np.float32(0.5), "l": np.zeros(2)})["f"] == 0.5
    assert merge_config(base, {"f": None, "i": None, "s": None})["i"] is None  # None means "automatic"/"off"
    for bad in ({"f": "1.0"}, {"f": True}, {"i": 2.0}, {"i": False}, {"b": 0}, {"s": b"x"}, {"l": 1.0}, {"o": {"k": "1"}}):
        with pytest.raises(TypeError, match=f"'{next(iter(bad))}"):
            merge_config(base, bad)
    # Merging into an already merged config keeps working (the stored types are the defaults').
    assert merge_config(merge_config(base, {"f": 2}), {"f": 2.5})["f"] == 2.5


REPO_CONFIGS = [
    {"traffic": {"vehicles_count": 20}, "road": {"length": 6000.0}},
    {"observation_mode": "sequence"},
    {"max_episode_steps": 5},
    {"traffic": {"vehicles_count": 0}, "start_speed_kmh": 70.0},
    {"traffic": {"idm": {"time_gap": 2.0}}},
    {"screen_width": 400, "screen_height": 160},
    {"traffic": {"vehicles_count": 0}, "start_speed_kmh": 20.0, "max_episode_steps": 40},
    {"traffic": {"vehicles_count": 50}, "sensors": {"noise": False}},
    {"max_episode_steps": 1000, "road": {"length": 8000.0}},
    {"simulation_frequency": 20, "policy_frequency": 10},
    {"road": {"seed": None, "length": 6000}, "start_lane": 2, "start_speed_kmh": 100},
    {"traffic": {"vehicles_count": 30, "vehicles_density": None}},
    {"traffic": {"vehicles_count": None, "vehicles_density": 12}},
    {"traffic": {"vehicles_count": None, "vehicles_density": 12.5}},
    {"road": {"curvature_profile": [[3000.0, 0.0], [1000, 1 / 2000]]}},
    {"sensors": {"noise_std": [0.3, 0.3, 0.3, 0.02, 0.2, 0.2]}, "reward": {"v_max_kmh": 100}},
]
"""Valid configs of the kinds used in the tests, README, notebooks, benchmarks and evaluation code."""

SUMO_CONFIGS = [
    {"road": {"length": 6000.0}, "traffic": {"vehicles_count": 30}},
    {"traffic": {"vehicles_count": 30}, "sumo": {"lateral_resolution": 0.8}},
    {"sumo": {"lateral_resolution": None, "ego_driver": "sumo", "context_radius": 150}},
    {"sumo": {"sumo_home": "/nonexistent/sumo", "extra_args": ["--no-warnings"], "recycle_every": 10}},
]


@pytest.mark.parametrize("config", REPO_CONFIGS)
def test_valid_repo_configs_still_pass(config):
    from edsac_envs.config import merge_config
    from edsac_envs.highway_env import EDSACHighwayEnv
    from edsac_envs.sumo_env import SumoHighwayEnv

    merged = merge_config(EDSACHighwayEnv.default_config(), config)
    merge_config(SumoHighwayEnv.default_config(), {k: v for k, v in config.items() if k != "traffic"})
    assert merge_config(merged, config) == merged  # re-merging (reset options) accepts the merged types


@pytest.mark.parametrize("config", SUMO_CONFIGS)
def test_valid_sumo_configs_still_pass(config):
    from edsac_envs.config import merge_config
    from edsac_envs.sumo_env import SumoHighwayEnv

    merge_config(SumoHighwayEnv.default_config(), config)


def test_valid_configs_build_and_step_the_env():
    env = gym.make(
        "edsac/Highway-v0",
        config={
            "road": {"length": 6000, "seed": None},
            "traffic": {"vehicles_count": 5},
            "start_speed_kmh": 90,
            "reward": {"v_max_kmh": 100},
        },
    )
    env.reset(seed=0, options={"config": {"road": {"length": 6500.5}}})
    _, r, _, _, _ = env.step(np.zeros(2, dtype=np.float32))
    assert np.isfinite(r) and env.unwrapped.config["road"]["length"] == 6500.5
