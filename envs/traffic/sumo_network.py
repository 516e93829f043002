"""SUMO network, vehicle types and routes generated from the task's road, cached on disk by content hash.

The road's reference line (a polyline in the world frame) becomes one chain of SUMO edges written as plain XML and
converted with ``netconvert`` (docs/library_facts.md, SUMO):

- ``spreadType="center"``: the edge shape *is* the reference line, so lane centres sit at
  ``d = (i - (n_lanes - 1) / 2) * lane_width`` (-5.625, -1.875, +1.875, +5.625 m for 4 x 3.75 m, lane 0 rightmost),
  exactly the task core's Frenet frame;
- per-lane ``speed`` = the lane's upper limit;
- SUMO has no minimum lane speed (eclipse-sumo/sumo#15055): it is emulated with vehicle-class permissions. A vehicle
  whose desired speed on lane ``j`` is below that lane's minimum gets the class ``SLOW_CLASSES[k]`` (``k`` = highest
  lane it may use) before insertion, and lane ``j`` disallows every ``SLOW_CLASSES[k]`` with ``k < j``; trucks are
  disallowed above ``truck_max_lane``.

The edge chain is cut into edges of about ``edge_length`` metres so that vehicles can be inserted anywhere along the
road (``departPos`` is relative to a route's first edge; there is one route per start edge). Everything written to
disk lives in ``<cache_dir>/<sha256 of the content>/`` and is built once (atomically: in a temporary folder renamed
into place, so parallel workers never see half-written files and never leave temporary files behind).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.metadata import version

import numpy as np

from .sumo_session import SumoPaths

__all__ = [
    "DEFAULT_VEHICLE_TYPES",
    "SLOW_CLASSES",
    "EgoTypeSpec",
    "NetworkSpec",
    "SumoNetwork",
    "VehicleTypeSpec",
    "build_network",
    "default_cache_dir",
]

#: Spare SUMO vehicle classes used to emulate lane minimum speeds: ``SLOW_CLASSES[k]`` may use lanes ``0..k`` only.
SLOW_CLASSES: tuple[str, ...] = ("hov", "custom1", "custom2", "evehicle", "taxi")


@dataclass(frozen=True)
class VehicleTypeSpec:
    """One SUMO vehicle type of the traffic mix (Krauss car-following, SL2015 lane changing).

    :param id: SUMO vType id
    :param vclass: SUMO vehicle class (``passenger``, ``truck``, ``motorcycle``)
    :param length: body length (m)
    :param width: body width (m)
    :param max_speed: vehicle top speed (m/s)
    :param accel: maximum acceleration (m/s^2)
    :param decel: comfortable deceleration (m/s^2)
    :param emergency_decel: physical deceleration limit (m/s^2)
    :param sigma: Krauss driver imperfection in [0, 1]
    :param tau: desired time headway (s)
    :param min_gap: standstill gap (m)
    """

    id: str
    vclass: str
    length: float
    width: float
    max_speed: float
    accel: float
    decel: float
    emergency_decel: float
    sigma: float
    tau: float
    min_gap: float = 2.5


DEFAULT_VEHICLE_TYPES: tuple[VehicleTypeSpec, ...] = (
    VehicleTypeSpec("car_small", "passenger", 3.9, 1.68, 50.0, 2.8, 4.5, 9.0, 0.5, 1.0),
    VehicleTypeSpec("car_medium", "passenger", 4.6, 1.83, 55.0, 2.6, 4.5, 9.0, 0.5, 1.0),
    VehicleTypeSpec("car_large", "passenger", 5.2, 1.98, 50.0, 2.2, 4.5, 9.0, 0.5, 1.1),
    VehicleTypeSpec("truck", "truck", 13.0, 2.48, 25.0, 1.0, 4.0, 7.0, 0.4, 1.5, 3.0),
    VehicleTypeSpec("motorcycle", "motorcycle", 2.15, 0.8, 55.0, 4.0, 7.0, 10.0, 0.5, 0.9),
)
"""The traffic mix in ``edsac_envs.traffic.population.VEHICLE_TYPES`` order (ids equal), Krauss/SL2015 behaviour as in
docs/library_facts.md (SUMO vehicle types). Sizes here are the means of the numpy backend's ranges; the SUMO backend sets
each vehicle's own length, width and top speed (its preferred speed) at insertion."""


