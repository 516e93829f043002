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
