"""The paper's reward terms and failure checks (docs/task.md; paper Sec. IV-B, eq. (reward_function)).

All functions take physical units (m, m/s, rad, m/s^2) and are vectorised over the surrounding vehicles.
sgn(a) is the paper's step function: 1 if a >= 0 else 0.

Interpretations where the paper is silent (documented, see also ``DrivingTask``):

* R_safe sums over the vehicles of the observation set X (the observed ones, at most N_max, nearest first), using
  their *true* (noise-free) features: the reward is the designer's evaluation, the noise models perception.
  ``safe_vehicles="all"`` sums over every simulated vehicle instead.
* The divisions by v_ego (close ahead) and v_other (close behind) use max(v, ``speed_floor`` = 1 m/s) so a stopped
  vehicle gives no division by zero.
* D_left / D_right are measured from the ego's outermost body corner on that side to the road edge (so they are
  negative exactly when the ego is off the road); D_center is the signed offset of the ego centre from its lane centre.
* v_upper / v_lower are the limits of the lane the ego's centre is in.
"""

from __future__ import annotations

import math

import numpy as np


def sgn(a: np.ndarray | float) -> np.ndarray:
    """The paper's sgn: 1.0 where a >= 0, else 0.0."""
    return (np.asarray(a) >= 0).astype(np.float64)


def r_speed(v_ego: float, v_max: float) -> float:
    """R_speed = -0.6 (v_max - v_ego)^2 (m/s)."""
    return -0.6 * (v_max - v_ego) ** 2


def r_smooth(
    acc_x: float, acc_x_exp: float, xi_exp: float, dxi: float, phi_ego: float, v_y: float, yaw_rate: float, acc_y: float
) -> float:
    """R_smooth = -acc_x^2 - 5 (acc_x_exp - acc_x)^2 - 80 xi_exp^2 - 300 dxi^2 - 500 Phi^2 - 30 v_y^2 - 500 w^2 - acc_y^2."""
    return (
        -(acc_x**2)
        - 5.0 * (acc_x_exp - acc_x) ** 2
        - 80.0 * xi_exp**2
        - 300.0 * dxi**2
        - 500.0 * phi_ego**2
        - 30.0 * v_y**2
        - 500.0 * yaw_rate**2
        - acc_y**2
    )


def r_rule(d_center: float, d_left: float, d_right: float, v_ego: float, v_lower: float, v_upper: float) -> float:
    """R_rule = -10 D_center^2 - 40 (1 - tanh(4 min(D_left, D_right))) - overspeed^2 - underspeed^2 (only when violated)."""
    over = v_ego - v_upper
    under = v_lower - v_ego
    # Scalars: plain math (sgn(a) a^2 = a^2 where a >= 0, else 0); numpy's per-call cost dominates otherwise.
    return float(
        -10.0 * d_center**2
        - 40.0 * (1.0 - math.tanh(4.0 * min(d_left, d_right)))
        - (over**2 if over >= 0 else 0.0)
        - (under**2 if under >= 0 else 0.0)
    )


def r_safe(
    d_long: np.ndarray,
    d_lat: np.ndarray,
    v_other: np.ndarray,
    l_other: np.ndarray,
    w_other: np.ndarray,
    v_ego: float,
    l_ego: float,
    w_ego: float,
    speed_floor: float = 1.0,
) -> float:
    """R_safe = 70 - 40 sum(close ahead) - 25 sum(close behind) - 40 sum(close beside) (docs/task.md).

    :param d_long: longitudinal distances D_long (m), shape (k,)
    :param d_lat: lateral distances D_lat (m)
    :param v_other: the other vehicles' speeds (m/s)
    :param l_other: their lengths (m)
    :param w_other: their widths (m)
    :param v_ego: ego speed (m/s)
    :param l_ego: ego length (m)
    :param w_ego: ego width (m)
    :param speed_floor: lower bound on the speeds used as divisors (m/s)
    """
    k = d_long.shape[0]
    if k == 0:
        return 70.0
    lat_gap = np.abs(d_lat) - 0.5 * (w_other + w_ego)
    long_gap = np.abs(d_long) - 0.5 * (l_other + l_ego)
    # The three tanh arguments in one (3, k) array and the sgn factors as boolean weights: one tanh, one dot product
    # (a handful of numpy calls instead of ~25 on k <= N_max rows).
    arg = np.empty((3, k))
    np.divide(long_gap, max(v_ego, speed_floor), out=arg[0])
    np.divide(long_gap, np.maximum(v_other, speed_floor), out=arg[1])
    np.multiply(lat_gap, 1.5, out=arg[2])
    weight = np.empty((3, k))
    same_corridor = lat_gap <= 0.0  # sgn(-lat_gap)
    np.multiply(same_corridor & (d_long >= 0.0), 40.0, out=weight[0])  # sgn(d_long): ahead
    np.multiply(same_corridor & (d_long <= 0.0), 25.0, out=weight[1])  # sgn(-d_long): behind
    np.multiply(long_gap <= 0.0, 40.0, out=weight[2])  # sgn(-long_gap): beside
    return float(70.0 - np.vdot(weight, 1.0 - np.tanh(arg)))
