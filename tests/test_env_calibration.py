"""The task's calibration: traffic speed like the paper's observed traffic, SUMO-like preferred speeds, safe starts."""

from __future__ import annotations

import math

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.core.road import Road
from edsac_envs.drivers import IDMMobilDriver
from edsac_envs.traffic.idm_mobil import IDMMobilTraffic, default_traffic_config
from edsac_envs.traffic.population import TRUCK, TYPE_MAX_SPEED, Population

# The documented band of a short run's observed-traffic speed (km/h); the 100 s protocol's mean is 100 +- 5 km/h
# (BENCHMARKS.md, benchmarks/task_reference.py). The uncalibrated traffic ran at 74-79 km/h.
SHORT_RUN_BAND_KMH = (90.0, 110.0)


def _observed_traffic_speed(env_id: str, seed: int, steps: int = 300) -> tuple[float, dict[int, float]]:
    """Mean speed (km/h) of the vehicles the ego observes, and per-lane means of all simulated vehicles, with the
    reference driver from the rightmost lane."""
    env = gym.make(env_id, config={"road": {"length": 8000.0}})
    try:
        obs, _ = env.reset(seed=seed, options={"start_lane": 0})
        u = env.unwrapped
        driver = IDMMobilDriver(env)
        seen, lanes = [], {k: [] for k in range(4)}
        for _ in range(steps):
            action, _ = driver.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            assert info["failure"] is None
            task = u.task
            if task.observed.size:
                seen.append(float(task.traffic.speed[task.observed].mean()))
            lane = np.asarray(u.edsac_road.lane_index(task.traffic_d)).reshape(-1)
            for k in lanes:
                if np.any(lane == k):
                    lanes[k].append(float(task.traffic.speed[lane == k].mean()))
            if terminated or truncated:
                break
        return 3.6 * float(np.mean(seen)), {k: 3.6 * float(np.mean(v)) for k, v in lanes.items() if v}
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ["edsac/Highway-v0", "edsac/SumoHighway-v0"])
def test_calibrated_traffic_speed_lies_in_the_documented_band(env_id: str) -> None:
    speed, lanes = _observed_traffic_speed(env_id, seed=7)
    assert SHORT_RUN_BAND_KMH[0] <= speed <= SHORT_RUN_BAND_KMH[1], speed
    road = Road.generate(np.random.default_rng(0), length=8000.0)
    for k, v in lanes.items():  # per-lane means inside each lane's range (2 km/h slack for lane changers)
        assert 3.6 * road.speed_lower[k] - 2.0 <= v <= 3.6 * road.speed_upper[k] + 2.0, (k, v)


def test_preferred_speeds_follow_sumos_speed_factor() -> None:
    """Lane upper limit x N(1, 0.1), clipped to the lane's range and the type cap (not uniform in the range)."""
    cfg = default_traffic_config()
    pop = Population(cfg)
    rng = np.random.default_rng(0)
    lower, upper = np.array([60.0, 80.0, 90.0, 100.0]) / 3.6, np.array([100.0, 100.0, 120.0, 120.0]) / 3.6
    n = 20000
    lane = np.full(n, 2)
    kind = np.zeros(n, dtype=np.int64)
    _, _, v = pop.draw(rng, kind, lane, lower, upper)
    assert np.all((v >= lower[2] - 1e-9) & (v <= upper[2] + 1e-9))
    # P(f >= 1) = 1/2 lands exactly on the upper limit; the rest follows 120 km/h x N(1, 0.1).
    assert np.mean(np.isclose(v, upper[2])) == pytest.approx(0.5, abs=0.02)
    below = v[~np.isclose(v, upper[2]) & (v > lower[2] + 1e-6)] / upper[2]
    assert np.median(below) == pytest.approx(1.0 - 0.1 * 0.6745, abs=0.01)  # median of the lower half of N(1, 0.1)
    _, _, v_truck = pop.draw(rng, np.full(100, TRUCK), np.zeros(100, dtype=np.int64), lower, upper)
    assert v_truck.max() <= TYPE_MAX_SPEED[TRUCK] + 1e-9 and v_truck.max() == pytest.approx(90.0 / 3.6)


def test_vehicles_count_overrides_the_default_density() -> None:
    road = Road.generate(np.random.default_rng(0), length=8000.0)
    cfg = default_traffic_config()
    window_km = (cfg["window_behind"] + cfg["window_ahead"]) / 1000.0
    assert IDMMobilTraffic(cfg).vehicle_count(road) == round(cfg["vehicles_density"] * window_km * 4)
    assert IDMMobilTraffic({**cfg, "vehicles_count": 7}).vehicle_count(road) == 7
    with pytest.raises(ValueError, match="vehicles_density"):
        IDMMobilTraffic({**cfg, "vehicles_density": None}).vehicle_count(road)


