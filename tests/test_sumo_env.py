"""``edsac/SumoHighway-v0`` on real libsumo: API parity with ``edsac/Highway-v0``, coupling, determinism, vector envs,
faults, the SUMO driver and clear errors. Tiny budgets: 6 km road, <= 30 vehicles, <= 1000 steps.

libsumo holds one simulation per process (further envs run on TraCI, see ``test_sumo_traci.py``): every test closes
its env (the ``make`` fixture does it).
"""

from __future__ import annotations

import math
import multiprocessing as mp
from collections.abc import Callable, Iterator

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.sumo_driver import SumoDriver
from edsac_envs.traffic.sumo_session import SumoNotFoundError

SMALL = {"road": {"length": 6000.0}, "traffic": {"vehicles_count": 30}}


@pytest.fixture
def make() -> Iterator[Callable[..., gym.Env]]:
    envs: list[gym.Env] = []

    def _make(env_id: str = "edsac/SumoHighway-v0", config: dict | None = None, **kw) -> gym.Env:
        cfg = {**SMALL, **(config or {})}
        env = gym.make(env_id, config=cfg, **kw)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


def _drive(env: gym.Env, seed: int, n: int) -> tuple[list, list]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out, rewards = [obs], []
    for _ in range(n):
        a = np.array([rng.uniform(-0.01, 0.01), rng.uniform(-1.0, 1.0)], dtype=np.float32)
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return out, rewards


def test_check_env_gymnasium_and_sb3(make) -> None:
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = make()
    # The close check makes (and closes twice) a second env while this one is open: it runs on TraCI.
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(env, warn=True)
    env.close()
    env.close()


def test_same_spaces_info_keys_and_config_as_highway(make) -> None:
    sumo, hw = make(), make("edsac/Highway-v0")
    assert sumo.observation_space == hw.observation_space
    assert sumo.action_space == hw.action_space
    _, i_s = sumo.reset(seed=1)
    _, i_h = hw.reset(seed=1)
    assert set(i_s) == set(i_h) and set(i_s["rewards"]) == set(i_h["rewards"])
    a = np.zeros(2, dtype=np.float32)
    assert set(sumo.step(a)[4]) == set(hw.step(a)[4])
    # same keys where they mean the same; IDM/MOBIL keys do not exist for SUMO; unknown keys are rejected
    cfg_s, cfg_h = sumo.unwrapped.config, hw.unwrapped.config
    assert set(cfg_s) - {"sumo"} == set(cfg_h)
    assert set(cfg_h["traffic"]) - set(cfg_s["traffic"]) == {"idm", "mobil"}
    with pytest.raises(KeyError, match=r"traffic\.idm"):
        gym.make("edsac/SumoHighway-v0", config={"traffic": {"idm": {"acc_max": 2.0}}})
    with pytest.raises(KeyError, match=r"sumo\.lateral_res"):
        gym.make("edsac/SumoHighway-v0", config={"sumo": {"lateral_res": 1.0}})


def test_same_seed_same_initial_scene_as_highway(make) -> None:
    sumo, hw = make(), make("edsac/Highway-v0")
    sumo.reset(seed=5)
    hw.reset(seed=5)
    ts, th = sumo.unwrapped.task, hw.unwrapped.task
    assert (ts.s, ts.d, ts.ego.u) == (th.s, th.d, th.ego.u)  # same ego draw
    # The SUMO context holds the vehicles near the ego; each sits exactly where the numpy backend drew it.
    a, b = ts.traffic, th.traffic
    assert len(a) > 3
    for k in range(len(a)):
        j = np.argmin(np.hypot(b.x - a.x[k], b.y - a.y[k]))
        assert math.hypot(b.x[j] - a.x[k], b.y[j] - a.y[k]) < 0.05
        assert a.length[k] == pytest.approx(b.length[j]) and a.kind[k] == b.kind[j]


