"""IDM car following and MOBIL lane changing as vectorised numpy formulas: the one implementation of both models.

Used by the numpy traffic backend (``edsac_envs.traffic.idm_mobil``, every vehicle at once), by the initial placement
of the ego (``edsac_envs.traffic.placement.fit_ego``, IDM's desired gap) and by the rule-based ego driver
(``edsac_envs.drivers.IDMMobilDriver``), so the three cannot drift apart. The functions are pure: parameters come in as
arguments (:class:`IDMParameters`, the ``traffic.idm`` / ``traffic.mobil`` config sections of :func:`default_idm_config`
and :func:`default_mobil_config`).

* **IDM** (Treiber et al. 2000) in highway-env's form (``IDMVehicle.acceleration``), generalised to mixed lengths:
  ``a = A (1 - (v / v0)^delta) - A (d* / d)^2`` with ``d`` the centre distance along the road and the desired centre
  distance ``d* = s0 + (L_self + L_front) / 2 + v T + v dv / (2 sqrt(A B))``; with two 5 m cars and s0 = 5 m this *is*
  highway-env's IDM (DISTANCE_WANTED = 10 m).
* **MOBIL** (Kesting et al. 2007): the incentive of a lane change is ``a_new - a_old + p (follower gains)``; a change
  is made when the incentive (plus a keep-right bias for moves to the right) exceeds a threshold and the new
  follower's acceleration stays above ``-max_braking_imposed``.

Units: m, s, m/s, m/s^2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple, overload

import numpy as np

__all__ = [
    "IDMParameters",
    "default_idm_config",
    "default_mobil_config",
    "idm_acceleration",
    "idm_desired_gap",
    "idm_free_acceleration",
    "mobil_incentive",
    "mobil_safe",
]


def default_idm_config() -> dict[str, Any]:
    """The ``traffic.idm`` config section: IDM parameters of the numpy backend's traffic (units in comments)."""
    return {
        "acc_max": 3.0,  # m/s^2 (highway-env COMFORT_ACC_MAX)
        "decel_comfort": 5.0,  # m/s^2 (-COMFORT_ACC_MIN)
        "time_gap": 1.0,  # s
        "jam_distance": 5.0,  # m bumper to bumper
        "delta": 4.0,
        "acc_limit": 6.0,  # m/s^2 (highway-env ACC_MAX)
    }


def default_mobil_config() -> dict[str, Any]:
    """The ``traffic.mobil`` config section: MOBIL parameters of the numpy backend's traffic (units in comments)."""
    return {
        "enabled": True,
        "politeness": 0.0,
        "min_acc_gain": 0.2,  # m/s^2
        "max_braking_imposed": 2.0,  # m/s^2
        "keep_right_bias": 0.1,  # m/s^2
        "decision_period": 1.0,  # s
    }


class IDMParameters(NamedTuple):
    """The IDM parameters in the argument order of :func:`idm_acceleration` (``*params`` passes them).

    :param acc_max: maximum acceleration A (m/s^2)
    :param decel_comfort: comfortable deceleration B (m/s^2, positive)
    :param time_gap: desired time gap T (s)
    :param jam_distance: jam distance s0, bumper to bumper (m)
    :param delta: acceleration exponent (dimensionless)
    """

    acc_max: float
    decel_comfort: float
    time_gap: float
    jam_distance: float
    delta: float

    @classmethod
    def from_config(cls, idm: Mapping[str, Any]) -> IDMParameters:
        """The parameters of a ``traffic.idm`` section (see :func:`default_idm_config`).

        :param idm: the section (``acc_max``, ``decel_comfort``, ``time_gap``, ``jam_distance``, ``delta``)
        """
        return cls(
            float(idm["acc_max"]),
            float(idm["decel_comfort"]),
            float(idm["time_gap"]),
            float(idm["jam_distance"]),
            float(idm["delta"]),
        )


def idm_free_acceleration(v: np.ndarray, v0: np.ndarray, acc_max: float, delta: float) -> np.ndarray:
    """The IDM free-road term ``A (1 - (v / v0)^delta)`` (m/s^2).

    :param v: own speeds (m/s; negative ones count as 0)
    :param v0: desired speeds (m/s; floored at 1 mm/s)
    :param acc_max: A (m/s^2)
    :param delta: the exponent (4 takes a faster path)
    """
    ratio = np.maximum(v, 0.0) / np.maximum(v0, 1e-3)
    return acc_max * (1.0 - (np.square(np.square(ratio)) if delta == 4.0 else np.power(ratio, delta)))


