"""The SUMO traffic backend on real libsumo: session guard, binary discovery, network cache, ego coupling, placement,
faults.

Tiny scenes (a 4 km road, <= 40 vehicles, <= 300 steps). Every test closes its simulation (libsumo: one per process;
further sessions run on TraCI).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from edsac_envs.core.road import Road
from edsac_envs.core.traffic_interface import EgoPose
from edsac_envs.traffic.idm_mobil import IDMMobilTraffic
from edsac_envs.traffic.placement import Placement
from edsac_envs.traffic.population import TYPE_LENGTH, TYPE_WIDTH, VEHICLE_TYPES
from edsac_envs.traffic.sumo import SumoSimulationError, SumoTraffic
from edsac_envs.traffic.sumo_network import DEFAULT_VEHICLE_TYPES, NetworkSpec, build_network
from edsac_envs.traffic.sumo_session import SumoNotFoundError, SumoSession, find_sumo


@pytest.fixture(scope="module")
def road() -> Road:
    return Road([(800.0, 0.0), (1200.0, 1 / 1500.0), (800.0, 0.0), (1200.0, -1 / 2000.0)], sample_spacing=1.0)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("sumo_cache"))


@pytest.fixture(scope="module")
def network(road: Road, cache_dir: str):
    spec = NetworkSpec(road.reference_points(10.0), road.lane_width, tuple(road.speed_upper), tuple(road.speed_lower))
    return build_network(spec, find_sumo(), DEFAULT_VEHICLE_TYPES, cache_dir=cache_dir)


TRAFFIC = {"window_behind": 400.0, "window_ahead": 400.0}


def make_backend(network, n_vehicles: int = 30, **kw) -> SumoTraffic:
    """A backend with the default placer (slot grid and ego fit, no warm-up) unless ``placer`` is given."""
    return SumoTraffic(SumoSession(find_sumo()), network, {**TRAFFIC, "vehicles_count": n_vehicles}, **kw)


def pose(road: Road, s: float, d: float | np.ndarray, v: float) -> EgoPose:
    """The ego's pose at arc length ``s`` (m), offset ``d`` (m), speed ``v`` (m/s)."""
    x, y, h = road.to_world(s, float(d))
    return EgoPose(float(x), float(y), float(h), v, 4.8, 1.85, s, float(d))


def test_find_sumo_errors_name_the_key(tmp_path) -> None:
    with pytest.raises(SumoNotFoundError, match="sumo_home"):
        find_sumo(sumo_home=str(tmp_path / "nowhere"))
    with pytest.raises(SumoNotFoundError, match="sumo_binary"):
        find_sumo(sumo_binary=str(tmp_path / "no-sumo"))
    paths = find_sumo()
    assert os.path.isfile(paths.sumo_binary) and os.path.isfile(paths.netconvert)


def test_network_cache_and_lane_centres(road: Road, network, cache_dir: str) -> None:
    spec = NetworkSpec(road.reference_points(10.0), road.lane_width, tuple(road.speed_upper), tuple(road.speed_lower))
    again = build_network(spec, find_sumo(), DEFAULT_VEHICLE_TYPES, cache_dir=cache_dir)
    assert again.digest == network.digest and again.net_file == network.net_file
    assert sorted(os.listdir(cache_dir)) == [network.digest]  # no temporary build folders left behind
    other = NetworkSpec(spec.points, spec.lane_width, spec.lane_speed_max, spec.lane_speed_min, edge_length=300.0)
    assert build_network(other, find_sumo(), cache_dir=cache_dir).digest != network.digest
    # The SUMO lanes sit where the task core puts them (reference line = road centre line, spreadType="center").
    session = SumoSession(find_sumo())
    try:
        session.start(["-n", network.net_file, "--no-step-log", "true"])
        lane = session.libsumo.lane
        for j in range(road.n_lanes):
            shape = np.array(lane.getShape(f"e3_{j}"))
            _, d = road.to_frenet(shape[:, 0], shape[:, 1])
            np.testing.assert_allclose(d, road.lane_center(j), atol=0.02)
            assert lane.getMaxSpeed(f"e3_{j}") == pytest.approx(road.speed_upper[j], abs=1e-3)
        assert "truck" in lane.getDisallowed("e3_2") and "truck" not in lane.getDisallowed("e3_1")
        assert "custom2" in lane.getDisallowed("e3_3") and "custom2" not in lane.getDisallowed("e3_2")
    finally:
        session.close()


