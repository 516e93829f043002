"""Tidy CSV tables and a Markdown summary of evaluation results (standard library csv + numpy; no pandas needed).

Files written by :func:`write_tables` into the output folder:

* ``episodes.csv``: one row per (policy, episode) with every metric of
  :func:`~sb3_edsac.harness.evaluation.metrics.episode_metrics`;
* ``lane_changes.csv``: one row per lane change (gap and leader speed before / after);
* ``disturbances.csv``: one row per steering disturbance;
* ``summary.csv``: one row per (policy, metric): mean, std (ddof 0), n (finite episodes);
* ``summary.md``: the same as Markdown tables (mean +- std per policy), failure counts, the lane changes by their
  interval (time since the previous change: below the 3 s rule, a near miss, ...) and, when two policies are given,
  the speed differences the paper reports (ego vs traffic, vs leader, vs the other policy).
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from edsac_envs.core import FAILURES

from sb3_edsac.harness.evaluation.metrics import (
    CLOSE_HEADWAY_S,
    LANE_CHANGE_INTERVAL_EDGES_S,
    LANE_CHANGE_RULE_S,
    NO_FAILURE,
    lane_change_interval_bands,
)
from sb3_edsac.harness.evaluation.protocol import EvaluationResult

#: The file names :func:`write_tables` writes (read back by ``benchmarks/protocol_table.py``).
EPISODES_CSV = "episodes.csv"
DISTURBANCES_CSV = "disturbances.csv"
LANE_CHANGES_CSV = "lane_changes.csv"

__all__ = [
    "SHIELD_METRICS",
    "SUMMARY_METRICS",
    "aggregate",
    "interval_band_labels",
    "summary_markdown",
    "write_csv",
    "write_tables",
]

SUMMARY_METRICS: tuple[tuple[str, str], ...] = (
    ("ego_speed_kmh", "ego speed (km/h)"),
    ("leader_speed_kmh", "preceding-vehicle speed (km/h)"),
    ("traffic_speed_kmh", "observed-traffic speed (km/h)"),
    ("lane_changes", "lane changes per episode"),
    ("gap_before_m", "following distance before a lane change (m)"),
    ("gap_after_m", "following distance after a lane change (m)"),
    ("leader_speed_before_kmh", "preceding speed before a lane change (km/h)"),
    ("leader_speed_after_kmh", "preceding speed after a lane change (km/h)"),
    ("leader_gap_mean_m", "distance to leader (m)"),
    ("follower_gap_mean_m", "distance to follower (m)"),
    ("headway_median_s", "time headway to leader, median (s)"),
    ("headway_p10_s", "time headway to leader, 10th percentile (s)"),
    ("close_following_pct", f"time at a headway below {CLOSE_HEADWAY_S:g} s (%)"),
    ("rms_acc_x", "RMS longitudinal acceleration (m/s^2)"),
    ("rms_acc_y", "RMS lateral acceleration (m/s^2)"),
    ("rms_yaw_rate_deg_s", "RMS yaw rate (deg/s)"),
    ("rms_jerk", "RMS longitudinal jerk (m/s^3)"),
    ("rms_steering_rate_deg_s", "RMS steering-wheel rate (deg/s)"),
    ("mean_abs_d_center_m", "mean |offset from lane centre| (m)"),
    ("duration_s", "episode duration (s)"),
    ("return", "return (sum of rewards)"),
)
"""(column, label) pairs summarised per policy."""
SHIELD_METRICS: tuple[tuple[str, str], ...] = (
    ("shield_steer_pct", "steps the safety shield steered back (%)"),
    ("shield_acc_pct", "steps the safety shield braked (%)"),
)
"""(column, label) pairs of the safety shield's corrections, summarised when some policy drove through it."""


def _metrics(results: Sequence[EvaluationResult]) -> tuple[tuple[str, str], ...]:
    """:data:`SUMMARY_METRICS`, plus :data:`SHIELD_METRICS` where some episode has a finite value of them."""
    shielded = any(np.isfinite(float(e.get(c, np.nan))) for r in results for e in r.episodes for c, _ in SHIELD_METRICS)
    return SUMMARY_METRICS + SHIELD_METRICS if shielded else SUMMARY_METRICS