def _idm_gap(v: float, dv: float, idm: dict) -> float:
    """IDM's desired bumper gap (m) at speed v (m/s) closing at dv = v - v_leader (m/s), braking term only if closing."""
    brake = 2.0 * math.sqrt(idm["acc_max"] * idm["decel_comfort"])
    return idm["jam_distance"] + v * idm["time_gap"] + v * max(dv, 0.0) / brake


@pytest.mark.parametrize("env_id,resets", [("edsac/Highway-v0", 150), ("edsac/SumoHighway-v0", 25)])
def test_every_start_respects_the_safe_gap_rule(env_id: str, resets: int) -> None:
    """Reset only: the ego's leader and follower in its lane are at least IDM's desired gap away (the fit's traffic:
    the numpy backend itself; on SUMO the placer whose vehicles SUMO inserts, at speeds SUMO deems safe)."""
    env = gym.make(env_id, config={"road": {"length": 8000.0}})
    idm = default_traffic_config()["idm"]
    try:
        u = env.unwrapped
        for seed in range(resets):
            env.reset(seed=seed)
            task = u.task
            tr = getattr(u.backend, "placer", u.backend)
            assert (task.s, task.ego.u) == pytest.approx(tr.ego_start)  # the env placed the ego where it was fitted
            occ = tr._lane_occupants(task.lane)
            v = task.ego.u
            s_o, v_o = tr.s[occ], tr.speed[occ]
            half = 0.5 * (tr.length[occ] + task.ego.params.length)
            ahead, behind = s_o > task.s, s_o <= task.s
            if ahead.any():
                i = np.argmin(np.where(ahead, s_o, np.inf))
                gap = s_o[i] - task.s - half[i]
                assert gap >= _idm_gap(v, v - v_o[i], idm) - 1e-6, (seed, gap, v, v_o[i])
            if behind.any():
                i = np.argmax(np.where(behind, s_o, -np.inf))
                gap = task.s - s_o[i] - half[i]
                assert gap >= _idm_gap(v_o[i], v_o[i] - v, idm) - 1e-6, (seed, gap, v, v_o[i])
            assert v <= u.edsac_road.speed_range(task.lane)[1] + 1e-9
    finally:
        env.close()


def test_warm_up_settles_the_traffic_before_the_episode() -> None:
    """With the warm-up, the first seconds already run near the settled speed; without it the grid start brakes."""
    speeds = {}
    for warm in (0.0, 20.0):
        env = gym.make("edsac/Highway-v0", config={"road": {"length": 8000.0}, "traffic": {"warmup_time": warm}})
        u = env.unwrapped
        first = []
        for seed in range(4):
            env.reset(seed=seed)
            first.append(float(u.backend.speed.mean()))
        speeds[warm] = 3.6 * float(np.mean(first))
        env.close()
    assert speeds[20.0] > speeds[0.0] - 1.0  # the slot-grid start is capped by (gap - s0)/T and only speeds up later
    assert speeds[20.0] >= SHORT_RUN_BAND_KMH[0]


@pytest.mark.parametrize("key,value", [("vehicles_count", "many"), ("vehicles_count", 2.5), ("vehicles_density", "dense")])
def test_ill_typed_traffic_amounts_name_the_key(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"traffic.{key}"):
        gym.make("edsac/Highway-v0", config={"traffic": {key: value}})


@pytest.mark.parametrize("seed", [5570, 5470, 5489, 5726])
def test_reference_driver_survives_the_start_resets_that_failed(seed: int) -> None:
    """Start-safety resets that failed: 5570, a vehicle entered the target lane beside the ego mid-change and the driver
    kept going (collision at 6.1 s); 5470, 5489, 5726, an abort too close to the lane line let the ego's lateral
    momentum carry it across and back within 3 s (lane_change_too_soon). The driver now aborts only while it can stop
    short of the line."""
    env = gym.make("edsac/Highway-v0", config={"max_episode_steps": 100})
    try:
        obs, _ = env.reset(seed=seed)
        driver = IDMMobilDriver(env)
        for _ in range(100):
            action, _ = driver.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            assert info["failure"] is None
            if terminated or truncated:
                break
    finally:
        env.close()
