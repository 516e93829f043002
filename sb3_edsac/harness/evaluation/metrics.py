"""Per-step driving quantities, episode traces and the behaviour metrics of the paper's Sec. IV-D (Figs. 5-9).

Everything is computed from the env's task core (``env.unwrapped.task``, a
:class:`~edsac_envs.core.task.DrivingTask`), i.e. the true (noise-free) scene, whatever the policy observed:

* the **leader** / **follower** is the nearest vehicle ahead / behind whose centre is in the ego's lane (the lane of
  the ego's centre, as the task's lane rule) within ``gap_range`` m; gaps are bumper to bumper along the road
  (``|D_long| - (L_ego + L_other) / 2``, m), NaN when there is none;
* the **observed traffic** is the set the sensors reported this step (``task.observed``);
* a **lane change** is a step at which the ego's lane index differs from the previous step's (the task's rule), and
  the quantities "before" / "after" it are those at the last step in the old lane / the first step in the new one
  (or means over ``window_s`` seconds on each side);
* a lane change's **interval** is the time since the previous change, the first one's since the episode start: with
  the task's default ``initial_lanekeep_time`` (0 s) the ego's t_lanekeep at the change, so an interval below the
  paper's 3 s rule (``min_lanekeep_time``) is the failure ``lane_change_too_soon`` and one just above it a near miss.

Units: distances m, speeds km/h in the metrics (m/s in the raw trace), angles deg in the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from edsac_envs.core.task import default_task_config
from edsac_envs.shield import INTERVENTION_KINDS

__all__ = [
    "LANE_CHANGE_INTERVAL_EDGES_S",
    "LANE_CHANGE_RULE_S",
    "TRACE_FIELDS",
    "EpisodeTrace",
    "episode_metrics",
    "headway_metrics",
    "intervention_metrics",
    "lane_change_events",
    "lane_change_interval_bands",
    "lane_change_intervals",
    "lane_change_steps",
    "rms",
    "step_quantities",
    "traffic_snapshot",
]

TRACE_FIELDS: tuple[str, ...] = (
    "t",
    "s",
    "d",
    "lane",
    "speed",
    "v_y",
    "yaw_rate",
    "phi_rel",
    "xi",
    "dxi",
    "acc_x_exp",
    "acc_x",
    "acc_y",
    "d_center",
    "leader_gap",
    "leader_speed",
    "follower_gap",
    "follower_speed",
    "traffic_speed",
    "n_observed",
    "reward",
)
"""Per-step columns of a trace (SI units: s, m, m/s, rad, rad/s, m/s^2; ``lane`` index, ``reward`` per step)."""


def step_quantities(task: Any, gap_range: float = 200.0) -> dict[str, float]:
    """The per-step trace values of the task's current state (everything of :data:`TRACE_FIELDS` but t, dxi, reward).

    Vectorised over the traffic (one pass of numpy ops, no per-vehicle loop).

    :param task: the env's :class:`~edsac_envs.core.task.DrivingTask`
    :param gap_range: only vehicles within this distance along the road count as leader / follower (m)
    :return: dict of floats (m, m/s, rad, rad/s, m/s^2; NaN where there is no leader / follower / observed vehicle)
    """
    e, road = task.ego, task.road
    lane = int(task.lane)
    out = {
        "s": float(task.s),
        "d": float(task.d),
        "lane": float(lane),
        "speed": float(e.u),
        "v_y": float(e.v),
        "yaw_rate": float(e.w),
        "phi_rel": float(np.angle(np.exp(1j * (e.phi - task.road_heading)))),
        "xi": float(e.xi),
        "acc_x": float(e.acc_x),
        "acc_y": float(e.acc_y),
        "d_center": float(task.d - float(road.lane_center(lane))),
        "leader_gap": np.nan,
        "leader_speed": np.nan,
        "follower_gap": np.nan,
        "follower_speed": np.nan,
        "traffic_speed": np.nan,
        "n_observed": float(np.asarray(task.observed).size),
    }
    t = task.traffic
    if len(t):
        ds = task.traffic_s - task.s
        same = (np.asarray(road.lane_index(task.traffic_d)) == lane) & (np.abs(ds) <= gap_range)
        gap = np.abs(ds) - 0.5 * (t.length + e.params.length)
        ahead, behind = same & (ds > 0), same & (ds <= 0)
        if ahead.any():
            i = np.flatnonzero(ahead)[np.argmin(ds[ahead])]
            out["leader_gap"], out["leader_speed"] = float(gap[i]), float(t.speed[i])
        if behind.any():
            i = np.flatnonzero(behind)[np.argmax(ds[behind])]
            out["follower_gap"], out["follower_speed"] = float(gap[i]), float(t.speed[i])
        obs = np.asarray(task.observed, dtype=np.int64)
        if obs.size:
            out["traffic_speed"] = float(np.mean(t.speed[obs]))
    return out


def traffic_snapshot(task: Any, t: float) -> dict[str, Any]:
    """The scene at time ``t`` (s) in Frenet coordinates, for the trajectory figure (observed vehicles flagged).

    :param task: the env's task
    :param t: episode time (s)
    :return: dict with ``t``, ego ``s``/``d``/``length``/``width`` and traffic arrays ``s``, ``d``, ``length``, ``width``,
        ``observed`` (bool)
    """
    tr = task.traffic
    observed = np.zeros(len(tr), dtype=bool)
    observed[np.asarray(task.observed, dtype=np.int64)] = True
    return {
        "t": float(t),
        "ego_s": float(task.s),
        "ego_d": float(task.d),
        "ego_length": float(task.ego.params.length),
        "ego_width": float(task.ego.params.width),
        "s": np.asarray(task.traffic_s, float).copy(),
        "d": np.asarray(task.traffic_d, float).copy(),
        "length": np.asarray(tr.length, float).copy(),
        "width": np.asarray(tr.width, float).copy(),
        "observed": observed,
    }


@dataclass
class EpisodeTrace:
    """One evaluated episode.

    :param data: per-step arrays named by :data:`TRACE_FIELDS` (all the same length; step 0 = the reset state)
    :param dt: time per step (s)
    :param failure: failure type of the episode's end (``None`` if it ran to the end)
    :param policy: policy name
    :param seed: reset seed
    :param episode: episode index
    :param snapshots: scenes from :func:`traffic_snapshot`
    :param lane_centers: lane centre offsets (m) of the road, lane 0 first
    :param disturbance: the disturbance window ``(first_step, end_step)`` (action steps) if one was applied
    :param interventions: steps at which a wrapping policy corrected its inner policy's action, by kind (the safety
        shield's ``last_interventions``: ``steer``, ``acc``), or ``None`` for a policy that reports none
    """

    data: dict[str, np.ndarray]
    dt: float = 0.1
    failure: str | None = None
    policy: str = ""
    seed: int = 0
    episode: int = 0
    snapshots: list[dict[str, Any]] = field(default_factory=list)
    lane_centers: tuple[float, ...] = (-5.625, -1.875, 1.875, 5.625)
    disturbance: tuple[int, int] | None = None
    interventions: dict[str, int] | None = None

    def __len__(self) -> int:
        return len(self.data["t"])

    @classmethod
    def from_arrays(cls, dt: float = 0.1, **arrays: Any) -> EpisodeTrace:
        """Build a trace from some arrays; missing :data:`TRACE_FIELDS` are NaN (``t`` defaults to ``k dt``).

        :param dt: time per step (s)
        :param arrays: per-step arrays by field name (plus any :class:`EpisodeTrace` keyword)
        """
        extra = {k: arrays.pop(k) for k in list(arrays) if k not in TRACE_FIELDS}
        n = len(next(iter(arrays.values())))
        data = {k: np.full(n, np.nan) for k in TRACE_FIELDS}
        data["t"] = np.arange(n) * dt
        for k, v in arrays.items():
            v = np.asarray(v, dtype=float)
            if v.shape != (n,):
                raise ValueError(f"trace field {k!r} has shape {v.shape}, expected ({n},)")
            data[k] = v
        return cls(data=data, dt=dt, **extra)


def rms(x: np.ndarray) -> float:
    """Root mean square over the finite entries (NaN if none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def _nanmean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.mean(x[np.isfinite(x)])) if np.isfinite(x).any() else float("nan")


