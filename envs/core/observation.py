"""Observation layout, scaling constants and gymnasium spaces (docs/task.md; paper Table I).

Per surrounding vehicle (``VEHICLE_FEATURES``, d1 = 6), in the ego's road-aligned (Frenet) frame:
``D_long = s_other - s_ego`` and ``D_lat = d_other - d_ego`` (m; positive = ahead / to the left; arc length along the
reference line), ``v_other - v_ego`` (m/s, scalar speeds), ``Phi_other`` (its heading minus the road heading at its
position, rad), ``L_other``, ``W_other`` (m). Rows are ordered nearest first (Euclidean distance from the sensor
origin); padded rows are all zeros with mask 0.

Ego / road vector (``EGO_FEATURES``, d2 = 20) in exactly the paper's order (docs/task.md).

Scaling (``normalize_observation=True``, the default): each feature is divided by the constant in
``VEHICLE_SCALE`` / ``EGO_SCALE``, chosen so the decision-relevant differences are of order one: D_long by 50 m
(``DISTANCE_SCALE``), D_lat by the lane width 3.75 m (``LATERAL_SCALE``: one lane of offset = 1.0, so same-lane cars and
neighbours are far apart in the input), t_lanekeep by the 3 s lane-keeping rule and clipped at ``T_LANEKEEP_CLIP`` (6 s
-> 2.0; the decision point 3 s -> 1.0, and the feature stays bounded). Consumers that need physical rows (distances,
a virtual vehicle) multiply by ``VEHICLE_SCALE``. ``normalize_observation=False`` returns physical units, unclipped.

Modes: ``"dict"`` gives ``Dict(vehicles=(N_max, 6), mask=(N_max,), ego=(20,))`` (float32), and
``"sequence"`` gives ``Dict(vehicles=Sequence(Box(6,), stack=True), ego=Box(20,))``: the vehicles entry is then an
``(M, 6)`` float32 array with M = the number of observed vehicles (may be 0).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

VEHICLE_FEATURES: tuple[str, ...] = ("D_long", "D_lat", "dv", "Phi_other", "L_other", "W_other")
EGO_FEATURES: tuple[str, ...] = (
    "v_ego",
    "v_y",
    "yaw_rate",
    "Phi_ego",
    "xi",
    "acc_x",
    "acc_y",
    "D_center",
    "D_left",
    "D_right",
    "N_lane",
    "v_upper_minus_v_ego",
    "v_ego_minus_v_lower",
    "t_lanekeep",
    "M",
    "Phi_10",
    "Phi_20",
    "Phi_30",
    "Phi_40",
    "Phi_50",
)
LOOKAHEAD_M: tuple[float, ...] = (10.0, 20.0, 30.0, 40.0, 50.0)
_T_LANEKEEP = EGO_FEATURES.index("t_lanekeep")

DISTANCE_SCALE = 50.0  # m, divisor of D_long
LATERAL_SCALE = 3.75  # m, divisor of D_lat: the lane width (one lane of offset = 1.0)
SPEED_SCALE = 120.0 / 3.6  # m/s (v_max)
T_LANEKEEP_SCALE = 3.0  # s, divisor of t_lanekeep: the paper's lane-keeping rule (3 s -> 1.0)
T_LANEKEEP_CLIP = 6.0  # s, t_lanekeep is clipped here before scaling (the observation saturates at 2.0)
VEHICLE_SCALE = np.array([DISTANCE_SCALE, LATERAL_SCALE, 10.0, 0.1, 10.0, 2.5], dtype=np.float32)
"""Divisors of the vehicle features: m, m, m/s, rad, m, m."""
EGO_SCALE = np.array(
    [SPEED_SCALE, 1.0, 0.1, 0.1, math.pi, 2.0, 2.0, 1.875, 7.5, 7.5, 3.0, 10.0, 10.0, T_LANEKEEP_SCALE, 20.0] + [0.05] * 5,
    dtype=np.float32,
)
"""Divisors of the ego features, in ``EGO_FEATURES`` order (m/s, m/s, rad/s, rad, rad, m/s^2, m/s^2, m, m, m, -, m/s,
m/s, s, -, rad x 5)."""


def observation_space(mode: str, n_max: int) -> spaces.Dict:
    """The gymnasium space for ``mode`` in {"dict", "sequence"} with at most ``n_max`` vehicle rows."""
    ego = spaces.Box(-np.inf, np.inf, (len(EGO_FEATURES),), np.float32)
    if mode == "dict":
        return spaces.Dict(
            {
                "vehicles": spaces.Box(-np.inf, np.inf, (n_max, len(VEHICLE_FEATURES)), np.float32),
                "mask": spaces.Box(0.0, 1.0, (n_max,), np.float32),
                "ego": ego,
            }
        )
    if mode == "sequence":
        return spaces.Dict(
            {
                "vehicles": spaces.Sequence(spaces.Box(-np.inf, np.inf, (len(VEHICLE_FEATURES),), np.float32), stack=True),
                "ego": ego,
            }
        )
    raise ValueError(f"observation_mode must be 'dict' or 'sequence', got {mode!r}")


def pack_observation(vehicles: np.ndarray, ego: np.ndarray, mode: str, n_max: int, normalize: bool) -> dict[str, np.ndarray]:
    """Build the observation dict from physical ``vehicles`` (M, 6) (M <= n_max, nearest first) and ``ego`` (20,)."""
    m = vehicles.shape[0]
    if normalize:
        vehicles = vehicles / VEHICLE_SCALE
        ego = ego / EGO_SCALE
        ego[_T_LANEKEEP] = min(float(ego[_T_LANEKEEP]), T_LANEKEEP_CLIP / T_LANEKEEP_SCALE)
    ego32 = ego.astype(np.float32)
    if mode == "sequence":
        return {"vehicles": vehicles.astype(np.float32).reshape(m, len(VEHICLE_FEATURES)), "ego": ego32}
    out = np.zeros((n_max, len(VEHICLE_FEATURES)), dtype=np.float32)
    out[:m] = vehicles
    mask = np.zeros(n_max, dtype=np.float32)
    mask[:m] = 1.0
    return {"vehicles": out, "mask": mask, "ego": ego32}
