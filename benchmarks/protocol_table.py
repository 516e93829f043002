"""One Markdown table of behaviour-protocol and steering-disturbance results, one row per policy.

Reads the CSV files ``sb3-edsac evaluate`` writes (``episodes.csv`` of the 100 episodes x 100 s protocol,
``disturbances.csv`` of ``--disturbance`` runs) from the folders given, so a comparison of many checkpoints
(e.g. the same run at 100k .. 500k env steps) is one command over the committed result folders, no simulation:

    python benchmarks/protocol_table.py \\
        --protocol 100k=studies/paper_reproduction/behaviour/highway_zoo_te1_100k_s0 \\
        --disturbance 100k=studies/paper_reproduction/behaviour/disturbance_test_road_zoo_te1_100k_s0 \\
        --out studies/paper_reproduction/behaviour/zoo_te1_budget.md

Columns (means over the episodes that have a value; units in the header): ego speed, ego minus observed-traffic
speed, lane changes per episode, median time headway (mean of the per-episode medians), time share below 1 s
headway, protocol return (mean sum of rewards over every episode, failed ones included: what the policy
is trained to maximise), failures (count of episodes whose ``failure`` is not ``none``, with the count per failure
type), from ``lane_changes.csv`` beside it (when there) the share of lane changes that came less than 1 s
after the paper's 3 s rule allows (near misses of ``lane_change_too_soon``; the interval of the first change
counts from the episode start, the task's default ``initial_lanekeep_time`` of 0 s) and, from
``disturbances.csv``, the recoveries: a disturbance episode counts as recovered when the ego came
back within the tolerance of a lane centre (finite ``return_time_s``) and did not fail.
``--intervals`` adds a second table: every protocol folder's lane changes by interval band and what the changes
within 4 s are (the episode's first, continuing a sweep the same way, turning back). ``--off-road`` adds a table of
the failures off the road: how many came without a lane change (from the protocol's start in the rightmost lane:
over its right edge) and when those came (s from the start).
A folder with several policies takes ``LABEL=FOLDER:POLICY``.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from collections import Counter
from pathlib import Path

import numpy as np
from edsac_envs.core import OFF_ROAD

from sb3_edsac.harness.evaluation.metrics import (
    LANE_CHANGE_INTERVAL_EDGES_S,
    NO_FAILURE,
    lane_change_interval_bands,
    lane_change_intervals,
)
from sb3_edsac.harness.evaluation.report import DISTURBANCES_CSV, EPISODES_CSV, LANE_CHANGES_CSV, interval_band_labels


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: give a folder written by `sb3-edsac evaluate`")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _labelled(items: list[str], flag: str) -> list[tuple[str, Path, str | None]]:
    out = []
    for item in items:
        label, sep, rest = item.partition("=")
        folder, _, policy = rest.partition(":")
        if not sep or not label or not folder:
            raise ValueError(f"{flag} {item!r}: expected LABEL=FOLDER or LABEL=FOLDER:POLICY")
        out.append((label, Path(folder), policy or None))
    return out


def _one_policy(rows: list[dict[str, str]], path: Path, policy: str | None, empty_ok: bool = False) -> list[dict[str, str]]:
    """The rows of ``policy``, or of the only policy in ``path`` when none is named.

    ``empty_ok``: a table where the policy may have no rows at all (a policy that never changed lanes).
    """
    policies = sorted({r["policy"] for r in rows})
    if empty_ok and (not policies or (policy is not None and policy not in policies)):
        return []
    if policy is None:
        if len(policies) != 1:
            raise ValueError(f"{path} holds policies {policies}: name one as LABEL=FOLDER:POLICY")
        return rows
    if policy not in policies:
        raise ValueError(f"{path} has no policy {policy!r}; it holds {policies}")
    return [r for r in rows if r["policy"] == policy]


def _finite(cell: str) -> bool:
    """Whether a CSV cell holds a finite number (the protocol writes NaN as an empty cell)."""
    try:
        return math.isfinite(float(cell))
    except ValueError:
        return False


def protocol_columns(episodes: list[dict[str, str]]) -> dict[str, str]:
    """The protocol columns of one policy's episodes (rows of ``episodes.csv``).

    :param episodes: the rows of one policy
    :return: formatted cells by column name
    """
    if not episodes:
        raise ValueError("no episodes")

    def mean(key: str) -> float:
        # episodes without a value (an empty cell: e.g. no leader, no headway) are left out, as in the summary
        values = [float(e[key]) for e in episodes if _finite(e[key])]
        return statistics.fmean(values) if values else math.nan

    fails = Counter(e["failure"] for e in episodes if e["failure"] != NO_FAILURE)
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(fails.items(), key=lambda kv: (-kv[1], kv[0])))
    return {
        "episodes": str(len(episodes)),
        "speed (km/h)": f"{mean('ego_speed_kmh'):.1f}",
        "ego - traffic (km/h)": f"{mean('ego_speed_kmh') - mean('traffic_speed_kmh'):+.1f}",
        "lane changes / episode": f"{mean('lane_changes'):.2f}",
        "headway median (s)": f"{mean('headway_median_s'):.2f}",
        "time below 1 s (%)": f"{mean('close_following_pct'):.0f}",
        "return": f"{mean('return'):,.0f}",
        "failures": f"{sum(fails.values())}" + (f" ({kinds})" if kinds else ""),
    }


NEAR_MISS_COLUMN = f"lane changes {LANE_CHANGE_INTERVAL_EDGES_S[0]:g}-{LANE_CHANGE_INTERVAL_EDGES_S[1]:g} s after the last (%)"


def _episode_changes(changes: list[dict[str, str]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per episode, in time order: the intervals (:func:`lane_change_intervals`, s) and directions (+1 left, -1 right)
    of its lane changes (rows of ``lane_changes.csv`` in any order).

    The intervals come from the change times ``t``, so folders written before the protocol recorded ``interval_s``
    give the same numbers.
    """
    by_episode: dict[str, list[tuple[float, int]]] = {}
    for c in changes:
        by_episode.setdefault(c["episode"], []).append((float(c["t"]), int(c["to_lane"]) - int(c["from_lane"])))
    out = []
    for rows in by_episode.values():
        rows.sort()
        out.append((lane_change_intervals(np.array([t for t, _ in rows])), np.sign([d for _, d in rows])))
    return out