def test_second_session_in_one_process_runs_on_traci(network) -> None:
    first, second, third = SumoSession(find_sumo()), SumoSession(find_sumo()), SumoSession(find_sumo())
    args = ["-n", network.net_file, "--no-step-log", "true"]
    try:
        first.start(args)
        assert second.api == "traci" and second.libsumo is second.libsumo  # the handle the next start uses
        second.start(args)  # libsumo is taken: a sumo subprocess through TraCI
        assert first.owns_simulation() and not second.owns_simulation() and second.api == "traci"
        for _ in range(3):
            first.libsumo.simulationStep()
        second.libsumo.simulationStep()
        assert first.libsumo.simulation.getTime() == 3.0  # two simulations (1 s steps), not one
        assert second.libsumo.simulation.getTime() == 1.0
        with pytest.raises(second.libsumo.TraCIException):  # traci's exception classes under libsumo's names
            second.libsumo.vehicle.getSpeed("nobody")
        second.start([*args, "--seed", "3"])  # a reload, no new process
        assert second.running and second.libsumo.simulation.getTime() == 0.0
        first.close()
        assert third.api == "libsumo"  # free again: the next session takes it
        third.start(args)
        assert third.owns_simulation() and second.api == "traci"  # a running TraCI session keeps its route
        handle = second.libsumo
        proc = handle.process
        second.close()
        assert proc.returncode is not None and handle.process is None and not second.running
        with pytest.raises(handle.FatalTraCIError, match="not connected"):
            handle.simulationStep()
    finally:
        first.close()
        second.close()
        third.close()
    assert not SumoSession.active_in_process()


def test_ego_pose_is_exact_and_traffic_arrays(road: Road, network) -> None:
    be = make_backend(network)
    try:
        s, d, v = 1500.0, road.lane_center(1), 25.0
        traffic = be.reset(road, pose(road, s, d, v), np.random.default_rng(0))
        assert len(traffic) > 0
        veh = be.session.libsumo.vehicle
        for k in range(30):
            s += v * 0.1
            d = road.lane_center(1) + 1.5 * math.sin(k / 10)  # weave across the lane line
            p = pose(road, s, d, v)
            p.heading += 0.02
            traffic = be.step(p, 0.1)
            fx, fy = veh.getPosition("ego")
            assert fx == pytest.approx(p.x + 2.4 * math.cos(p.heading), abs=1e-6)
            assert fy == pytest.approx(p.y + 2.4 * math.sin(p.heading), abs=1e-6)
            assert veh.getAngle("ego") == pytest.approx((90 - math.degrees(p.heading)) % 360, abs=1e-6)
            assert veh.getSpeed("ego") == pytest.approx(v, abs=1e-6)  # setPreviousSpeed
        # traffic arrays: centres, headings along the road, type sizes, within the context radius
        ts, td = road.to_frenet(traffic.x, traffic.y)
        assert np.all(np.hypot(traffic.x - p.x, traffic.y - p.y) < be.context_radius + 20)
        assert np.all(np.abs(td) < road.half_width)
        lo, hi = TYPE_LENGTH[traffic.kind].T  # per-vehicle sizes drawn from the numpy backend's ranges
        assert np.all((traffic.length >= lo) & (traffic.length <= hi))
        sumo_len = np.array([veh.getLength(str(i)) for i in traffic.ids])
        np.testing.assert_allclose(traffic.length, sumo_len)
        assert np.all(np.abs(np.angle(np.exp(1j * (traffic.heading - road.heading_at(ts))))) < 0.3)
    finally:
        be.close()


def test_followers_brake_for_the_ego(road: Road, network) -> None:
    be = make_backend(network, n_vehicles=0)
    try:
        s, d, v = 1200.0, road.lane_center(2), 30.0
        be.reset(road, pose(road, s, d, v), np.random.default_rng(1))
        be.insert(np.array([s - 60.0]), np.array([2]), np.array([1]), np.array([4.7]), np.array([1.8]), np.array([33.0]))
        veh = be.session.libsumo.vehicle
        veh.setLaneChangeMode("0", 0)  # it must follow, not overtake
        speeds, gaps = [], []
        for _ in range(200):
            v = max(8.0, v - 0.3)  # the ego brakes at 3 m/s^2 down to 8 m/s
            s += v * 0.1
            traffic = be.step(pose(road, s, d, v), 0.1)
            if len(traffic):
                fs, _ = road.to_frenet(traffic.x, traffic.y)
                gaps.append(float(s - fs[0]))
                speeds.append(float(traffic.speed[0]))
        assert speeds and min(speeds) < 10.0  # it slowed down with the ego ...
        assert min(gaps) > 0.5 * (4.8 + 4.7)  # ... and never ran into it
    finally:
        be.close()


def test_same_seed_same_traffic(road: Road, network) -> None:
    be = make_backend(network, n_vehicles=40)
    try:
        runs = []
        for seed in (3, 3, 4):
            s, d, v = 2000.0, road.lane_center(1), 27.0
            be.reset(road, pose(road, s, d, v), np.random.default_rng(seed))
            for _ in range(60):
                s += v * 0.1
                traffic = be.step(pose(road, s, d, v), 0.1)
            order = np.argsort(traffic.ids)
            runs.append(np.stack([traffic.x[order], traffic.y[order], traffic.speed[order]]))
        assert runs[0].shape == runs[1].shape and np.array_equal(runs[0], runs[1])
        assert runs[0].shape != runs[2].shape or not np.array_equal(runs[0], runs[2])
    finally:
        be.close()