NO_FAILURE = "none"
"""The ``failure`` cell of an episode that ended without one (the CSV tables' value)."""

CLOSE_HEADWAY_S = 1.0
"""Time headway (s) below which a step counts as following closely (``close_following_pct``); the paper's "close
ahead" term ``40 (1 - tanh(D_LongGap / v_ego))`` already costs 9.5 per step at this headway (0.4 at 2.6 s)."""


def headway_metrics(leader_gap: np.ndarray, speed: np.ndarray) -> dict[str, float]:
    """Time headway to the leader, ``leader_gap / speed`` (s): the quantity the paper's "close ahead" penalty reads.

    :param leader_gap: bumper-to-bumper gap to the leader per step (m; NaN without a leader)
    :param speed: ego speed per step (m/s)
    :return: ``headway_median_s`` and ``headway_p10_s`` over the steps with a leader and a moving ego (NaN if none),
        and ``close_following_pct``: the share of all steps with a headway below :data:`CLOSE_HEADWAY_S` (%)
    """
    gap, v = np.asarray(leader_gap, dtype=float), np.asarray(speed, dtype=float)
    ok = np.isfinite(gap) & (v > 0.1)  # a standing ego has no meaningful headway
    h = gap[ok] / v[ok]
    if not h.size:
        return {"headway_median_s": float("nan"), "headway_p10_s": float("nan"), "close_following_pct": 0.0}
    return {
        "headway_median_s": float(np.median(h)),
        "headway_p10_s": float(np.percentile(h, 10)),
        "close_following_pct": 100.0 * float(np.count_nonzero(h < CLOSE_HEADWAY_S)) / max(gap.size, 1),
    }