def _band_counts(per_episode: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The band counts (:func:`lane_change_interval_bands`) of every episode's intervals together."""
    return lane_change_interval_bands(np.concatenate([iv for iv, _ in per_episode]) if per_episode else np.zeros(0))


def lane_change_columns(changes: list[dict[str, str]]) -> dict[str, str]:
    """The near-miss column of one policy's lane changes (rows of ``lane_changes.csv``).

    :param changes: the rows of one policy
    :return: formatted cells by column name (``-`` without lane changes)
    """
    counts = _band_counts(_episode_changes(changes))
    total = int(counts.sum())
    return {NEAR_MISS_COLUMN: f"{100.0 * counts[1] / total:.0f}" if total else "-"}


def interval_columns(changes: list[dict[str, str]]) -> dict[str, str]:
    """One policy's lane changes by interval band, and what the changes within 1 s of the rule's edge are.

    A change below ``LANE_CHANGE_INTERVAL_EDGES_S[1]`` (4 s) is either the episode's first (its interval counts from
    the start) or follows an earlier change: "continuing a sweep" when both go the same way (two lanes over in one
    manoeuvre), else "turning back".

    :param changes: the rows of one policy
    :return: formatted cells by column name
    """
    per_episode = _episode_changes(changes)
    counts = _band_counts(per_episode)
    quick = [(iv < LANE_CHANGE_INTERVAL_EDGES_S[1], d) for iv, d in per_episode]
    first = sum(int(q[0]) for q, _ in quick if q.size)
    sweep = sum(int(np.count_nonzero(q[1:] & (d[1:] == d[:-1]))) for q, d in quick)
    within = int(counts[0] + counts[1])
    cells = {"lane changes": str(int(counts.sum()))}
    cells.update({label: str(int(c)) for label, c in zip(interval_band_labels(), counts, strict=True)})
    edge = f"{LANE_CHANGE_INTERVAL_EDGES_S[1]:g} s"
    cells[f"within {edge}: first from the start"] = str(first)
    cells[f"within {edge}: continuing a sweep"] = str(sweep)
    cells[f"within {edge}: turning back"] = str(within - first - sweep)
    return cells


def _markdown(rows: dict[str, dict[str, str]], heading: str | None = None) -> str:
    """A Markdown table with a ``policy`` column and the union of the rows' columns in first-seen order.

    :param rows: formatted cells by column name, per row label (a cell a row lacks prints as ``-``)
    :param heading: a line (and a blank line) above the table, or None
    :return: the table, ending in a newline
    """
    columns = list(dict.fromkeys(k for c in rows.values() for k in c))
    lines = [heading, ""] if heading is not None else []
    lines += ["| policy | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {label} | " + " | ".join(c.get(k, "-") for k in columns) + " |" for label, c in rows.items()]
    return "\n".join(lines) + "\n"


def interval_table(protocol: list[tuple[str, Path, str | None]]) -> str:
    """The Markdown table of :func:`interval_columns`, one row per protocol folder that has ``lane_changes.csv``.

    :param protocol: (label, folder, policy name or None), as for :func:`table`
    :return: the table (a heading line and the rows)
    """
    rows = {}
    for label, folder, policy in protocol:
        path = folder / LANE_CHANGES_CSV
        if path.is_file():
            rows[label] = interval_columns(_one_policy(_rows(path), path, policy, empty_ok=True))
    heading = (
        "Lane changes by interval (time since the last change, the first since the start; below "
        f"{LANE_CHANGE_INTERVAL_EDGES_S[0]:g} s is the failure lane_change_too_soon):"
    )
    return _markdown(rows, heading)


OFF_ROAD_TIME_EDGES_S = (5.0, 20.0)
"""Bands of the time (s from the start) of the off-road failures without a lane change: a drift at the start (the
policy's first steering), in the first 20 s, later."""


def off_road_columns(episodes: list[dict[str, str]]) -> dict[str, str]:
    """One policy's failures off the road: all, those without a lane change and when those came.

    :param episodes: the rows of one policy (``episodes.csv``)
    :return: formatted cells by column name
    """
    off = [e for e in episodes if e["failure"] == OFF_ROAD]
    kept = np.array([float(e["duration_s"]) for e in off if int(float(e["lane_changes"])) == 0])
    early, late = OFF_ROAD_TIME_EDGES_S
    return {
        "off road": str(len(off)),
        "without a lane change": str(kept.size),
        f"of those < {early:g} s": str(int(np.count_nonzero(kept < early))),
        f"{early:g}-{late:g} s": str(int(np.count_nonzero((kept >= early) & (kept < late)))),
        f">= {late:g} s": str(int(np.count_nonzero(kept >= late))),
        "median time (s)": f"{float(np.median(kept)):.1f}" if kept.size else "-",
    }


def off_road_table(protocol: list[tuple[str, Path, str | None]]) -> str:
    """The Markdown table of :func:`off_road_columns`, one row per protocol folder.

    :param protocol: (label, folder, policy name or None), as for :func:`table`
    :return: the table (a heading line and the rows)
    """
    rows = {}
    for label, folder, policy in protocol:
        path = folder / EPISODES_CSV
        rows[label] = off_road_columns(_one_policy(_rows(path), path, policy))
    heading = (
        "Failures off the road; those without a lane change by their time from the start (from the rightmost lane:"
        " over the right edge):"
    )
    return _markdown(rows, heading)


def disturbance_columns(rows: list[dict[str, str]]) -> dict[str, str]:
    """The recovery columns of one policy's disturbance episodes (rows of ``disturbances.csv``).

    :param rows: the rows of one policy
    :return: formatted cells by column name
    """
    if not rows:
        raise ValueError("no disturbance episodes")
    recovered = [r for r in rows if _finite(r["return_time_s"]) and r["failure"] == NO_FAILURE]
    peaks = [float(r["peak_deviation_m"]) for r in rows if r["reached"] == "True"]
    return {
        "recovered": f"{len(recovered)} of {len(rows)}",
        "peak deviation (m)": f"{statistics.fmean(peaks):.2f}" if peaks else "-",
    }


def table(protocol: list[tuple[str, Path, str | None]], disturbance: list[tuple[str, Path, str | None]]) -> str:
    """The Markdown table; rows in the order the labels first appear.

    :param protocol: (label, folder with ``episodes.csv``, policy name or None for the folder's only policy)
    :param disturbance: (label, folder with ``disturbances.csv``, policy name or None)
    :return: the table
    """
    cells: dict[str, dict[str, str]] = {}
    for label, folder, policy in protocol:
        path = folder / EPISODES_CSV
        cells.setdefault(label, {}).update(protocol_columns(_one_policy(_rows(path), path, policy)))
        changes = folder / LANE_CHANGES_CSV
        if changes.is_file():
            cells[label].update(lane_change_columns(_one_policy(_rows(changes), changes, policy, empty_ok=True)))
    for label, folder, policy in disturbance:
        path = folder / DISTURBANCES_CSV
        cells.setdefault(label, {}).update(disturbance_columns(_one_policy(_rows(path), path, policy)))
    return _markdown(cells)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--protocol", action="append", default=[], metavar="LABEL=FOLDER[:POLICY]", help="a protocol folder (repeat)"
    )
    ap.add_argument(
        "--disturbance", action="append", default=[], metavar="LABEL=FOLDER[:POLICY]", help="a disturbance folder (repeat)"
    )
    ap.add_argument("--intervals", action="store_true", help="also the lane changes by interval band of every protocol folder")
    ap.add_argument("--off-road", action="store_true", help="also the failures off the road of every protocol folder")
    ap.add_argument("--out", type=Path, default=None, help="write the table here (else print it)")
    args = ap.parse_args(argv)
    if not args.protocol and not args.disturbance:
        ap.error("give at least one --protocol or --disturbance folder")
    protocol = _labelled(args.protocol, "--protocol")
    text = table(protocol, _labelled(args.disturbance, "--disturbance"))
    if args.intervals:
        text += "\n" + interval_table(protocol)
    if args.off_road and protocol:
        text += "\n" + off_road_table(protocol)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        print(f"wrote {args.out}")
    print(text, end="")


if __name__ == "__main__":
    main()