def idm_desired_gap(
    v: np.ndarray, dv: np.ndarray, half_lengths: np.ndarray | float, acc_max: float, decel: float, time_gap: float, jam: float
) -> np.ndarray:
    """IDM's desired distance ``d* = s0 + half_lengths + v T + v dv / (2 sqrt(A B))`` (m).

    With ``half_lengths`` = (L_self + L_front) / 2 it is the desired centre distance of :func:`idm_acceleration`; with
    0 it is the desired bumper gap (the placement's safe-gap rule passes ``max(dv, 0)``).

    :param v: own speeds (m/s)
    :param dv: approach rates ``v - v_front`` (m/s)
    :param half_lengths: added length (m)
    :param acc_max: A (m/s^2)
    :param decel: B (m/s^2)
    :param time_gap: T (s)
    :param jam: s0 (m)
    """
    return jam + half_lengths + v * time_gap + v * dv / (2.0 * math.sqrt(acc_max * decel))


def idm_acceleration(
    v: np.ndarray,
    v0: np.ndarray,
    gap_cc: np.ndarray,
    v_front: np.ndarray,
    half_lengths: np.ndarray,
    acc_max: float,
    decel: float,
    time_gap: float,
    jam: float,
    delta: float,
) -> np.ndarray:
    """IDM acceleration (m/s^2), highway-env form, of vehicles behind leaders ``gap_cc`` m ahead (centre to centre).

    ``gap_cc = inf`` means no leader: the interaction term is then exactly 0 and the result the free-road term.

    :param v: own speeds (m/s)
    :param v0: desired speeds (m/s)
    :param gap_cc: centre-to-centre distance to the leader along the road (m; floored at 1 mm); ``np.inf`` for none
    :param v_front: leader speeds (m/s; any finite value where ``gap_cc`` is inf)
    :param half_lengths: (L_self + L_front) / 2 (m)
    :param acc_max: A (m/s^2)
    :param decel: comfortable deceleration B (m/s^2)
    :param time_gap: T (s)
    :param jam: jam distance s0 (m)
    :param delta: the exponent
    """
    free = idm_free_acceleration(v, v0, acc_max, delta)
    d_star = idm_desired_gap(v, v - v_front, half_lengths, acc_max, decel, time_gap, jam)
    return free - acc_max * (d_star / np.maximum(gap_cc, 1e-3)) ** 2


@overload
def mobil_incentive(
    a_self_new: np.ndarray,
    a_self_old: np.ndarray | float,
    a_nf_new: np.ndarray | float,
    a_nf_old: np.ndarray | float,
    a_of_new: np.ndarray | float,
    a_of_old: np.ndarray | float,
    politeness: float,
) -> np.ndarray: ...


@overload
def mobil_incentive(
    a_self_new: float, a_self_old: float, a_nf_new: float, a_nf_old: float, a_of_new: float, a_of_old: float, politeness: float
) -> float: ...


def mobil_incentive(
    a_self_new: np.ndarray | float,
    a_self_old: np.ndarray | float,
    a_nf_new: np.ndarray | float,
    a_nf_old: np.ndarray | float,
    a_of_new: np.ndarray | float,
    a_of_old: np.ndarray | float,
    politeness: float,
) -> np.ndarray | float:
    """MOBIL's incentive ``a_self_new - a_self_old + p (a_nf_new - a_nf_old + a_of_new - a_of_old)`` (m/s^2).

    The caller adds the keep-right bias and compares with the threshold (``min_acc_gain``).

    :param a_self_new: the changer's acceleration in the target lane (m/s^2)
    :param a_self_old: its acceleration in its lane (m/s^2)
    :param a_nf_new: the target lane's follower's acceleration behind the changer (m/s^2; 0 without follower)
    :param a_nf_old: that follower's acceleration now (m/s^2; 0 without follower)
    :param a_of_new: the old lane's follower's acceleration once the changer left (m/s^2; 0 without follower)
    :param a_of_old: that follower's acceleration now (m/s^2; 0 without follower)
    :param politeness: p (dimensionless)
    """
    return a_self_new - a_self_old + politeness * (a_nf_new - a_nf_old + a_of_new - a_of_old)


def mobil_safe(a_nf_new: np.ndarray | float, max_braking_imposed: float) -> np.ndarray:
    """MOBIL's safety criterion: the new follower's acceleration (m/s^2) stays at or above ``-max_braking_imposed``.

    :param a_nf_new: the target lane's follower's acceleration behind the changer (m/s^2; 0 without follower)
    :param max_braking_imposed: the bound (m/s^2, positive)
    :return: bool array (a numpy bool for a scalar)
    """
    return np.logical_not(np.less(a_nf_new, -max_braking_imposed))