def test_recycling_keeps_the_window_populated(road: Road, network) -> None:
    be = make_backend(network, n_vehicles=30)
    try:
        s, d, v = 500.0, road.lane_center(3), 33.0
        be.reset(road, pose(road, s, d, v), np.random.default_rng(5))
        assert be.ego_start is not None
        s = be.ego_start[0]  # the placer fitted the ego into a gap of its lane, near the requested s
        veh = be.session.libsumo.vehicle
        n0 = veh.getIDCount()
        for _ in range(300):  # 1 km: more than the 400 m behind-window
            s += v * 0.1
            be.step(pose(road, s, d, v), 0.1)
        xy = np.array([veh.getPosition(i) for i in veh.getIDList() if i != "ego"])
        vs, _ = road.to_frenet(xy[:, 0], xy[:, 1])
        assert veh.getIDCount() >= n0 - 3
        assert np.all(vs > s - be.window_behind - 60.0)  # nothing lingers far behind (checked every second)
        assert be._next_id > n0  # some were re-inserted with new ids
    finally:
        be.close()


def test_forced_simulator_error_then_recovery(road: Road, network) -> None:
    be = make_backend(network)
    try:
        s, d, v = 1000.0, road.lane_center(1), 25.0
        be.reset(road, pose(road, s, d, v), np.random.default_rng(2))
        be.session.libsumo.close()  # SUMO dies under the backend's feet
        with pytest.raises(SumoSimulationError):
            be.step(pose(road, s + 2.5, d, v), 0.1)
        with pytest.raises(SumoSimulationError, match="failed state"):
            be.step(pose(road, s + 5.0, d, v), 0.1)
        traffic = be.reset(road, pose(road, s, d, v), np.random.default_rng(2))  # restarts SUMO
        assert len(traffic) > 0
        be.session.libsumo.vehicle.remove("ego")  # the ego vanishes: reported, not a crash
        with pytest.raises(SumoSimulationError, match="ego"):
            be.step(pose(road, s + 2.5, d, v), 0.1)
        be.reset(road, pose(road, s, d, v), np.random.default_rng(2))
        be.step(pose(road, s + 2.5, d, v), 0.1)
    finally:
        be.close()


def test_a_given_placement_is_inserted_as_is(road: Road, network) -> None:
    be = make_backend(network, n_vehicles=0)
    try:
        s, lane = np.array([1530.0, 1560.0, 1480.0]), np.array([1, 2, 0])
        kind = np.array([0, 1, VEHICLE_TYPES.index("truck")])
        length, width = TYPE_LENGTH[kind].mean(axis=1), TYPE_WIDTH[kind].mean(axis=1)
        placement = Placement(s, lane, kind, length, width, np.full(3, 25.0), ego_start=(1500.0, 24.0))
        traffic = be.reset(road, pose(road, 1400.0, road.lane_center(1), 30.0), np.random.default_rng(0), placement)
        assert be.ego_start == (1500.0, 24.0) and be.n_vehicles == 3
        assert traffic.s is not None and traffic.d is not None  # the backend projects to Frenet itself
        got, want = np.argsort(traffic.s), np.argsort(s)  # inserted front-most first: ids in that order
        np.testing.assert_allclose(traffic.s[got], s[want], atol=0.3)  # lane positions on the curved SUMO lanes
        np.testing.assert_allclose(traffic.d[got], road.lane_center(lane[want]), atol=0.05)
        np.testing.assert_allclose(traffic.length[got], length[want])
        np.testing.assert_array_equal(traffic.kind[got], kind[want])
        fx, _ = be.session.libsumo.vehicle.getPosition("ego")
        x, _, h = road.to_world(1500.0, road.lane_center(1))
        assert fx == pytest.approx(float(x) + 2.4 * math.cos(float(h)), abs=1e-3)  # the ego at its placed start
    finally:
        be.close()


def test_the_numpy_backend_as_placer_gives_its_warmed_up_start(road: Road, network) -> None:
    """What the env does: the SUMO backend inserts the numpy backend's start (slot grid, warm-up, ego fit)."""
    traffic = {**TRAFFIC, "vehicles_count": 25}
    placer = IDMMobilTraffic(traffic)
    be = make_backend(network, n_vehicles=25, placer=placer)
    try:
        ego = pose(road, 1500.0, road.lane_center(1), 27.0)
        be.reset(road, ego, np.random.default_rng(3))
        reference = IDMMobilTraffic(traffic).place(road, ego, np.random.default_rng(3))
        assert be.ego_start == reference.ego_start and be.n_vehicles == reference.n
        assert be.placer is placer and placer.placement().s.tolist() == reference.s.tolist()
    finally:
        be.close()


def test_sumo_vehicle_types_follow_the_shared_type_table() -> None:
    """SUMO's vTypes are the shared types in order, with default sizes inside the type's ranges (each vehicle gets
    its own drawn size at insertion; the vType sizes are only SUMO's defaults)."""
    assert tuple(t.id for t in DEFAULT_VEHICLE_TYPES) == VEHICLE_TYPES
    for k, t in enumerate(DEFAULT_VEHICLE_TYPES):
        assert TYPE_LENGTH[k, 0] <= t.length <= TYPE_LENGTH[k, 1] and TYPE_WIDTH[k, 0] <= t.width <= TYPE_WIDTH[k, 1]