def test_identical_reward_and_observation_for_the_same_scene(make) -> None:
    sumo, hw = make(), make("edsac/Highway-v0")
    sumo.reset(seed=2)
    hw.reset(seed=2)
    ts, th = sumo.unwrapped.task, hw.unwrapped.task
    for _ in range(20):  # let SUMO produce a real scene
        sumo.step(np.array([0.0, 0.3], dtype=np.float32))
    # (1) a constructed scene, driven through the shared core of both envs
    for task in (ts, th):
        task.set_ego(s=2500.0, d=-1.875, speed=27.0, phi_rel=0.01, v_y=0.1, t_lanekeep=1.0)
        task.set_traffic(
            task.make_traffic(
                s=[2515.0, 2480.0, 2530.0],
                d=[-1.875, 1.875, -5.625],
                speed=[25.0, 30.0, 22.0],
                length=[4.5, 4.8, 12.0],
                width=[1.8, 1.9, 2.5],
                kind=[1, 1, 3],
            )
        )
    rs, rh = ts.evaluate(None, action=np.array([0.01, 0.5])), th.evaluate(None, action=np.array([0.01, 0.5]))
    for key in rs.observation:
        np.testing.assert_array_equal(rs.observation[key], rh.observation[key])
    assert rs.reward == rh.reward and rs.terms == rh.terms and rs.failure == rh.failure
    # (2) the traffic SUMO produced, fed to the highway env's core
    sumo.step(np.zeros(2, dtype=np.float32))
    e = ts.ego
    th.set_ego(
        ts.s,
        ts.d,
        e.u,
        phi_rel=float(e.phi - ts.road_heading),
        v_y=e.v,
        yaw_rate=e.w,
        xi=e.xi,
        acc_x=e.acc_x,
        acc_y=e.acc_y,
        t_lanekeep=ts.t_lanekeep,
    )
    th.set_traffic(ts.traffic)
    th.last_action = ts.last_action
    rs, rh = ts.evaluate(None), th.evaluate(None)
    assert len(ts.traffic) > 0 and rs.observation["mask"].sum() > 0
    for key in rs.observation:
        np.testing.assert_allclose(rs.observation[key], rh.observation[key], atol=1e-6)
    assert rs.reward == pytest.approx(rh.reward, rel=1e-9) and rs.failure == rh.failure


def test_ego_pose_in_sumo_equals_the_bicycle_pose(make) -> None:
    env = make()
    env.reset(seed=3)
    base = env.unwrapped
    veh = base.session.libsumo.vehicle
    rng = np.random.default_rng(0)
    for _ in range(40):
        _, _, term, trunc, _ = env.step(np.array([rng.uniform(-0.05, 0.05), rng.uniform(-1, 1)], dtype=np.float32))
        e = base.task.ego
        half = 0.5 * e.params.length
        fx, fy = veh.getPosition("ego")
        assert fx == pytest.approx(e.x + half * math.cos(e.phi), abs=1e-6)
        assert fy == pytest.approx(e.y + half * math.sin(e.phi), abs=1e-6)
        assert veh.getAngle("ego") == pytest.approx((90.0 - math.degrees(e.phi)) % 360.0, abs=1e-6)
        assert veh.getSpeed("ego") == pytest.approx(e.u, abs=1e-6)
        if term or trunc:
            break


def test_determinism_per_seed(make) -> None:
    env = make()
    o1, r1 = _drive(env, 11, 60)
    o2, r2 = _drive(env, 11, 60)  # resets reuse the running simulation
    o3, _ = _drive(env, 12, 60)
    assert r1 == r2 and len(o1) == len(o2)
    for a, b in zip(o1, o2):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(o1[10]["vehicles"], o3[10]["vehicles"])


def _make_small() -> gym.Env:
    return gym.make("edsac/SumoHighway-v0", config=SMALL)


