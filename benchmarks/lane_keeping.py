"""How precisely a policy keeps the rightmost lane: the lateral offset behind the off-road failures of the protocol.

In the rightmost lane a centred car has about 0.95 m between its right corners and the road edge (3.75 m lane, the
ego's width; `off_road` is any corner beyond the edge, docs/interpretations.md), so a policy that holds its lane only
to within a metre, or rides right of the centre, leaves the road without ever changing lanes. This script runs the
behaviour protocol's episodes (100 s from the rightmost lane, seeds 0, 1, ...; the protocol's own code) for each policy
and reports, over the steps in lane 0: the share of time there, the mean signed offset from the lane centre (m, +
left, toward lane 1; - toward the edge) as its median and 5th percentile, the share of lane-0 time more than 0.5 m
right of the centre, and the episodes that end off the road. Only the right side is read: a lane change to or from
lane 1 passes through offsets up to +1.9 m (the lane index follows the ego's centre), never through negative ones, so
the median, the 5th percentile and the right share are those of the lane keeping.

    python benchmarks/lane_keeping.py --policy "IDM + MOBIL=idm" --policy "seed 0=path/to/model.zip" --episodes 20 \\
        --out benchmarks/results/lane_keeping.md
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from edsac_envs.core import OFF_ROAD

from sb3_edsac.harness.evaluation.metrics import EpisodeTrace
from sb3_edsac.harness.evaluation.protocol import EvalConfig, evaluate_policy_protocol

RIGHT_MARGIN_M = 0.5
"""An offset more than this far right of the lane centre (m) leaves less than ~0.45 m to the edge in lane 0."""


def lane0_stats(traces: list[EpisodeTrace]) -> dict[str, float]:
    """Lateral statistics of the steps in lane 0 (the rightmost), over all episodes.

    :param traces: protocol episodes (``d_center`` in m, + left; ``lane`` 0 = rightmost)
    :return: ``lane0_pct`` (share of all steps, %), ``offset_median_m``, ``offset_p5_m``, ``right_pct`` (share of
        lane-0 steps with offset < -``RIGHT_MARGIN_M``, %), ``episodes``, ``off_road`` (episodes ending off the
        road); NaN where no step is in lane 0
    """
    offsets, steps = [], 0
    for trace in traces:
        lane = np.asarray(trace.data["lane"])
        d_center = np.asarray(trace.data["d_center"], dtype=float)
        steps += len(lane)
        here = d_center[lane == 0]
        if here.size:
            offsets.append(here)
    out = {"episodes": float(len(traces)), "off_road": float(sum(t.failure == OFF_ROAD for t in traces))}
    if not offsets:
        return {
            **out,
            **dict.fromkeys(("lane0_pct", "offset_median_m", "offset_p5_m", "right_pct"), np.nan),
        }
    all_off = np.concatenate(offsets)
    return {
        **out,
        "lane0_pct": 100.0 * all_off.size / max(steps, 1),
        "offset_median_m": float(np.median(all_off)),
        "offset_p5_m": float(np.percentile(all_off, 5)),
        "right_pct": 100.0 * float(np.mean(all_off < -RIGHT_MARGIN_M)),
    }


def measure(name: str, spec: str, episodes: int, seed: int = 0) -> dict[str, Any]:
    """The protocol's episodes for one policy (``spec``: a zip path or a builtin name), and :func:`lane0_stats`."""
    config = EvalConfig(n_episodes=episodes, seed=seed, snapshot_episodes=0)
    result = evaluate_policy_protocol(spec, config, name=name)
    return {"policy": name, **lane0_stats(result.traces)}


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`measure` rows."""
    head = [
        "policy",
        "episodes",
        "off road",
        "time in lane 0 (%)",
        "offset median (m, + left)",
        "offset p5 (m)",
        f"lane-0 time > {RIGHT_MARGIN_M} m right of centre (%)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append(
            f"| {r['policy']} | {r['episodes']:.0f} | {r['off_road']:.0f} | {r['lane0_pct']:.0f} "
            f"| {r['offset_median_m']:+.2f} | {r['offset_p5_m']:+.2f} | {r['right_pct']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", action="append", required=True, help="NAME=SPEC (a .zip path or a builtin: idm, ...)")
    parser.add_argument("--episodes", type=int, default=20, help="protocol episodes per policy (seeds 0 .. N-1)")
    parser.add_argument("--out", type=Path, default=None, help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    rows = []
    for item in args.policy:
        name, sep, spec = item.partition("=")
        if not sep or not name or not spec:
            raise SystemExit(f"--policy {item!r}: expected NAME=SPEC")
        rows.append(measure(name, spec, args.episodes))
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    text = table(rows)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