def lane_change_steps(lane: np.ndarray) -> np.ndarray:
    """Steps ``k`` at which the lane index differs from step ``k - 1``.

    :param lane: per-step lane index
    :return: int array of steps (first step in the new lane)
    """
    lane = np.asarray(lane)
    return np.flatnonzero(lane[1:] != lane[:-1]) + 1


LANE_CHANGE_RULE_S: float = float(default_task_config()["reward"]["min_lanekeep_time"])
"""The paper's lane-keeping rule (s): a lane change less than this after the previous one fails the episode."""

LANE_CHANGE_INTERVAL_EDGES_S: tuple[float, ...] = (LANE_CHANGE_RULE_S, LANE_CHANGE_RULE_S + 1.0, 2.0 * LANE_CHANGE_RULE_S)
"""Band edges (s) of the lane-change intervals in the summaries: below the rule (the failure), within 1 s above it
(a near miss: a sweep across two lanes at this pace fails on a little more lateral speed), up to twice the rule,
beyond."""


def lane_change_intervals(t: np.ndarray) -> np.ndarray:
    """The interval (s) of each lane change of one episode: the time since the previous change, the first since t = 0.

    :param t: the episode times of the changes (s), ascending
    :return: float array of the same length
    """
    t = np.asarray(t, dtype=float)
    return np.diff(t, prepend=0.0)


def lane_change_interval_bands(intervals: np.ndarray) -> np.ndarray:
    """How many intervals fall in each band of :data:`LANE_CHANGE_INTERVAL_EDGES_S` (lower edge included).

    :param intervals: lane-change intervals (s), any number of episodes
    :return: int array of ``len(LANE_CHANGE_INTERVAL_EDGES_S) + 1`` counts, the band below the rule first
    """
    x = np.asarray(intervals, dtype=float)
    band = np.searchsorted(LANE_CHANGE_INTERVAL_EDGES_S, x, side="right")
    return np.bincount(band, minlength=len(LANE_CHANGE_INTERVAL_EDGES_S) + 1)


def lane_change_events(trace: EpisodeTrace, window_s: float = 0.0) -> list[dict[str, Any]]:
    """Following distance and leader speed just before vs after each lane change.

    :param trace: the episode
    :param window_s: 0 = the last step before / the first step after the change; > 0 = NaN-aware means over
        ``window_s`` seconds on each side (clipped to the neighbouring lane changes' steps and the episode)
    :return: one dict per change: ``t`` (s), ``step``, ``from_lane``, ``to_lane``, ``gap_before`` / ``gap_after`` (m),
        ``leader_speed_before`` / ``leader_speed_after`` (km/h), ``interval_s`` (:func:`lane_change_intervals`, s)
    """
    d = trace.data
    steps = lane_change_steps(d["lane"])
    intervals = lane_change_intervals(d["t"][steps])
    w = max(round(window_s / trace.dt), 1)
    bounds = np.concatenate([[0], steps, [len(trace)]])
    events = []
    for j, k in enumerate(steps):
        lo, hi = max(k - w, bounds[j]), min(k + w, bounds[j + 2])
        events.append(
            {
                "t": float(d["t"][k]),
                "step": int(k),
                "from_lane": int(d["lane"][k - 1]),
                "to_lane": int(d["lane"][k]),
                "gap_before": _nanmean(d["leader_gap"][lo:k]),
                "gap_after": _nanmean(d["leader_gap"][k:hi]),
                "leader_speed_before": _nanmean(d["leader_speed"][lo:k]) * 3.6,
                "leader_speed_after": _nanmean(d["leader_speed"][k:hi]) * 3.6,
                "interval_s": float(intervals[j]),
            }
        )
    return events


