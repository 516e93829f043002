"""The steering-disturbance wrapper on the real env (override and release at the exact steps) and its metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sb3_edsac.harness.evaluation import EpisodeTrace, SteeringDisturbance, disturbance_metrics
from sb3_edsac.harness.evaluation.protocol import (
    PAPER_TEST_SPEED_KMH,
    DisturbanceConfig,
    EvalConfig,
    EvaluationResult,
    make_env,
    run_disturbances,
)

DXI = 0.01  # rad per step, the "policy" action during the test


def test_wrapper_overrides_exactly_the_configured_steps_and_hands_back() -> None:
    # 20 km/h (the paper's real-vehicle test speed), no traffic: the episode cannot end during the 25 steps
    cfg = {"traffic": {"vehicles_count": 0}, "start_speed_kmh": 20.0}
    env = SteeringDisturbance(make_env("edsac/Highway-v0", 4.0, cfg), angle_deg=-50.0, start_s=1.0, duration_s=0.6)
    try:
        assert (env.start_step, env.end_step) == (10, 16)
        env.reset(seed=3, options={"start_lane": 1})
        task = env.unwrapped.task
        flags, applied, xi = [], [], []
        for _ in range(25):
            _, _, terminated, truncated, info = env.step(np.array([DXI, 0.0], dtype=np.float32))
            flags.append(info["disturbance"])
            applied.append(float(task.last_action[0]))
            xi.append(task.ego.xi)
            np.testing.assert_allclose(info["policy_action"], [DXI, 0.0])
            assert not (terminated or truncated)
    finally:
        env.close()
    flags_arr = np.array(flags)
    assert np.flatnonzero(flags_arr).tolist() == list(range(10, 16))
    applied_arr, xi_arr = np.array(applied), np.array(xi)
    # before and after: the policy's increment passes unchanged
    np.testing.assert_allclose(applied_arr[:10], DXI, atol=1e-7)
    np.testing.assert_allclose(applied_arr[16:], DXI, atol=1e-7)
    # during: the wheel is driven to -50 deg at the action bound (20 deg per step), then held there
    target = math.radians(-50.0)
    np.testing.assert_allclose(applied_arr[10:12], -math.pi / 9, atol=1e-7)
    np.testing.assert_allclose(xi_arr[13:16], target, atol=1e-9)
    # after the release the wheel moves with the policy again: +DXI per step from -50 deg
    np.testing.assert_allclose(np.diff(xi_arr[15:20]), DXI, atol=1e-7)


def test_speed_hold_replaces_the_acceleration_command_only() -> None:
    """The policy asks for full throttle on every step: with the hold the ego stays at 20 km/h (and steers as asked)."""
    cfg = {"traffic": {"vehicles_count": 0}, "start_speed_kmh": 20.0}
    ego_kmh = {}  # ego vehicle speed after 3 s of full throttle, per hold setting
    for hold in (None, 20.0):
        env = SteeringDisturbance(make_env("edsac/Highway-v0", 4.0, cfg), start_s=100.0, hold_speed_kmh=hold)
        try:
            env.reset(seed=0, options={"start_lane": 1})
            task = env.unwrapped.task
            for _ in range(30):
                _, _, terminated, truncated, info = env.step(np.array([0.0, 2.0], dtype=np.float32))
                assert not (terminated or truncated)
                np.testing.assert_allclose(info["policy_action"], [0.0, 2.0])
                assert task.last_action[0] == 0.0  # the steering passes unchanged
            ego_kmh[hold] = 3.6 * task.ego.u
        finally:
            env.close()
    assert ego_kmh[20.0] == pytest.approx(20.0, abs=0.5)  # vehicle speed, km/h
    assert ego_kmh[None] > 35.0  # 2 m/s^2 for 3 s without the hold: 20 + 21.6 km/h


def test_disturbance_env_config_applies_speed_test_road_and_empty_road_without_touching_the_base() -> None:
    base = {"traffic": {"vehicles_density": 12.0}, "start_lane": 2, "road": {"lanes_count": 3}}
    cfg = DisturbanceConfig(empty_road=True).env_config(base)
    test_road = {"lanes_count": 3, "speed_ranges_kmh": [[10.0, 30.0]] * 3}  # one range per lane, around 20 km/h
    assert cfg == {
        "traffic": {"vehicles_density": 12.0, "vehicles_count": 0},
        "start_lane": 2,
        "start_speed_kmh": 20.0,
        "road": test_road,
    }
    assert base == {"traffic": {"vehicles_density": 12.0}, "start_lane": 2, "road": {"lanes_count": 3}}
    assert DisturbanceConfig(hold_speed_kmh=None).env_config(None) == {}  # the policy's own speed: the highway's lanes
    assert DisturbanceConfig(test_road=False).env_config(None) == {"start_speed_kmh": 20.0}
    own = {"road": {"speed_ranges_kmh": [[0.0, 50.0]] * 4}}  # limits the user gave are kept
    assert DisturbanceConfig(hold_speed_kmh=8.0).env_config(own) == {**own, "start_speed_kmh": 8.0}
    assert DisturbanceConfig(hold_speed_kmh=8.0).env_config(None)["road"]["speed_ranges_kmh"] == [[0.0, 18.0]] * 4
    assert DisturbanceConfig().hold_speed_kmh == PAPER_TEST_SPEED_KMH == 20.0


def test_rule_driver_recovers_under_the_papers_test_conditions() -> None:
    """-50 / -35 deg held 1 s at 20 km/h (the paper's real-vehicle test): the IDM + MOBIL driver's lateral control
    brings the car back within 0.3 m of a lane centre, no failure; at its own highway speed it leaves the road."""
    cfg = EvalConfig(n_episodes=1, duration_s=20.0)
    paper = EvaluationResult(name="rule")
    run_disturbances("rule", paper, cfg, DisturbanceConfig(n_seeds=1))
    assert [r["angle_deg"] for r in paper.disturbances] == [-50.0, -35.0]
    for row in paper.disturbances:
        assert row["failure"] == "none" and math.isfinite(row["return_time_s"]) and 0.2 < row["peak_deviation_m"] < 1.5
    # the larger wheel angle deviates further
    assert paper.disturbances[0]["peak_deviation_m"] > paper.disturbances[1]["peak_deviation_m"]
    highway = EvaluationResult(name="rule")
    run_disturbances("rule", highway, cfg, DisturbanceConfig(angles_deg=(-50.0,), n_seeds=1, hold_speed_kmh=None))
    assert highway.disturbances[0]["failure"] == "off_road"


def test_wrapper_rejects_bad_settings() -> None:
    env = make_env("edsac/Highway-v0", 1.0)
    try:
        with pytest.raises(ValueError, match="duration_s"):
            SteeringDisturbance(env, duration_s=0.0)
        with pytest.raises(ValueError, match="angle_deg"):
            SteeringDisturbance(env, angle_deg=float("nan"))
        with pytest.raises(ValueError, match="hold_speed_kmh"):
            SteeringDisturbance(env, hold_speed_kmh=-20.0)
    finally:
        env.close()


def _trace(d: np.ndarray, failure: str | None = None) -> EpisodeTrace:
    centers = (-5.625, -1.875, 1.875, 5.625)
    lane = np.floor(d / 3.75 + 2).clip(0, 3).astype(int)
    d_center = d - np.asarray(centers)[lane]
    return EpisodeTrace.from_arrays(
        d=d, lane=lane, d_center=d_center, failure=failure, disturbance=(10, 20), lane_centers=centers
    )


def test_disturbance_metrics_known_answers() -> None:
    c1 = -1.875
    dev = np.zeros(60)
    dev[10:20] = -np.linspace(0.0, 1.2, 10)  # pushed 1.2 m to the right while held
    dev[20:30] = np.linspace(-1.0, -0.35, 10)  # back towards the centre after the release (index 20)
    dev[30:33] = -0.25  # within 0.3 m ...
    dev[33] = -0.4  # ... but leaves again: does not count as returned
    dev[34:] = -0.1  # settled from index 34 on
    m = disturbance_metrics(_trace(c1 + dev), tol=0.3, settle_s=1.0)
    assert m["reached"] and m["onset_lane"] == 1
    assert m["peak_deviation_m"] == pytest.approx(1.2)
    assert m["return_time_s"] == pytest.approx((34 - 20) * 0.1)
    assert m["returned_lane"] == 1 and not m["failed"]


def test_return_is_counted_after_the_peak_deviation() -> None:
    """Within 0.3 m at the release, then pushed 1 m away by the released wheel, then back: the return is the second
    settling, not the release (the ego had not been away yet)."""
    dev = np.zeros(80)
    dev[20:35] = -0.1  # still near the centre for 1.5 s after the release (index 20)
    dev[35:45] = -np.linspace(0.2, 1.0, 10)  # drifts away, peak 1.0 m at index 44
    dev[45:55] = -np.linspace(0.9, 0.35, 10)
    dev[55:] = -0.05  # back from index 55
    m = disturbance_metrics(_trace(-1.875 + dev), tol=0.3, settle_s=1.0)
    assert m["peak_deviation_m"] == pytest.approx(1.0)
    assert m["return_time_s"] == pytest.approx((55 - 20) * 0.1)  # trace steps of 0.1 s of simulated time


def test_disturbance_metrics_failure_and_not_reached() -> None:
    d = np.full(40, -1.875) - np.linspace(0, 6, 40)  # drifts off the road
    m = disturbance_metrics(_trace(d, failure="off_road"))
    assert m["failed"] and m["failure"] == "off_road" and math.isnan(m["return_time_s"])
    short = _trace(np.full(8, -1.875), failure="collision")  # ended before the onset (step 10)
    m = disturbance_metrics(short)
    assert not m["reached"] and math.isnan(m["peak_deviation_m"])
