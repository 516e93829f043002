"""``benchmarks/lane_keeping.py``: the rightmost lane's offset statistics, from protocol traces.

Hand-built traces pin the lane filter, the sign (+ left, - toward the right edge) and the failure count; one real
protocol episode of the IDM + MOBIL driver checks that the traces it reads are the ego's offsets from its lane centre.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from edsac_envs.core import OFF_ROAD
from helpers import benchmark_script

from sb3_edsac.harness.evaluation.metrics import EpisodeTrace


def _script() -> Any:
    return benchmark_script("lane_keeping")


def test_lane0_stats_read_only_the_rightmost_lane_with_negative_offsets_toward_the_edge():
    """Lane-0 offsets -0.6, -0.2, 0, +1.5 (a change to lane 1 under way), -0.8, -0.9; the lane-1 step is left out."""
    lane_keeping = _script()
    kept = EpisodeTrace.from_arrays(lane=np.array([0, 0, 0, 0, 1]), d_center=np.array([-0.6, -0.2, 0.0, 1.5, 0.1]))
    off = EpisodeTrace.from_arrays(lane=np.array([0, 0]), d_center=np.array([-0.8, -0.9]), failure=OFF_ROAD)
    stats = lane_keeping.lane0_stats([kept, off])
    assert stats["episodes"] == 2 and stats["off_road"] == 1
    assert stats["lane0_pct"] == pytest.approx(100 * 6 / 7)
    assert stats["offset_median_m"] == pytest.approx(-0.4)  # (-0.6 - 0.2) / 2
    assert stats["offset_p5_m"] == pytest.approx(-0.875)  # between -0.9 and -0.8, a quarter of the way
    assert stats["right_pct"] == pytest.approx(50.0)  # -0.6, -0.8, -0.9 are beyond 0.5 m right
    never = lane_keeping.lane0_stats([EpisodeTrace.from_arrays(lane=np.array([2, 2]), d_center=np.array([0.0, 0.1]))])
    assert math.isnan(never["offset_median_m"]) and never["off_road"] == 0


def test_the_rule_driver_keeps_the_rightmost_lane_centre_in_a_real_protocol_episode():
    """The IDM + MOBIL driver holds its lane centre within centimetres (never toward the edge); reading the absolute
    lateral position ``d`` instead of ``d_center`` would put lane 0 at -5.6 m."""
    row = _script().measure("IDM + MOBIL", "idm", episodes=1)
    assert row["off_road"] == 0 and row["lane0_pct"] > 0
    assert abs(row["offset_median_m"]) < 0.2 and row["right_pct"] == 0.0
    header, _, line = _script().table([row]).splitlines()
    assert line.startswith("| IDM + MOBIL | 1 | 0 |") and line.count("|") == header.count("|")  # a cell per column