def intervention_metrics(trace: EpisodeTrace) -> dict[str, float]:
    """Share of the episode's steps at which a wrapping policy corrected its inner policy, by kind (%).

    :param trace: the episode
    :return: ``shield_<kind>_pct`` for each of :data:`edsac_envs.shield.INTERVENTION_KINDS`, NaN where the policy
        reports none
    """
    steps = max(len(trace) - 1, 1)
    counts = trace.interventions
    return {
        f"shield_{k}_pct": float("nan") if counts is None else 100.0 * float(counts.get(k, 0)) / steps
        for k in INTERVENTION_KINDS
    }


def episode_metrics(trace: EpisodeTrace, n_lanes: int = 4, window_s: float = 0.0) -> dict[str, Any]:
    """Behaviour metrics of one episode (Sec. IV-D of the paper, plus comfort).

    Speeds are means over the steps (km/h); the leader's and the traffic's over the steps where they exist.
    Comfort: RMS of acc_x, acc_y (m/s^2), yaw rate (deg/s), longitudinal jerk d(acc_x)/dt (m/s^3) and steering-wheel
    rate d(xi)/dt (deg/s), finite differences over consecutive steps.

    :param trace: the episode
    :param n_lanes: number of lanes (for the time-in-lane columns)
    :param window_s: see :func:`lane_change_events`
    :return: flat dict of metrics (one CSV row)
    """
    d = trace.data
    dt = trace.dt
    events = lane_change_events(trace, window_s)
    lane = np.asarray(d["lane"]).astype(int)
    out: dict[str, Any] = {
        "policy": trace.policy,
        "episode": trace.episode,
        "seed": trace.seed,
        "duration_s": float(len(trace) - 1) * dt,
        "steps": len(trace) - 1,
        "failure": trace.failure or NO_FAILURE,
        "return": float(np.nansum(d["reward"][1:])),
        "ego_speed_kmh": _nanmean(d["speed"]) * 3.6,
        "leader_speed_kmh": _nanmean(d["leader_speed"]) * 3.6,
        "traffic_speed_kmh": _nanmean(d["traffic_speed"]) * 3.6,
        "lane_changes": len(events),
        "lane_change_interval_min_s": min((e["interval_s"] for e in events), default=float("nan")),
        "gap_before_m": _nanmean(np.array([e["gap_before"] for e in events])) if events else float("nan"),
        "gap_after_m": _nanmean(np.array([e["gap_after"] for e in events])) if events else float("nan"),
        "leader_speed_before_kmh": _nanmean(np.array([e["leader_speed_before"] for e in events])) if events else np.nan,
        "leader_speed_after_kmh": _nanmean(np.array([e["leader_speed_after"] for e in events])) if events else np.nan,
        "leader_gap_mean_m": _nanmean(d["leader_gap"]),
        "follower_gap_mean_m": _nanmean(d["follower_gap"]),
        **headway_metrics(d["leader_gap"], d["speed"]),
        "rms_acc_x": rms(d["acc_x"]),
        "rms_acc_y": rms(d["acc_y"]),
        "rms_yaw_rate_deg_s": rms(np.degrees(d["yaw_rate"])),
        "rms_jerk": rms(np.diff(d["acc_x"]) / dt),
        "rms_steering_rate_deg_s": rms(np.degrees(np.diff(d["xi"])) / dt),
        "mean_abs_d_center_m": _nanmean(np.abs(d["d_center"])),
        **intervention_metrics(trace),
    }
    # Time in each lane: every step after the first spends dt in the lane it ends in.
    counts = np.bincount(lane[1:], minlength=n_lanes) if len(lane) > 1 else np.zeros(n_lanes, int)
    for k in range(n_lanes):
        out[f"time_lane{k}_s"] = float(counts[k]) * dt
    return out
