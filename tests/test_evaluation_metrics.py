"""Behaviour metrics on constructed traces and scenes with known answers, and the fixed-seed protocol on the real env."""

from __future__ import annotations

import math

import numpy as np
import pytest
from edsac_envs.core.road import Road
from edsac_envs.core.task import DrivingTask

from sb3_edsac.harness.evaluation import (
    EpisodeTrace,
    EvalConfig,
    episode_metrics,
    evaluate_policy_protocol,
    lane_change_events,
)
from sb3_edsac.harness.evaluation.metrics import (
    LANE_CHANGE_RULE_S,
    lane_change_interval_bands,
    lane_change_intervals,
    lane_change_steps,
    rms,
    step_quantities,
)
from sb3_edsac.harness.evaluation.report import summary_markdown


def test_speeds_are_step_means_in_kmh_and_ignore_missing_leaders() -> None:
    n = 11
    leader = np.full(n, np.nan)
    leader[:4] = 20.0  # 72 km/h on 4 steps, no leader afterwards
    tr = EpisodeTrace.from_arrays(
        speed=np.linspace(20.0, 30.0, n), leader_speed=leader, traffic_speed=np.full(n, 10.0), lane=np.zeros(n)
    )
    m = episode_metrics(tr)
    assert m["ego_speed_kmh"] == pytest.approx(25.0 * 3.6)
    assert m["leader_speed_kmh"] == pytest.approx(72.0)
    assert m["traffic_speed_kmh"] == pytest.approx(36.0)
    assert m["duration_s"] == pytest.approx(1.0)
    assert m["lane_changes"] == 0 and math.isnan(m["gap_before_m"])


def test_lane_change_counts_and_before_after_gaps() -> None:
    lane = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 1])
    gap = np.array([30, 25, 20, 50, 52, 54, 10, 80, 81, 5], dtype=float)
    lead_v = np.array([20, 20, 22, 30, 30, 30, 25, 33, 33, 15], dtype=float)
    tr = EpisodeTrace.from_arrays(lane=lane, leader_gap=gap, leader_speed=lead_v, speed=np.full(10, 25.0))
    assert lane_change_steps(lane).tolist() == [3, 7, 9]
    ev = lane_change_events(tr)
    assert [(e["from_lane"], e["to_lane"], e["step"]) for e in ev] == [(0, 1, 3), (1, 2, 7), (2, 1, 9)]
    assert [e["gap_before"] for e in ev] == [20.0, 10.0, 81.0]
    assert [e["gap_after"] for e in ev] == [50.0, 80.0, 5.0]
    assert ev[0]["leader_speed_before"] == pytest.approx(22 * 3.6)
    assert ev[0]["leader_speed_after"] == pytest.approx(30 * 3.6)
    m = episode_metrics(tr)
    assert m["lane_changes"] == 3
    assert m["gap_before_m"] == pytest.approx((20 + 10 + 81) / 3)
    assert m["gap_after_m"] == pytest.approx((50 + 80 + 5) / 3)
    # time in lane: steps 1..9 end in lanes 0,0,1,1,1,1,2,2,1 -> 0.2 s, 0.5 s, 0.2 s
    assert [m[f"time_lane{k}_s"] for k in range(4)] == pytest.approx([0.2, 0.5, 0.2, 0.0])


def test_lane_change_intervals_count_the_first_from_the_start_and_bands_include_their_lower_edge() -> None:
    """The first change's interval is its time (t_lanekeep starts at 0 s), the others the time since the last one;
    a band holds its lower edge (exactly 3 s passes the rule, so it is a near miss, not the failure band)."""
    assert lane_change_intervals(np.array([2.8, 6.0, 12.5])) == pytest.approx([2.8, 3.2, 6.5])
    assert lane_change_intervals(np.zeros(0)).size == 0
    assert lane_change_interval_bands(np.array([2.99, 3.0, 3.99, 4.0, 6.0, 20.0])).tolist() == [1, 2, 1, 2]
    assert lane_change_interval_bands(np.zeros(0)).tolist() == [0, 0, 0, 0]
    lane = np.array([0] * 29 + [1] * 31 + [2] * 5)  # changes at steps 29 and 60 (t = 2.9 s and 6.0 s)
    tr = EpisodeTrace.from_arrays(lane=lane)
    assert [e["interval_s"] for e in lane_change_events(tr)] == pytest.approx([2.9, 3.1])
    assert episode_metrics(tr)["lane_change_interval_min_s"] == pytest.approx(2.9)
    assert math.isnan(episode_metrics(EpisodeTrace.from_arrays(lane=np.zeros(5)))["lane_change_interval_min_s"])