def test_vector_envs_with_two_subprocesses() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = gym.vector.AsyncVectorEnv([_make_small, _make_small])
    try:
        obs, _ = venv.reset(seed=[0, 1])
        assert not np.array_equal(obs["ego"][0], obs["ego"][1])
        for _ in range(5):
            obs, _, _, _, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert obs["vehicles"].shape == (2, 20, 6)
        driver = SumoDriver(venv)  # attaches to both workers (next reset)
        obs, _ = venv.reset(seed=[2, 3])
        for _ in range(5):
            action, _ = driver.predict(obs)
            obs, _, _, _, info = venv.step(action)
        assert action.shape == (2, 2) and list(info["failure"]) == [None, None]
        assert venv.get_attr("config")[0]["sumo"]["ego_driver"] == "sumo"
    finally:
        venv.close()
    sb3 = SubprocVecEnv([_make_small, _make_small])
    try:
        sb3.seed(0)
        obs = sb3.reset()
        for _ in range(5):
            obs, _, _, _ = sb3.step(np.zeros((2, 2), dtype=np.float32))
        assert isinstance(obs, dict) and obs["ego"].shape == (2, 20)
    finally:
        sb3.close()
    assert mp.active_children() == []  # no worker (and so no SUMO) left behind


def test_recovery_after_a_forced_simulator_error(make) -> None:
    env = make()
    env.reset(seed=4)
    env.step(np.zeros(2, dtype=np.float32))
    env.unwrapped.session.libsumo.close()  # kill SUMO under the env's feet
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["failure"] == "simulator_error" and truncated and not terminated and reward == 0.0
    assert env.observation_space.contains(obs)
    obs, info = env.reset(seed=4)  # restarts SUMO
    assert info["failure"] is None
    _, _, _, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["failure"] is None and not trunc


def test_sumo_driver_runs_100_s_without_failure(make) -> None:
    env = make(config={"max_episode_steps": 1000, "road": {"length": 8000.0}}, max_episode_steps=None)
    driver = SumoDriver(env)
    obs, info = env.reset(seed=0, options={"start_lane": 0})
    s0, lanes = info["s"], set()
    for _ in range(1000):
        action, _ = driver.predict(obs, deterministic=True)
        assert action.shape == (2,)
        obs, _, terminated, truncated, info = env.step(action)
        lanes.add(info["lane"])
        assert info["failure"] is None
        assert not terminated
        if truncated:
            break
    assert env.unwrapped.steps >= 990 or info["s"] > 8000.0 - 450.0 - 50.0  # ran the full 100 s (or the road's end)
    assert info["s"] - s0 > 1500.0  # it really drove (> 54 km/h on average)
    assert len(lanes) > 1  # and changed lanes (SL2015), never within 3 s (no lane_change_too_soon)
    np.testing.assert_array_equal(driver.predict({"ego": np.zeros((3, 20))})[0], np.zeros((3, 2)))


def test_missing_binary_error(make) -> None:
    make()  # a second instance runs on TraCI (tests/test_sumo_traci.py); a missing SUMO is a clear error either way
    with pytest.raises(SumoNotFoundError, match="sumo_home"):
        gym.make("edsac/SumoHighway-v0", config={"sumo": {"sumo_home": "/nonexistent/sumo"}})


def test_render_rgb_array(make) -> None:
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    frame = env.render()
    cfg = env.unwrapped.config
    assert frame.shape == (cfg["screen_height"], cfg["screen_width"], 3) and frame.std() > 0


def test_highway_env_road_methods_refuse_with_the_sumo_env_name(make) -> None:
    env = make().unwrapped
    env.reset(seed=0)
    with pytest.raises(NotImplementedError, match=r"SumoHighwayEnv\.simplify: .*no highway-env road"):
        env.simplify()
    with pytest.raises(NotImplementedError, match=r"SumoHighwayEnv\.randomize_behavior: .*sumo section"):
        env.randomize_behavior()
    env.step(np.zeros(2, dtype=np.float32))  # still running
