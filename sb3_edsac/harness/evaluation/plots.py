"""Figures in the style of the paper's Sec. IV-D (Figs. 5-9) and Sec. V (Fig. 11), with matplotlib (Agg backend).

Each function takes evaluation results / traces, writes one PNG and returns its path.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_edsac.harness.evaluation.metrics import EpisodeTrace
from sb3_edsac.harness.evaluation.protocol import EvaluationResult

__all__ = [
    "plot_all",
    "plot_disturbances",
    "plot_gap_joint",
    "plot_lane_change",
    "plot_speeds",
    "plot_state_action",
    "plot_trajectory",
]


def _plt() -> Any:
    import matplotlib  # optional extra (eval): only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # optional extra (eval); after matplotlib.use, which selects the file backend

    return plt


def _finite(x: Iterable[float]) -> np.ndarray:
    a = np.asarray(list(x), dtype=float)
    return a[np.isfinite(a)]


def _bar_groups(ax: Any, groups: Sequence[str], series: dict[str, list[np.ndarray]], ylabel: str) -> None:
    width = 0.8 / max(len(series), 1)
    x = np.arange(len(groups))
    for j, (label, values) in enumerate(series.items()):
        means = [v.mean() if v.size else np.nan for v in values]
        stds = [v.std() if v.size else 0.0 for v in values]
        ax.bar(x + (j - (len(series) - 1) / 2) * width, means, width, yerr=stds, capsize=4, label=label)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)


def plot_speeds(results: Sequence[EvaluationResult], path: str | Path) -> Path:
    """Average speed of the ego, its preceding vehicle and the observed traffic per policy (mean +- std over episodes).

    :param results: one result per policy
    :param path: output PNG
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    series = {
        lab: [_finite(e[col] for e in r.episodes) for r in results]
        for lab, col in (
            ("ego", "ego_speed_kmh"),
            ("preceding vehicle", "leader_speed_kmh"),
            ("observed traffic", "traffic_speed_kmh"),
        )
    }
    _bar_groups(ax, [r.name for r in results], series, "average speed (km/h)")
    ax.set_title("Average speed (error bars: std over episodes)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_lane_change(results: Sequence[EvaluationResult], path: str | Path) -> Path:
    """Following distance and preceding-vehicle speed just before vs after lane changes (mean +- std over changes).

    :param results: one result per policy
    :param path: output PNG
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    names = [r.name for r in results]
    for ax, (key, ylabel) in zip(axes, (("gap", "following distance (m)"), ("leader_speed", "preceding speed (km/h)"))):
        series = {
            when: [_finite(ev[f"{key}_{when}"] for ev in r.lane_changes) for r in results] for when in ("before", "after")
        }
        _bar_groups(ax, names, series, ylabel)
    counts = ", ".join(f"{r.name}: {len(r.lane_changes)}" for r in results)
    fig.suptitle(f"Before vs after a lane change (changes: {counts})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_gap_joint(results: Sequence[EvaluationResult], path: str | Path, max_gap: float = 150.0) -> Path:
    """Joint distribution of the following distance (to the leader) and the distance to the follower, per policy.

    :param results: one result per policy (with traces)
    :param path: output PNG
    :param max_gap: axis limit (m)
    """
    plt = _plt()
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 4), squeeze=False)
    for ax, r in zip(axes[0], results):
        lead = np.concatenate([t.data["leader_gap"] for t in r.traces]) if r.traces else np.zeros(0)
        foll = np.concatenate([t.data["follower_gap"] for t in r.traces]) if r.traces else np.zeros(0)
        ok = np.isfinite(lead) & np.isfinite(foll)
        if ok.any():
            h = ax.hist2d(lead[ok], foll[ok], bins=30, range=[[0, max_gap], [0, max_gap]], cmap="viridis", cmin=1)
            fig.colorbar(h[3], ax=ax, label="steps")
        ax.set_title(f"{r.name} ({ok.sum()} steps with both)", fontsize=9)
        ax.set_xlabel("following distance to leader (m)")
        ax.set_ylabel("distance to follower (m)")
        ax.set_xlim(0, max_gap)
        ax.set_ylim(0, max_gap)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _boxes(ax: Any, s: np.ndarray, d: np.ndarray, length: np.ndarray, width: np.ndarray, **kw: Any) -> None:
    from matplotlib.collections import PatchCollection  # optional extra (eval), as in _plt
    from matplotlib.patches import Rectangle  # optional extra (eval)

    rects = [Rectangle((si - li / 2, di - wi / 2), li, wi) for si, di, li, wi in zip(s, d, length, width)]
    if rects:
        ax.add_collection(PatchCollection(rects, **kw))


def plot_trajectory(
    trace: EpisodeTrace,
    path: str | Path,
    n_lanes: int = 4,
    lane_width: float = 3.75,
    ahead: float = 110.0,
    behind: float = 60.0,
    max_panels: int = 6,
) -> Path:
    """Snapshots of the scene along the road (Frenet: s right, d up) with the perceived vehicles highlighted in red.

    Each panel shows the traffic at a snapshot time (grey boxes; red = observed by the sensors), the ego (blue) and its
    path over the surrounding seconds (blue line), like the paper's trajectory figures.

    :param trace: an episode recorded with snapshots
    :param path: output PNG
    :param n_lanes: lanes
    :param lane_width: lane width (m)
    :param ahead: shown distance ahead of the ego (m)
    :param behind: shown distance behind (m)
    :param max_panels: at most this many snapshots (evenly chosen)
    """
    plt = _plt()
    snaps = trace.snapshots
    if not snaps:
        raise ValueError("trace has no snapshots (record with snapshot_every_s > 0)")
    pick = np.unique(np.linspace(0, len(snaps) - 1, min(max_panels, len(snaps))).round().astype(int))
    fig, axes = plt.subplots(len(pick), 1, figsize=(10, 1.35 * len(pick) + 0.6), squeeze=False)
    half = n_lanes * lane_width / 2
    s_tr, d_tr, t_tr = trace.data["s"], trace.data["d"], trace.data["t"]
    for ax, i in zip(axes[:, 0], pick):
        sn = snaps[i]
        s0 = sn["ego_s"]
        for k in range(n_lanes + 1):
            y = -half + k * lane_width
            ax.plot(
                [-behind, ahead],
                [y, y],
                color="k",
                lw=1.2 if k in (0, n_lanes) else 0.6,
                ls="-" if k in (0, n_lanes) else "--",
            )
        rel = sn["s"] - s0
        vis = (rel > -behind - 20) & (rel < ahead + 20)
        obs = sn["observed"] & vis
        _boxes(
            ax,
            rel[vis & ~obs],
            sn["d"][vis & ~obs],
            sn["length"][vis & ~obs],
            sn["width"][vis & ~obs],
            facecolor="0.75",
            edgecolor="0.4",
            lw=0.5,
        )
        _boxes(ax, rel[obs], sn["d"][obs], sn["length"][obs], sn["width"][obs], facecolor="#f4a0a0", edgecolor="red", lw=1.2)
        near = np.abs(t_tr - sn["t"]) <= 5.0
        ax.plot(s_tr[near] - s0, d_tr[near], color="tab:blue", lw=1.0)
        _boxes(
            ax,
            np.array([0.0]),
            np.array([sn["ego_d"]]),
            np.array([sn["ego_length"]]),
            np.array([sn["ego_width"]]),
            facecolor="tab:blue",
            edgecolor="navy",
        )
        ax.set_xlim(-behind, ahead)
        ax.set_ylim(-half - 1, half + 1)
        ax.set_aspect("auto")
        ax.set_yticks([])
        ax.set_ylabel(f"t={sn['t']:.0f}s", rotation=0, ha="right", va="center", fontsize=8)
    axes[-1, 0].set_xlabel("distance along the road relative to the ego (m); red = perceived vehicles, blue = ego")
    fig.suptitle(f"{trace.policy}: episode {trace.episode} (seed {trace.seed})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_state_action(trace: EpisodeTrace, path: str | Path) -> Path:
    """State and action curves of one episode: steering wheel, heading and yaw rate, speed, acceleration.

    :param trace: the episode
    :param path: output PNG
    """
    plt = _plt()
    d, t = trace.data, trace.data["t"]
    fig, axes = plt.subplots(5, 1, figsize=(9, 9.5), sharex=True)
    axes[0].plot(t, np.degrees(d["xi"]), label="steering wheel angle xi")
    axes[0].plot(t, np.degrees(d["dxi"]), label="action dxi (per step)", alpha=0.7)
    axes[0].set_ylabel("deg")
    axes[1].plot(t, np.degrees(d["phi_rel"]), label="heading to lane Phi_ego (deg)")
    axes[1].plot(t, np.degrees(d["yaw_rate"]), label="yaw rate (deg/s)")
    axes[1].set_ylabel("deg, deg/s")
    axes[2].plot(t, d["speed"] * 3.6, label="ego speed")
    axes[2].plot(t, d["leader_speed"] * 3.6, label="preceding vehicle", alpha=0.7)
    axes[2].set_ylabel("km/h")
    axes[3].plot(t, d["acc_x"], label="acc_x")
    axes[3].plot(t, d["acc_x_exp"], label="action acc_x_exp", alpha=0.7)
    axes[3].plot(t, d["acc_y"], label="acc_y", alpha=0.7)
    axes[3].set_ylabel("m/s^2")
    axes[4].plot(t, d["d_center"], label="offset from lane centre (m)")
    axes[4].step(t, d["lane"], where="post", label="lane index")
    axes[4].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"{trace.policy}: episode {trace.episode} (seed {trace.seed}, end: {trace.failure or 'time limit'})", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_disturbances(traces: Sequence[EpisodeTrace], path: str | Path, labels: Sequence[str] | None = None) -> Path:
    """The paper's Fig. 11 in simulation: steering wheel angle and lateral deviation, disturbance interval shaded.

    :param traces: disturbance episodes (``trace.disturbance`` set)
    :param path: output PNG
    :param labels: legend labels (default: policy names)
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for j, tr in enumerate(traces):
        if tr.disturbance is None or tr.disturbance[0] >= len(tr) - 1:
            continue  # no disturbance, or the episode ended before its onset
        t, d = tr.data["t"], tr.data
        first, end = tr.disturbance
        onset_lane = int(d["lane"][min(first, len(tr) - 1)])
        label = labels[j] if labels else tr.policy
        axes[0].plot(t, np.degrees(d["xi"]), label=label)
        axes[1].plot(t, d["d"] - tr.lane_centers[onset_lane], label=label)
        for ax in axes:
            ax.axvspan(first * tr.dt, end * tr.dt, color="orange", alpha=0.12)
    axes[0].set_ylabel("steering wheel angle (deg)")
    axes[1].set_ylabel("lateral deviation from\nthe onset lane centre (m)")
    axes[1].axhline(0.3, color="k", ls=":", lw=0.8)
    axes[1].axhline(-0.3, color="k", ls=":", lw=0.8)
    axes[1].set_xlabel("time (s); shaded: steering override")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Steering disturbance and recovery (cf. paper Fig. 11)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_all(results: Sequence[EvaluationResult], out_dir: str | Path) -> dict[str, Path]:
    """Every figure into ``out_dir``: speeds, lane changes, gap joint distribution, per-policy trajectory and state /
    action curves (first episode), disturbances (if any).

    :param results: one result per policy
    :param out_dir: output folder
    :return: written files by name
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "speeds": plot_speeds(results, out / "speeds.png"),
        "lane_change": plot_lane_change(results, out / "lane_change_before_after.png"),
        "gap_joint": plot_gap_joint(results, out / "gap_joint.png"),
    }
    for r in results:
        if r.traces:
            tr = r.traces[0]
            if tr.snapshots:
                lane_width = abs(tr.lane_centers[1] - tr.lane_centers[0]) if len(tr.lane_centers) > 1 else 3.75
                files[f"trajectory_{r.name}"] = plot_trajectory(
                    tr, out / f"trajectory_{r.name}.png", n_lanes=len(tr.lane_centers), lane_width=lane_width
                )
            files[f"state_action_{r.name}"] = plot_state_action(tr, out / f"state_action_{r.name}.png")
    dist = [t for r in results for t in r.disturbance_traces]
    if dist:
        labels = [f"{d['policy']} {d['angle_deg']:.0f} deg (seed {d['seed']})" for r in results for d in r.disturbances]
        files["disturbances_plot"] = plot_disturbances(dist, out / "disturbances.png", labels)
    return files