class _SteerLeft:
    """Turns the steering wheel left for the first steps, then holds it: the ego leaves its lane within ~2 s."""

    def __init__(self) -> None:
        self.k = 0

    def predict(
        self, observation: object, state: object = None, episode_start: object = None, deterministic: bool = True
    ) -> tuple[np.ndarray, object]:
        self.k = 0 if episode_start is not None and np.any(episode_start) else self.k + 1
        return np.array([0.02 if self.k < 10 else 0.0, 0.0], dtype=np.float32), state


def test_a_lane_change_inside_the_rule_is_the_failure_and_its_interval_is_below_the_rule() -> None:
    """On the real env: the failing change is the episode's last step, and its interval (from the start) is the
    t_lanekeep the task tested against the 3 s rule, so the summary's band below the rule holds it."""
    cfg = EvalConfig(n_episodes=1, duration_s=5.0, start_lane=0, seed=3)
    result = evaluate_policy_protocol(_SteerLeft(), cfg, name="left")
    episode, changes = result.episodes[0], result.lane_changes
    assert episode["failure"] == "lane_change_too_soon"
    assert len(changes) == 1 and (changes[0]["from_lane"], changes[0]["to_lane"]) == (0, 1)
    assert changes[0]["interval_s"] == pytest.approx(episode["duration_s"]) and changes[0]["interval_s"] < LANE_CHANGE_RULE_S
    assert "| left | 1 | 1 | 0 | 0 | 0 |" in summary_markdown([result])


def test_lane_change_window_means_stop_at_neighbouring_changes() -> None:
    lane = np.array([0, 0, 0, 0, 1, 1, 2, 2, 2, 2])
    gap = np.array([1, 2, 3, 4, 10, 20, 100, 200, 300, 400], dtype=float)
    tr = EpisodeTrace.from_arrays(lane=lane, leader_gap=gap)
    ev = lane_change_events(tr, window_s=0.3)  # 3 steps each side, clipped at the other change
    assert ev[0]["gap_before"] == pytest.approx((2 + 3 + 4) / 3)
    assert ev[0]["gap_after"] == pytest.approx((10 + 20) / 2)
    assert ev[1]["gap_before"] == pytest.approx((10 + 20) / 2)
    assert ev[1]["gap_after"] == pytest.approx((100 + 200 + 300) / 3)


def test_leader_headway_is_the_bumper_gap_divided_by_the_ego_velocity() -> None:
    """A constructed trace (no simulation, no clock): headway = bumper gap (m) / ego velocity (m/s), a distance ratio
    of the recorded states, not / the leader's velocity; steps without a leader or with a standing ego are left out of
    the percentiles but count in the close-following share's denominator."""
    gap_m = np.array([5.0, 10.0, 20.0, 40.0, 60.0, np.nan, np.nan, 30.0, 3.0, 50.0])
    ego_velocity = np.array([25.0, 25.0, 20.0, 20.0, 30.0, 25.0, 25.0, 30.0, 0.0, 25.0])  # m/s; the 0 step is left out
    tr = EpisodeTrace.from_arrays(leader_gap=gap_m, speed=ego_velocity, leader_speed=np.full(10, 40.0), lane=np.zeros(10))
    m = episode_metrics(tr)
    gap_over_velocity = np.array([0.2, 0.4, 1.0, 2.0, 2.0, 1.0, 2.0])  # the seven steps with a leader and a moving ego
    assert m["headway_median_s"] == pytest.approx(1.0)
    assert m["headway_p10_s"] == pytest.approx(np.percentile(gap_over_velocity, 10))
    assert m["close_following_pct"] == pytest.approx(20.0)  # ratios 0.2 and 0.4: 2 of the 10 steps (1.0 is not below)
    no_leader = EpisodeTrace.from_arrays(leader_gap=np.full(4, np.nan), speed=np.full(4, 20.0), lane=np.zeros(4))
    none = episode_metrics(no_leader)
    assert math.isnan(none["headway_median_s"]) and none["close_following_pct"] == 0.0