def write_csv(path: str | Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write dict rows (union of keys as columns, in first-seen order) to ``path``; an empty table gets no columns."""
    path = Path(path)
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k)) for k in cols})
    return path


def _fmt(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    if isinstance(v, np.integer | np.bool_):
        return v.item()
    return v


def _stats(values: Sequence[Any]) -> tuple[float, float, int]:
    x = np.asarray([float(v) for v in values], dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return float("nan"), float("nan"), 0
    return float(x.mean()), float(x.std()), int(x.size)


def aggregate(results: Sequence[EvaluationResult]) -> list[dict[str, Any]]:
    """Mean, std and count (finite values) of every :data:`SUMMARY_METRICS` column and time in lane, per policy.

    :param results: one result per policy
    :return: tidy rows ``{policy, metric, mean, std, n}``
    """
    rows = []
    for res in results:
        if not res.episodes:
            continue
        lane_cols = [k for k in res.episodes[0] if k.startswith("time_lane")]
        for col in [c for c, _ in _metrics(results)] + lane_cols:
            m, s, n = _stats([e.get(col, np.nan) for e in res.episodes])
            rows.append({"policy": res.name, "metric": col, "mean": m, "std": s, "n": n})
    return rows


def interval_band_labels() -> list[str]:
    """Column labels of the bands of :data:`~sb3_edsac.harness.evaluation.metrics.LANE_CHANGE_INTERVAL_EDGES_S` (s)."""
    e = LANE_CHANGE_INTERVAL_EDGES_S
    return [f"< {e[0]:g} s"] + [f"{a:g}-{b:g} s" for a, b in itertools.pairwise(e)] + [f">= {e[-1]:g} s"]


def _signed(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:+.2f}"


def _pm(m: float, s: float) -> str:
    return "n/a" if not math.isfinite(m) else f"{m:.2f} ± {s:.2f}"


def summary_markdown(
    results: Sequence[EvaluationResult], title: str = "Driving-behaviour evaluation", notes: Sequence[str] = ()
) -> str:
    """The Markdown summary (see the module docstring).

    :param results: one result per policy
    :param title: heading
    :param notes: extra lines (e.g. the protocol settings)
    :return: Markdown text
    """
    names = [r.name for r in results]
    metrics = _metrics(results)
    stats = {r.name: {c: _stats([e.get(c, np.nan) for e in r.episodes]) for c, _ in metrics} for r in results}
    lines = [f"# {title}", ""] + [f"- {n}" for n in notes] + ([""] if notes else [])
    lines += ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for col, label in metrics:
        lines.append(f"| {label} | " + " | ".join(_pm(*stats[n][col][:2]) for n in names) + " |")
    lines += [
        "",
        "Episodes, failures by type and time share per lane:",
        "",
        "| policy | episodes | failures | collision | off_road | lane_change_too_soon | other | time per lane (%) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        fails = [e["failure"] for e in r.episodes]
        lane_cols = sorted(k for k in r.episodes[0] if k.startswith("time_lane")) if r.episodes else []
        total = sum(sum(e[k] for k in lane_cols) for e in r.episodes) or 1.0
        share = " / ".join(f"{100 * sum(e[k] for e in r.episodes) / total:.0f}" for k in lane_cols)
        other = sum(f not in (*FAILURES, NO_FAILURE) for f in fails)
        lines.append(
            f"| {r.name} | {len(fails)} | {sum(f != NO_FAILURE for f in fails)} | "
            + " | ".join(str(fails.count(k)) for k in FAILURES)
            + f" | {other} | {share} |"
        )
    labels = interval_band_labels()
    lines += [
        "",
        "Lane changes by interval (time since the previous change, the first since the start; below the "
        f"{LANE_CHANGE_RULE_S:g} s rule is the failure lane_change_too_soon):",
        "",
        "| policy | lane changes | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for r in results:
        counts = lane_change_interval_bands(np.array([e["interval_s"] for e in r.lane_changes]))
        lines.append(f"| {r.name} | {int(counts.sum())} | " + " | ".join(str(int(c)) for c in counts) + " |")
    if results:
        lines += [
            "",
            "Speed differences (mean over episodes, km/h; the paper's Sec. IV-D reports E-DSAC +11.46 vs the "
            "observed traffic, +2.85 vs the preceding vehicle, +11.10 vs the SUMO rule-based ego):",
            "",
        ]
        for r in results:
            s = stats[r.name]
            m = {k: v[0] for k, v in s.items()}
            lines.append(
                f"- {r.name}: ego - traffic = {_signed(m['ego_speed_kmh'] - m['traffic_speed_kmh'])}, "
                f"ego - preceding = {_signed(m['ego_speed_kmh'] - m['leader_speed_kmh'])}; after a lane change "
                f"the following distance changes by {_signed(m['gap_after_m'] - m['gap_before_m'])} m and the "
                f"preceding speed by {_signed(m['leader_speed_after_kmh'] - m['leader_speed_before_kmh'])} km/h"
            )
        for a in names[1:]:
            diff = stats[names[0]]["ego_speed_kmh"][0] - stats[a]["ego_speed_kmh"][0]
            lines.append(f"- {names[0]} - {a} ego speed: {_signed(diff)}")
    dist = [d for r in results for d in r.disturbances]
    if dist:
        lines += [
            "",
            "Steering disturbances (wheel held at the angle, then released):",
            "",
            "| policy | angle (deg) | seed | peak deviation (m) | return within tol (s after release) | "
            "returned lane | failure |",
            "|---|---|---|---|---|---|---|",
        ]
        for d in dist:
            ret = "never" if not math.isfinite(d["return_time_s"]) else f"{d['return_time_s']:.1f}"
            peak = "not reached" if not d["reached"] else f"{d['peak_deviation_m']:.2f}"
            lines.append(
                f"| {d['policy']} | {d['angle_deg']:.0f} | {d['seed']} | {peak} | {ret} | {d['returned_lane']} | "
                f"{d['failure']} |"
            )
    return "\n".join(lines) + "\n"


def write_tables(results: Sequence[EvaluationResult], out_dir: str | Path, notes: Sequence[str] = ()) -> dict[str, Path]:
    """Write the CSV tables and ``summary.md`` (see the module docstring).

    :param results: one result per policy
    :param out_dir: output folder (created)
    :param notes: extra lines for the Markdown summary
    :return: written files by name
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "episodes": write_csv(out / EPISODES_CSV, [e for r in results for e in r.episodes]),
        "lane_changes": write_csv(out / LANE_CHANGES_CSV, [e for r in results for e in r.lane_changes]),
        "summary_csv": write_csv(out / "summary.csv", aggregate(results)),
    }
    dist = [d for r in results for d in r.disturbances]
    if dist:
        files["disturbances"] = write_csv(out / DISTURBANCES_CSV, dist)
    md = out / "summary.md"
    md.write_text(summary_markdown(results, notes=notes))
    files["summary_md"] = md
    return files