@dataclass(frozen=True)
class EgoTypeSpec:
    """The ego's SUMO type: its size, and the SUMO-driver behaviour (Krauss + SL2015, no dawdling, speedFactor 1).

    :param length: ego body length (m)
    :param width: ego body width (m)
    :param max_speed: top speed (m/s)
    :param accel: maximum acceleration when SUMO drives it (m/s^2)
    :param decel: comfortable deceleration when SUMO drives it (m/s^2)
    :param tau: desired time headway when SUMO drives it (s)
    """

    length: float = 4.8
    width: float = 1.85
    max_speed: float = 50.0
    accel: float = 2.0
    decel: float = 4.0
    tau: float = 1.0


@dataclass(frozen=True)
class NetworkSpec:
    """What the network is built from.

    :param points: reference line, ``(N, 2)`` world x, y (m), sampled densely (<= 10 m apart)
    :param lane_width: lane width (m)
    :param lane_speed_max: upper speed limit per lane, lane 0 rightmost (m/s)
    :param lane_speed_min: lower speed limit per lane (m/s), emulated with permissions
    :param truck_max_lane: highest lane index trucks may use
    :param edge_length: approximate edge length (m); insertion positions are relative to edges
    """

    points: np.ndarray
    lane_width: float
    lane_speed_max: tuple[float, ...]
    lane_speed_min: tuple[float, ...]
    truck_max_lane: int = 1
    edge_length: float = 500.0

    @property
    def n_lanes(self) -> int:
        """Number of lanes."""
        return len(self.lane_speed_max)