def test_comfort_metrics() -> None:
    n = 21
    acc = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    xi = 0.01 * np.arange(n)  # rad, +0.01 per 0.1 s step = 0.1 rad/s
    tr = EpisodeTrace.from_arrays(
        acc_x=acc, acc_y=np.full(n, 0.5), yaw_rate=np.full(n, math.radians(2.0)), xi=xi, lane=np.zeros(n)
    )
    m = episode_metrics(tr)
    assert m["rms_acc_x"] == pytest.approx(1.0)
    assert m["rms_acc_y"] == pytest.approx(0.5)
    assert m["rms_yaw_rate_deg_s"] == pytest.approx(2.0)
    assert m["rms_jerk"] == pytest.approx(20.0)  # |diff| = 2 m/s^2 per 0.1 s
    assert m["rms_steering_rate_deg_s"] == pytest.approx(math.degrees(0.1))
    assert rms(np.array([np.nan, 3.0, -4.0])) == pytest.approx(math.sqrt(12.5))


def test_step_quantities_leader_and_follower_in_the_ego_lane() -> None:
    road = Road([(3000.0, 0.0)])
    task = DrivingTask(road)
    task.set_ego(500.0, float(road.lane_center(1)), 25.0)
    c1, c2 = float(road.lane_center(1)), float(road.lane_center(2))
    # lane 1: leader 30 m ahead (L 5), a farther one, follower 20 m behind (L 4); lane 2: a closer car (ignored)
    s = np.array([530.0, 560.0, 480.0, 510.0])
    d = np.array([c1, c1, c1, c2])
    task.set_traffic(task.make_traffic(s, d, speed=np.array([20.0, 30.0, 27.0, 40.0]), length=np.array([5.0, 5.0, 4.0, 4.0])))
    task.observe(None)
    q = step_quantities(task)
    assert q["leader_gap"] == pytest.approx(30.0 - (4.8 + 5.0) / 2)
    assert q["leader_speed"] == pytest.approx(20.0)
    assert q["follower_gap"] == pytest.approx(20.0 - (4.8 + 4.0) / 2)
    assert q["follower_speed"] == pytest.approx(27.0)
    assert q["lane"] == 1 and q["d_center"] == pytest.approx(0.0)
    obs = task.observed
    assert q["n_observed"] == obs.size and q["traffic_speed"] == pytest.approx(np.mean(task.traffic.speed[obs]))
    # out of range: no leader
    assert math.isnan(step_quantities(task, gap_range=10.0)["leader_gap"])


def test_protocol_gives_every_policy_the_same_start_and_traffic() -> None:
    cfg = EvalConfig(n_episodes=2, duration_s=1.0, start_lane=0, seed=7)
    a = evaluate_policy_protocol("zero", cfg)
    b = evaluate_policy_protocol("idm", cfg)
    for ta, tb in zip(a.traces, b.traces):
        for key in ("s", "d", "speed", "leader_gap", "follower_gap", "lane"):
            assert ta.data[key][0] == tb.data[key][0] or (np.isnan(ta.data[key][0]) and np.isnan(tb.data[key][0]))
        assert ta.data["lane"][0] == 0
    assert a.traces[0].data["s"][0] != a.traces[1].data["s"][0]  # seeds differ between episodes
    assert [len(t) for t in b.traces] == [11, 11]  # 1 s at 10 Hz + the reset state
    assert [e["episode"] for e in b.episodes] == [0, 1] and b.episodes[0]["seed"] == 7


def test_protocol_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="n_episodes"):
        EvalConfig(n_episodes=0)
    with pytest.raises(ValueError, match="duration_s"):
        EvalConfig(duration_s=0)
    with pytest.raises(ValueError, match="neither a model file"):
        evaluate_policy_protocol("no_such_policy", EvalConfig(n_episodes=1, duration_s=0.5))
