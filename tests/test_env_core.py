"""Task core: road geometry, ego model, sensors, reward terms and failures on constructed scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from edsac_envs.core import EGO_FEATURES, DrivingTask, Road, VehicleParams
from edsac_envs.core.geometry import boxes_overlap_one
from edsac_envs.core.vehicle import EgoVehicle

W = 3.75


def curvy_road() -> Road:
    """Straight, left arc R=1500, straight, right arc R=2000 (all lengths in m)."""
    return Road([(300.0, 0.0), (400.0, 1 / 1500), (200.0, 0.0), (500.0, -1 / 2000), (600.0, 0.0)])


def quiet_task(road: Road | None = None, **overrides) -> DrivingTask:
    """A task without sensor noise and with unnormalised observations (physical units in the assertions)."""
    cfg = {"normalize_observation": False, "sensors": {**DrivingTask(Road([(100, 0)])).config["sensors"], "noise": False}}
    cfg.update(overrides)
    return DrivingTask(road or Road([(3000.0, 0.0)]), cfg)


# ---------------------------------------------------------------- road
def test_lane_centres_follow_the_sumo_centre_line_convention():
    road = Road([(1000.0, 0.0)])
    np.testing.assert_allclose(road.lane_center(np.arange(4)), [-5.625, -1.875, 1.875, 5.625])
    assert road.lane_index(-5.0) == 0 and road.lane_index(5.0) == 3 and road.lane_index(0.1) == 2
    np.testing.assert_allclose(road.speed_upper * 3.6, [100, 100, 120, 120])
    np.testing.assert_allclose(road.speed_lower * 3.6, [60, 80, 90, 100])


def test_frenet_round_trip_on_curves():
    road = curvy_road()
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, road.length, 2000)
    d = rng.uniform(-12.0, 12.0, 2000)
    x, y, _ = road.to_world(s, d)
    s2, d2 = road.to_frenet(x, y)
    np.testing.assert_allclose(s2, s, atol=1e-6)
    np.testing.assert_allclose(d2, d, atol=1e-6)
    # On the left arc, the world position lies on a circle of radius 1500 - d about the arc's centre.
    s_arc = np.array([350.0, 500.0, 650.0])
    xc, yc, th = road.to_world(300.0, 0.0)
    cx, cy = xc - 1500 * np.sin(th), yc + 1500 * np.cos(th)
    for dd in (-5.625, 0.0, 5.625):
        px, py, _ = road.to_world(s_arc, dd)
        np.testing.assert_allclose(np.hypot(px - cx, py - cy), 1500.0 - dd, atol=1e-6)
    # Heading grows by kappa * arc length on the arc.
    np.testing.assert_allclose(road.heading_at(700.0) - road.heading_at(300.0), 400 / 1500, atol=1e-12)
    pts = road.reference_points(10.0)
    assert pts.shape == (int(road.length // 10) + 1, 2)
    np.testing.assert_allclose(np.hypot(*np.diff(pts, axis=0).T), 10.0, rtol=1e-4)


def test_generated_road_is_seeded_and_gentle():
    a = Road.generate(np.random.default_rng(3), length=20000.0)
    b = Road.generate(np.random.default_rng(3), length=20000.0)
    c = Road.generate(np.random.default_rng(4), length=20000.0)
    np.testing.assert_array_equal(a.x_samples, b.x_samples)
    assert not np.array_equal(a.y_samples, c.y_samples)
    curv = np.abs(np.array([k for _, k in a.curvature_profile]))
    assert np.all(curv <= 1 / 1500 + 1e-12) and np.any(curv > 0)
    assert abs(a.length - 20000.0) <= 2.0


def test_road_rejects_bad_profiles():
    with pytest.raises(ValueError, match="90 deg"):
        Road([(3000.0, 1 / 1500)])  # turns by 2 rad
    with pytest.raises(ValueError, match="speed_ranges_kmh"):
        Road([(100.0, 0.0)], n_lanes=3)


# ---------------------------------------------------------------- ego model
@pytest.mark.parametrize("u", [10.0, 20.0, 30.0])
def test_steady_state_cornering_matches_linear_bicycle_yaw_rate(u):
    params = VehicleParams()
    ego = EgoVehicle(params)
    ego.set_state(0.0, 0.0, 0.0, u)
    xi = 0.5  # steering wheel (rad) -> delta = 0.03125 rad
    ego.step(xi, 0.0, 0.1)
    for _ in range(400):
        ego.step(0.0, 0.0, 0.1)
    expected = params.linear_yaw_rate(u, xi / params.steering_ratio)
    assert ego.w == pytest.approx(expected, rel=1e-6)
    assert ego.u == pytest.approx(u)  # zero expected acceleration keeps the speed
    # The model is understeering: yaw rate below the kinematic u delta / L.
    assert ego.w < u * (xi / params.steering_ratio) / (params.lf + params.lr)


def test_acceleration_lag_steering_bound_and_no_reverse():
    p = VehicleParams(acc_time_constant=0.3)
    ego = EgoVehicle(p)
    ego.set_state(0.0, 0.0, 0.0, 10.0)
    ego.step(0.0, 2.0, 0.1)
    assert ego.acc_x == pytest.approx(2.0 * (1 - math.exp(-0.1 / 0.3)))
    assert ego.u == pytest.approx(10.0 + 0.1 * ego.acc_x)
    for _ in range(100):
        ego.step(math.pi / 9, 0.0, 0.1)
    assert ego.xi == pytest.approx(p.xi_max)
    ego.set_state(0.0, 0.0, 0.0, 0.2)
    for _ in range(20):
        ego.step(0.0, -4.0, 0.1)
    assert ego.u == 0.0 and ego.acc_x <= 0.0
    # The stable model stays finite at standstill with steering.
    ego.step(0.3, 0.0, 0.1)
    assert np.isfinite([ego.v, ego.w]).all()


def test_set_ego_on_curve_starts_in_steady_cornering():
    road = curvy_road()
    task = quiet_task(road)
    task.set_ego(500.0, -1.875, 30.0)
    w0 = task.ego.w
    assert w0 == pytest.approx(30.0 / (1500 + 1.875))  # lane 1 radius on a left arc
    for _ in range(20):
        task.step([0.0, 0.0], None, 0.1)
    assert abs(task.d + 1.875) < 0.1  # stays near its lane centre without corrections (Euler bias ~3 mm/step)
    assert task.ego.w == pytest.approx(w0, rel=0.02)
    task.set_ego(500.0, -1.875, 30.0, phi_rel=0.0, yaw_rate=0.0, xi=0.0)  # not cornering: leaves the lane centre
    for _ in range(20):
        task.step([0.0, 0.0], None, 0.1)
    assert abs(task.d + 1.875) > 0.5


# ---------------------------------------------------------------- sensors
def test_occlusion_hidden_behind_vs_beside():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    # Truck 20 m ahead in the ego lane hides the car 50 m ahead in the same lane; a car beside it is visible.
    traffic = task.make_traffic(
        s=[1020.0, 1050.0, 1050.0],
        d=[-1.875, -1.875, 1.875],
        speed=[30.0, 30.0, 30.0],
        length=[12.0, 4.5, 4.5],
        width=[2.5, 1.8, 1.8],
    )
    task.set_traffic(traffic)
    task.observe(None)
    assert set(task.observed.tolist()) == {0, 2}
    # Without occlusion all three are observed.
    task.sensors.config.occlusion = False
    task.observe(None)
    assert set(task.observed.tolist()) == {0, 1, 2}


def test_partially_visible_vehicle_is_observed():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    # Car behind a car, laterally shifted by 2.5 m: its angular interval (0.028..0.059 rad) sticks out of the
    # shadow (|bearing| <= 0.051 rad).
    task.set_traffic(task.make_traffic(s=[1020.0, 1060.0], d=[-1.875, 0.625], speed=[30.0, 30.0]))
    task.observe(None)
    assert set(task.observed.tolist()) == {0, 1}


def test_camera_fov_vs_lidar_range():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    # 90 m straight ahead: beyond lidar (80 m), inside camera (100 m, FOV 38 deg) -> observed.
    # 90 m ahead but 30 m to the side is impossible on the road; use a lateral offset via d and a wide road instead:
    # 85 m ahead, 40 m left (bearing 25 deg > 19 deg) -> outside the camera FOV and the lidar range -> not observed.
    # 70 m behind -> inside the lidar range -> observed. 105 m ahead -> beyond both -> not observed.
    task.set_traffic(task.make_traffic(s=[1090.0, 1085.0, 930.0, 1105.0], d=[-1.875, 38.125, -5.625, 1.875], speed=[30.0] * 4))
    task.observe(None)
    assert set(task.observed.tolist()) == {0, 2}
    task.sensors.config.camera_range = 0.0
    task.observe(None)
    assert set(task.observed.tolist()) == {2}


def test_keep_nearest_n_max_and_padding():
    task = quiet_task(max_observed_vehicles=3)
    task.set_ego(1000.0, -1.875, 30.0)
    task.sensors.config.occlusion = False
    s = np.array([1060.0, 1010.0, 990.0, 1040.0, 1030.0])
    task.set_traffic(task.make_traffic(s=s, d=[-5.625, 1.875, 5.625, 1.875, -5.625], speed=[30.0] * 5))
    obs = task.observe(None)
    assert obs["vehicles"].shape == (3, 6) and obs["mask"].tolist() == [1, 1, 1]
    np.testing.assert_allclose(obs["vehicles"][:, 0], [10.0, -10.0, 30.0])  # nearest three, nearest first
    task.set_traffic(task.make_traffic(s=[1010.0], d=[1.875], speed=[25.0], length=4.0, width=1.7, phi_rel=0.02))
    obs = task.observe(None)
    assert obs["mask"].tolist() == [1, 0, 0]
    np.testing.assert_allclose(obs["vehicles"][0], [10.0, 3.75, -5.0, 0.02, 4.0, 1.7], atol=1e-9)
    assert np.all(obs["vehicles"][1:] == 0)
    assert obs["ego"][14] == 1  # M


def test_noise_has_the_configured_std():
    task = DrivingTask(Road([(3000.0, 0.0)]), {"normalize_observation": False})
    task.set_ego(1000.0, -1.875, 30.0)
    task.set_traffic(task.make_traffic(s=[1030.0], d=[1.875], speed=[28.0]))
    rng = np.random.default_rng(0)
    rows = np.array([task.observe(rng)["vehicles"][0] for _ in range(4000)])
    truth = np.array([30.0, 3.75, -2.0, 0.0, 4.8, 1.8])
    np.testing.assert_allclose(rows.mean(axis=0), truth, atol=0.03)
    np.testing.assert_allclose(rows.std(axis=0), task.sensors.config.noise_std, rtol=0.06)


def test_ego_vector_order_and_values():
    road = curvy_road()
    task = quiet_task(road)
    task.set_ego(250.0, -1.875 + 0.3, 25.0, phi_rel=0.01, v_y=0.2, yaw_rate=0.05, xi=0.1, acc_x=0.5, acc_y=0.4, t_lanekeep=2.0)
    task.set_traffic(task.make_traffic(s=[260.0], d=[1.875], speed=[20.0]))
    ego = task.observe(None)["ego"]
    reach = 2.4 * math.sin(0.01) + 0.9 * math.cos(0.01)
    expected = [
        25.0,
        0.2,
        0.05,
        0.01,
        0.1,
        0.5,
        0.4,
        0.3,
        7.5 - (-1.575 + reach),
        -1.575 - reach + 7.5,
        1.0,
        100 / 3.6 - 25.0,
        25.0 - 80 / 3.6,
        2.0,
        1.0,
    ]
    np.testing.assert_allclose(ego[:15], expected, rtol=1e-5, atol=1e-6)
    # Road direction change ahead: the arc starts at s = 300 with kappa 1/1500.
    np.testing.assert_allclose(ego[15:], [0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-7)
    task.set_ego(300.0, -1.875, 25.0)
    ego = task.observe(None)["ego"]
    np.testing.assert_allclose(ego[15:], np.array([10, 20, 30, 40, 50]) / 1500, rtol=1e-6)


def test_normalised_observation_divides_by_the_documented_scales():
    from edsac_envs.core import EGO_SCALE, VEHICLE_SCALE

    raw, scaled = quiet_task(), quiet_task(normalize_observation=True)
    for t in (raw, scaled):
        t.set_ego(1000.0, -1.875, 30.0)
        t.set_traffic(t.make_traffic(s=[1030.0], d=[1.875], speed=[28.0]))
    a, b = raw.observe(None), scaled.observe(None)
    np.testing.assert_allclose(b["vehicles"][0], a["vehicles"][0] / VEHICLE_SCALE, rtol=1e-6)
    np.testing.assert_allclose(b["ego"], a["ego"] / EGO_SCALE, rtol=1e-6)
    # The decision-relevant features keep an order-one resolution: one lane of lateral offset is 1.0 (not 0.075).
    assert b["vehicles"][0][1] == pytest.approx(1.0)


def test_t_lanekeep_is_scaled_by_the_lane_keeping_rule_and_clipped_only_when_normalised():
    from edsac_envs.core.observation import T_LANEKEEP_CLIP, T_LANEKEEP_SCALE

    i = EGO_FEATURES.index("t_lanekeep")
    raw, scaled = quiet_task(), quiet_task(normalize_observation=True)
    for t_keep, want in ((T_LANEKEEP_SCALE, 1.0), (1.5, 0.5), (4.0 * T_LANEKEEP_CLIP, T_LANEKEEP_CLIP / T_LANEKEEP_SCALE)):
        for t in (raw, scaled):
            t.set_ego(1000.0, -1.875, 30.0, t_lanekeep=t_keep)
        assert raw.observe(None)["ego"][i] == pytest.approx(t_keep)  # physical view: unclipped seconds
        assert scaled.observe(None)["ego"][i] == pytest.approx(want)


# ---------------------------------------------------------------- reward terms (one at a time)
def _evaluate(task: DrivingTask, action=(0.0, 0.0)):
    return task.evaluate(None, action=np.asarray(action))


def test_reward_speed_term():
    task = quiet_task()
    task.set_ego(1000.0, 1.875, 30.0)
    res = _evaluate(task)
    assert res.terms["speed"] == pytest.approx(-0.6 * (120 / 3.6 - 30.0) ** 2)


def test_reward_smooth_term():
    task = quiet_task()
    task.set_ego(1000.0, 1.875, 30.0, phi_rel=0.02, v_y=0.1, yaw_rate=0.03, xi=0.2, acc_x=0.5, acc_y=0.3)
    task.ego.xi_exp = 0.25
    res = _evaluate(task, action=(0.05, 1.0))
    expected = (
        -(0.5**2) - 5 * (1.0 - 0.5) ** 2 - 80 * 0.25**2 - 300 * 0.05**2 - 500 * 0.02**2 - 30 * 0.1**2 - 500 * 0.03**2 - 0.3**2
    )
    assert res.terms["smooth"] == pytest.approx(expected)


def test_reward_rule_term_centre_edge_and_speed_limits():
    task = quiet_task()
    # Lane 0 (60-100 km/h), 0.5 m right of its centre, at 110 km/h (over the limit).
    task.set_ego(1000.0, -5.625 - 0.5, 110 / 3.6)
    res = _evaluate(task)
    d_right = (-6.125 - 0.9) + 7.5
    expected = -10 * 0.25 - 40 * (1 - math.tanh(4 * d_right)) - (110 / 3.6 - 100 / 3.6) ** 2
    assert res.terms["rule"] == pytest.approx(expected)
    # Lane 3 (100-120 km/h) centre at 90 km/h: under the limit only.
    task.set_ego(1000.0, 5.625, 90 / 3.6)
    res = _evaluate(task)
    expected = -40 * (1 - math.tanh(4 * (7.5 - 5.625 - 0.9))) - (100 / 3.6 - 90 / 3.6) ** 2
    assert res.terms["rule"] == pytest.approx(expected)


def test_reward_safe_term_ahead_behind_beside():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    assert _evaluate(task).terms["safe"] == 70.0
    # Close ahead in the same lane: gap 20 - (4 + 4.8)/2 = 15.6 m.
    task.set_traffic(task.make_traffic(s=[1020.0], d=[-1.875], speed=[25.0], length=4.0, width=1.8))
    assert _evaluate(task).terms["safe"] == pytest.approx(70 - 40 * (1 - math.tanh(15.6 / 30.0)))
    # Close behind: divided by the other's speed.
    task.set_traffic(task.make_traffic(s=[985.0], d=[-1.875], speed=[20.0], length=4.0, width=1.8))
    assert _evaluate(task).terms["safe"] == pytest.approx(70 - 25 * (1 - math.tanh(10.6 / 20.0)))
    # Beside (overlapping longitudinally), next lane: lateral gap 3.75 - 1.8 = 1.95 m.
    task.set_traffic(task.make_traffic(s=[1001.0], d=[1.875], speed=[30.0], length=4.0, width=1.8))
    assert _evaluate(task).terms["safe"] == pytest.approx(70 - 40 * (1 - math.tanh(1.5 * 1.95)))
    # Two lanes away and far ahead: no penalty.
    task.set_traffic(task.make_traffic(s=[1050.0], d=[5.625], speed=[30.0]))
    assert _evaluate(task).terms["safe"] == 70.0


def test_reward_total_is_the_sum_of_terms_without_failure():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    task.set_traffic(task.make_traffic(s=[1030.0], d=[-1.875], speed=[28.0]))
    res = _evaluate(task, action=(0.01, 0.5))
    assert res.failure is None
    assert res.reward == pytest.approx(sum(res.terms.values()))


# ---------------------------------------------------------------- failures
def test_failure_collision_with_rotated_boxes():
    task = quiet_task()
    task.set_ego(1000.0, -1.875, 30.0)
    # Overlapping box ahead (bumper overlap of 0.3 m).
    task.set_traffic(task.make_traffic(s=[1004.5], d=[-1.875], speed=[30.0], length=4.8))
    res = _evaluate(task)
    assert res.failure == "collision" and res.reward == -5000.0
    # Rotated neighbour: axis-aligned boxes would overlap, the rotated ones do not (SAT).
    assert (
        boxes_overlap_one(0, 0, 0, 4, 2, np.array([3.0]), np.array([2.2]), np.array([0.0]), np.array([4.0]), np.array([2.0]))[
            0
        ]
        is np.False_
    )
    assert boxes_overlap_one(
        0, 0, 0, 4, 2, np.array([3.0]), np.array([1.9]), np.array([0.0]), np.array([4.0]), np.array([2.0])
    )[0]
    # A 45 deg box whose corner pokes into the reference box vs one that misses it diagonally.
    h = np.array([math.pi / 4])
    assert boxes_overlap_one(0, 0, 0, 2, 2, np.array([2.3]), np.array([0.0]), h, np.array([2.0]), np.array([2.0]))[0]
    assert not boxes_overlap_one(0, 0, 0, 2, 2, np.array([2.0]), np.array([2.0]), h, np.array([2.0]), np.array([2.0]))[0]
    # Near miss beside: no collision.
    task.set_traffic(task.make_traffic(s=[1000.0], d=[0.0], speed=[30.0], width=1.8))
    assert _evaluate(task).failure is None


def test_failure_off_road_by_corner():
    task = quiet_task()
    # Centre 0.85 m inside the left edge, width 1.8: a corner is out.
    task.set_ego(1000.0, 7.5 - 0.85, 30.0)
    assert _evaluate(task).failure == "off_road"
    task.set_ego(1000.0, 7.5 - 0.95, 30.0)
    assert _evaluate(task).failure is None
    # Yawed by 0.1 rad: the front-left corner reaches 2.4 sin(0.1) + 0.9 cos(0.1) = 1.135 m left of the centre.
    task.set_ego(1000.0, 7.5 - 1.1, 30.0, phi_rel=0.1)
    assert _evaluate(task).failure == "off_road"


def test_failure_lane_change_too_soon_and_lanekeep_timer():
    task = quiet_task()
    task.set_ego(1000.0, -0.05, 30.0, phi_rel=0.03, t_lanekeep=1.0)  # 5 cm right of the lane 1/2 line, drifting left
    task.step([0.0, 0.0], None, 0.1)
    assert task.lane == 2 and task.t_lanekeep == 0.0
    res = _evaluate(task)
    assert res.failure == "lane_change_too_soon" and res.reward == -5000.0
    # Same crossing after 3 s in the lane is allowed.
    task.set_ego(1000.0, -0.05, 30.0, phi_rel=0.03, t_lanekeep=3.0)
    task.step([0.0, 0.0], None, 0.1)
    assert task.lane == 2 and _evaluate(task).failure is None
    task.step([0.0, 0.0], None, 0.1)
    assert task.t_lanekeep == pytest.approx(0.1)


def test_action_clipping_and_non_finite_actions():
    np.testing.assert_allclose(DrivingTask.clip_action([1.0, -10.0]), [math.pi / 9, -4.0])
    with pytest.raises(ValueError, match="finite"):
        DrivingTask.clip_action([np.nan, 0.0])
    with pytest.raises(ValueError, match="shape"):
        DrivingTask.clip_action([0.0, 0.0, 0.0])


def test_arc_projector_matches_road_to_frenet_across_curvature_changes():
    """The hinted closed-form projection equals the core's Frenet projection (curves, joins, far hints)."""
    from edsac_envs.core.frenet import ArcProjector
    from edsac_envs.core.road import Road

    road = Road([(400.0, 0.0), (300.0, 1 / 1500.0), (250.0, -1 / 2000.0), (500.0, 0.0), (300.0, 1 / 1600.0)])
    rng = np.random.default_rng(0)
    s_true = rng.uniform(20.0, road.length - 20.0, 400)
    d_true = rng.uniform(-7.5, 7.5, 400)
    x, y, _ = road.to_world(s_true, d_true)
    ref_s, ref_d = road.to_frenet(x, y)
    projector = ArcProjector(road)
    for offset in (0.0, 5.0, -30.0):  # exact hints, near hints, hints on another curvature run
        s, d = projector.project(x, y, np.clip(s_true + offset, 0.0, road.length))
        np.testing.assert_allclose(s, ref_s, atol=1e-7)
        np.testing.assert_allclose(d, ref_d, atol=1e-7)
    np.testing.assert_allclose(ref_s, s_true, atol=1e-6)