@dataclass
class SumoNetwork:
    """A built network and its geometry tables.

    :param net_file: path of the ``.net.xml``
    :param routes_file: path of the ``.rou.xml`` with the vTypes and one route per start edge
    :param digest: content hash (the cache folder's name)
    :param edge_ids: edge ids in driving order
    :param edge_s0: arc length of each edge's start along the reference line (m), plus the road length at the end
    :param lane_scale: ``(n_edges, n_lanes)`` SUMO lane length / reference-line length of the edge (curvature)
    :param type_ids: vType ids of the traffic mix, index = ``TrafficState.kind``
    :param type_length: body length per type (m)
    :param type_width: body width per type (m)
    :param type_max_speed: top speed per type (m/s)
    """

    net_file: str
    routes_file: str
    digest: str
    edge_ids: list[str]
    edge_s0: np.ndarray
    lane_scale: np.ndarray
    type_ids: list[str]
    type_length: np.ndarray
    type_width: np.ndarray
    type_max_speed: np.ndarray
    slow_classes: tuple[str, ...] = field(default=SLOW_CLASSES)

    def locate(self, s: np.ndarray, lane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map arc lengths along the reference line to (edge index, lane position on that edge's lane).

        :param s: arc lengths (m)
        :param lane: lane index per entry
        :return: edge index per entry and SUMO lane position (m from the lane's start)
        """
        s = np.asarray(s, dtype=np.float64)
        k = np.clip(np.searchsorted(self.edge_s0, s, side="right") - 1, 0, len(self.edge_ids) - 1)
        pos = (s - self.edge_s0[k]) * self.lane_scale[k, np.asarray(lane, dtype=np.int64)]
        return k, np.maximum(pos, 0.0)

    def route_id(self, edge_index: int) -> str:
        """Id of the route that starts on edge ``edge_index`` and runs to the end of the road.

        :param edge_index: index of the first edge
        """
        return f"r{int(edge_index)}"


def default_cache_dir() -> str:
    """``$EDSAC_SUMO_CACHE``, else ``$XDG_CACHE_HOME/edsac_envs/sumo``, else ``~/.cache/edsac_envs/sumo``."""
    if os.environ.get("EDSAC_SUMO_CACHE"):
        return os.environ["EDSAC_SUMO_CACHE"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "edsac_envs", "sumo")


def _cuts(points: np.ndarray, edge_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the polyline points where edges start/end, and the arc length of every point.

    :param points: reference line (N, 2) (m)
    :param edge_length: approximate edge length (m)
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n_edges = max(1, round(s[-1] / edge_length))
    targets = np.linspace(0.0, s[-1], n_edges + 1)
    idx = np.unique(np.clip(np.searchsorted(s, targets), 0, len(s) - 1))
    idx[0], idx[-1] = 0, len(s) - 1
    idx = np.unique(idx)
    return idx, s


def _fmt(points: np.ndarray) -> str:
    """SUMO's shape string ``x,y x,y ...`` (mm precision).

    :param points: (N, 2) points (m)
    """
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in points)


def _plain_xml(spec: NetworkSpec) -> tuple[str, str, np.ndarray]:
    """Nodes and edges files (plain XML) and each edge's start arc length.

    :param spec: what the network is built from
    """
    pts = np.asarray(spec.points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ValueError(f"reference points must have shape (N>=2, 2), got {pts.shape}")
    idx, s = _cuts(pts, spec.edge_length)
    nodes = ["<nodes>"]
    nodes += [f'    <node id="n{k}" x="{pts[i, 0]:.3f}" y="{pts[i, 1]:.3f}" type="priority"/>' for k, i in enumerate(idx)]
    nodes.append("</nodes>")
    n = spec.n_lanes
    lanes = []
    for j in range(n):
        banned = [c for k, c in enumerate(SLOW_CLASSES[: n - 1]) if k < j]
        if j > spec.truck_max_lane:
            banned += ["truck", "trailer", "bus", "coach"]
        dis = f' disallow="{" ".join(banned)}"' if banned else ""
        lanes.append(f'        <lane index="{j}" speed="{spec.lane_speed_max[j]:.4f}"{dis}/>')
    edges = ["<edges>"]
    for k in range(len(idx) - 1):
        shape = _fmt(pts[idx[k] : idx[k + 1] + 1])
        edges.append(
            f'    <edge id="e{k}" from="n{k}" to="n{k + 1}" priority="10" numLanes="{n}" '
            f'speed="{max(spec.lane_speed_max):.4f}" width="{spec.lane_width:.4f}" spreadType="center" shape="{shape}">'
        )
        edges += lanes
        edges.append("    </edge>")
    edges.append("</edges>")
    return "\n".join(nodes) + "\n", "\n".join(edges) + "\n", s[idx]


def _routes_xml(types: Sequence[VehicleTypeSpec], ego: EgoTypeSpec, n_edges: int) -> str:
    """The routes file: the vehicle types, the ego's type and one route from each edge to the road's end.

    :param types: the traffic's vehicle types
    :param ego: the ego's type
    :param n_edges: number of edges
    """
    out = ["<routes>"]
    for t in types:
        # Desired speeds come per vehicle (maxSpeed = its preferred speed, set at insertion): no speedFactor spread.
        out.append(
            f'    <vType id="{t.id}" vClass="{t.vclass}" length="{t.length}" width="{t.width}" maxSpeed="{t.max_speed}" '
            f'accel="{t.accel}" decel="{t.decel}" emergencyDecel="{t.emergency_decel}" sigma="{t.sigma}" tau="{t.tau}" '
            f'minGap="{t.min_gap}" speedFactor="1" speedDev="0" carFollowModel="Krauss" laneChangeModel="SL2015" '
            'latAlignment="center"/>'
        )
    # speedDev="0" matters: a bare speedFactor="1" still inherits the passenger class's 0.1 spread (docs/library_facts.md).
    out.append(
        f'    <vType id="ego" vClass="passenger" length="{ego.length}" width="{ego.width}" maxSpeed="{ego.max_speed}" '
        f'accel="{ego.accel}" decel="{ego.decel}" emergencyDecel="9" sigma="0" tau="{ego.tau}" speedFactor="1" speedDev="0" '
        'carFollowModel="Krauss" laneChangeModel="SL2015" latAlignment="center" color="1,0,0"/>'
    )
    for k in range(n_edges):
        out.append(f'    <route id="r{k}" edges="{" ".join(f"e{j}" for j in range(k, n_edges))}"/>')
    out.append("</routes>")
    return "\n".join(out) + "\n"


_NETCONVERT_ARGS = (
    "--no-turnarounds",
    "true",
    "--offset.disable-normalization",
    "true",
    "--geometry.min-radius",
    "100",
    "--precision",
    "3",
    "--no-warnings",
    "true",
)


def _lane_lengths(net_file: str, n_edges: int, n_lanes: int) -> np.ndarray:
    """Length of every lane (n_edges, n_lanes) (m), read from the built network.

    :param net_file: the built ``.net.xml``
    :param n_edges: number of edges
    :param n_lanes: lanes per edge
    """
    lengths = np.zeros((n_edges, n_lanes))
    for _, el in ET.iterparse(net_file):
        if el.tag == "lane":
            lid = el.get("id", "")
            if lid.startswith("e"):
                edge, lane = lid[1:].rsplit("_", 1)
                lengths[int(edge), int(lane)] = float(el.get("length", "nan"))
    return lengths


def build_network(
    spec: NetworkSpec,
    paths: SumoPaths,
    types: Sequence[VehicleTypeSpec] = DEFAULT_VEHICLE_TYPES,
    ego: EgoTypeSpec | None = None,
    cache_dir: str | None = None,
) -> SumoNetwork:
    """Build (or fetch from the cache) the SUMO network, types and routes for ``spec``.

    :param spec: road description
    :param paths: SUMO binaries (``netconvert``)
    :param types: the traffic vehicle types
    :param ego: the ego type (size and SUMO-driver behaviour)
    :param cache_dir: cache root; ``None`` = :func:`default_cache_dir`
    :return: the network files and geometry tables
    :raises RuntimeError: if netconvert fails (its stderr is included)
    """
    ego = ego or EgoTypeSpec()
    nod, edg, edge_s0 = _plain_xml(spec)
    n_edges = len(edge_s0) - 1
    rou = _routes_xml(types, ego, n_edges)
    digest = hashlib.sha256(
        json.dumps({"nod": nod, "edg": edg, "rou": rou, "args": _NETCONVERT_ARGS, "sumo": _sumo_version()}).encode()
    ).hexdigest()[:20]
    root = cache_dir or default_cache_dir()
    final = os.path.join(root, digest)
    net_file, rou_file = os.path.join(final, "road.net.xml"), os.path.join(final, "types.rou.xml")
    if not (os.path.isfile(net_file) and os.path.isfile(rou_file)):
        os.makedirs(root, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=".build-", dir=root)
        try:
            with open(os.path.join(tmp, "road.nod.xml"), "w") as f:
                f.write(nod)
            with open(os.path.join(tmp, "road.edg.xml"), "w") as f:
                f.write(edg)
            with open(os.path.join(tmp, "types.rou.xml"), "w") as f:
                f.write(rou)
            cmd = [
                paths.netconvert,
                "-n",
                os.path.join(tmp, "road.nod.xml"),
                "-e",
                os.path.join(tmp, "road.edg.xml"),
                "-o",
                os.path.join(tmp, "road.net.xml"),
                *_NETCONVERT_ARGS,
            ]
            env = {**os.environ, "SUMO_HOME": paths.sumo_home}
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
            if res.returncode != 0:
                raise RuntimeError(f"netconvert failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
            try:
                os.rename(tmp, final)  # atomic; fails if a parallel worker got there first
            except OSError:
                if not os.path.isfile(net_file):
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    lengths = _lane_lengths(net_file, n_edges, spec.n_lanes)
    ref = np.diff(edge_s0)[:, None]
    return SumoNetwork(
        net_file=net_file,
        routes_file=rou_file,
        digest=digest,
        edge_ids=[f"e{k}" for k in range(n_edges)],
        edge_s0=edge_s0,
        lane_scale=lengths / ref,
        type_ids=[t.id for t in types],
        type_length=np.array([t.length for t in types]),
        type_width=np.array([t.width for t in types]),
        type_max_speed=np.array([t.max_speed for t in types]),
    )


def _sumo_version() -> str:
    """The installed eclipse-sumo wheel's version (part of the network cache key), ``"unknown"`` without the wheel."""
    try:
        return version("eclipse-sumo")
    except Exception:  # pragma: no cover - not a wheel install
        return "unknown"
