"""``benchmarks/protocol_table.py``: the failure and recovery counts of the budget tables come from the protocol's CSVs.

The rows are written by the protocol's own CSV writer (NaN becomes an empty cell, as in real result folders).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from helpers import benchmark_script

from sb3_edsac.harness.evaluation.report import write_csv


def _script() -> Any:
    return benchmark_script("protocol_table")


def _episode(policy: str, failure: str, ego: float, traffic: float, headway: float, ret: float = 0.0) -> dict[str, Any]:
    return {
        "policy": policy,
        "failure": failure,
        "return": ret,
        "ego_speed_kmh": ego,
        "traffic_speed_kmh": traffic,
        "lane_changes": 1,
        "headway_median_s": headway,
        "close_following_pct": 10.0,
    }


def _disturbance(policy: str, return_time: float, failure: str, peak: float) -> dict[str, Any]:
    return {"policy": policy, "return_time_s": return_time, "failure": failure, "reached": True, "peak_deviation_m": peak}


def test_counts_failures_and_recoveries_of_the_named_policy(tmp_path: Path) -> None:
    pt = _script()
    episodes = [
        _episode("a", "none", 100.0, 96.0, 1.0, 40_000.0),
        _episode("a", "collision", 90.0, 96.0, math.nan, -6_000.0),  # no leader: left out of the headway mean
        _episode("a", "collision", 95.0, 96.0, 2.0, 2_000.0),
        _episode("a", "off_road", 99.0, 96.0, 3.0, 4_000.0),
        _episode("b", "collision", 80.0, 96.0, 1.0, -9_000.0),
    ]
    write_csv(tmp_path / pt.EPISODES_CSV, episodes)
    disturbances = [
        _disturbance("a", 2.0, "none", 0.4),
        _disturbance("a", math.nan, "none", 0.6),  # never back: not recovered
        _disturbance("a", 1.0, "off_road", 1.0),  # back, then failed: not recovered
        _disturbance("b", 1.0, "none", 0.2),
    ]
    write_csv(tmp_path / pt.DISTURBANCES_CSV, disturbances)

    text = pt.table([("A", tmp_path, "a")], [("A", tmp_path, "a")])
    header, _, row = text.splitlines()
    cells = dict(zip(header.strip("|").split(" | "), row.strip("|").split(" | "), strict=True))
    cells = {k.strip(): v.strip() for k, v in cells.items()}
    assert cells["policy"] == "A"
    assert cells["episodes"] == "4"
    assert cells["failures"] == "3 (2 collision, 1 off_road)"
    assert cells["speed (km/h)"] == "96.0"
    assert cells["ego - traffic (km/h)"] == "+0.0"
    assert cells["headway median (s)"] == "2.00"
    assert cells["return"] == "10,000"  # failed episodes count (a survivors-only mean would read 40,000)
    assert cells["recovered"] == "1 of 3"
    assert cells["peak deviation (m)"] == "0.67"


def test_sign_of_the_speed_difference_and_missing_disturbances(tmp_path: Path) -> None:
    pt = _script()
    write_csv(tmp_path / pt.EPISODES_CSV, [_episode("slow", "none", 90.0, 96.0, 1.5)])
    text = pt.table([("slow", tmp_path, None)], [])
    assert "| slow | 1 | 90.0 | -6.0 | 1.00 | 1.50 | 10 | 0 | 0 |" in text


def test_a_folder_of_several_policies_needs_a_name(tmp_path: Path) -> None:
    pt = _script()
    write_csv(tmp_path / pt.EPISODES_CSV, [_episode("a", "none", 1, 1, 1), _episode("b", "none", 1, 1, 1)])
    with pytest.raises(ValueError, match=r"holds policies \['a', 'b'\]"):
        pt.table([("x", tmp_path, None)], [])
    with pytest.raises(ValueError, match="no policy 'c'"):
        pt.table([("x", tmp_path, "c")], [])
    with pytest.raises(ValueError, match="expected LABEL=FOLDER"):
        pt._labelled(["no_label_here"], "--protocol")


def test_near_miss_share_comes_from_the_change_times_per_episode(tmp_path: Path) -> None:
    """Intervals restart in every episode (the first counts from t = 0) and rows need not be in time order: episode 0
    changes at 2.0 (failing, below the rule), 9.0 and 12.5 s (a near miss: 3.5 s), episode 1 at 3.2 s (a near miss
    from the start); 2 of 4 changes are 3-4 s after the last. A policy with no lane changes gets '-'."""
    pt = _script()
    write_csv(tmp_path / pt.EPISODES_CSV, [_episode("a", "none", 100.0, 96.0, 1.0), _episode("b", "none", 90.0, 96.0, 1.0)])
    rows = [("a", 0, 12.5), ("a", 1, 3.2), ("a", 0, 2.0), ("a", 0, 9.0)]
    write_csv(
        tmp_path / pt.LANE_CHANGES_CSV,
        [{"policy": p, "episode": e, "t": t, "from_lane": 0, "to_lane": 1} for p, e, t in rows],
    )
    a = pt.table([("a", tmp_path, "a")], [])
    b = pt.table([("b", tmp_path, "b")], [])
    assert pt.NEAR_MISS_COLUMN in a
    assert a.strip().splitlines()[-1].endswith("| 50 |")
    assert b.strip().splitlines()[-1].endswith("| - |")


def test_interval_table_sorts_changes_within_4_s_into_first_sweep_and_turning_back(tmp_path: Path) -> None:
    """Episode 0 changes 0->1 at 2.0 s (the first, below the rule), 1->2 at 5.5 s (3.5 s later, the same way: a sweep),
    2->1 at 9.0 s (3.5 s, back), 1->0 at 20.0 s (11 s); episode 1 0->1 at 3.5 s (the first, a near miss)."""
    pt = _script()
    rows = [(0, 9.0, 2, 1), (1, 3.5, 0, 1), (0, 2.0, 0, 1), (0, 20.0, 1, 0), (0, 5.5, 1, 2)]
    write_csv(
        tmp_path / pt.LANE_CHANGES_CSV,
        [{"policy": "a", "episode": e, "t": t, "from_lane": f, "to_lane": to} for e, t, f, to in rows],
    )
    cells = pt.interval_columns(pt._rows(tmp_path / pt.LANE_CHANGES_CSV))
    assert [cells[k] for k in ("lane changes", "< 3 s", "3-4 s", "4-6 s", ">= 6 s")] == ["5", "1", "3", "0", "1"]
    assert cells["within 4 s: first from the start"] == "2"
    assert cells["within 4 s: continuing a sweep"] == "1"
    assert cells["within 4 s: turning back"] == "1"
    text = pt.interval_table([("a", tmp_path, "a"), ("no folder", tmp_path / "missing", None)])
    assert text.strip().splitlines()[-1] == "| a | 5 | 1 | 3 | 0 | 1 | 2 | 1 | 1 |"


def test_off_road_table_counts_only_off_road_failures_without_a_lane_change_by_their_time(tmp_path: Path) -> None:
    """Off the road without a lane change at 2 s, 5 s (the band's edge: 5-20 s), 12 s and 40 s; off the road after a lane
    change (counted in "off road" only), a collision without one and a full episode (neither counted)."""
    pt = _script()
    rows = [
        (pt.OFF_ROAD, 0, 2.0),
        (pt.OFF_ROAD, 0, 5.0),
        (pt.OFF_ROAD, 0, 12.0),
        (pt.OFF_ROAD, 0, 40.0),
        (pt.OFF_ROAD, 2, 8.0),
        ("collision", 0, 3.0),
        ("none", 0, 100.0),
    ]
    write_csv(
        tmp_path / pt.EPISODES_CSV,
        [{"policy": "a", "failure": f, "lane_changes": n, "duration_s": t} for f, n, t in rows],
    )
    cells = pt.off_road_columns(pt._rows(tmp_path / pt.EPISODES_CSV))
    assert cells == {
        "off road": "5",
        "without a lane change": "4",
        "of those < 5 s": "1",
        "5-20 s": "2",
        ">= 20 s": "1",
        "median time (s)": "8.5",
    }
    text = pt.off_road_table([("a", tmp_path, None)])
    assert text.strip().splitlines()[-1] == "| a | 5 | 4 | 1 | 2 | 1 | 8.5 |"
