"""Steering disturbances: the paper's Experiment 2 (Sec. V, Fig. 11) in simulation.

On the real vehicle a tester turned the steering wheel to -50 deg (and -35 deg) by hand, held it for about a second and
let go; the policy then had to bring the car back to the lane centre. :class:`SteeringDisturbance` does the same
through the action interface: during ``[start_s, start_s + duration_s)`` the policy's steering increment is replaced by
``clip(xi_target - xi, -pi/9, pi/9)`` (the wheel is driven to the target as fast as the action bound allows, 20 deg
per 0.1 s step, then held), the policy keeps its longitudinal command, and afterwards the policy's action passes
unchanged. With ``hold_speed_kmh`` (set as the env's ``speed_hold_kmh``) the longitudinal command is replaced on every
step by a proportional speed controller (the paper's real-vehicle test: lateral control only, at 20 km/h), so only the
policy's steering is tested. Steps are counted from the reset: step ``k`` is the ``k``-th call of ``step`` (0-based),
so the override covers steps ``round(start_s / dt)`` .. ``round((start_s + duration_s) / dt) - 1``.

:func:`disturbance_metrics` reports the peak deviation from the lane centre the ego was in at the onset, the time
from the release until the ego is back (after that peak) within ``tol`` (0.3 m) of a lane centre and stays there for
``settle_s``, and whether a failure happened.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np

from sb3_edsac.harness.evaluation.metrics import NO_FAILURE, EpisodeTrace

if TYPE_CHECKING:
    from edsac_envs.highway_env import EDSACHighwayEnv

__all__ = ["SteeringDisturbance", "disturbance_metrics"]

_DXI_MAX = math.pi / 9.0  # rad per step, the action bound


def _highway(env: gym.Env) -> EDSACHighwayEnv:
    """The innermost env: the documented edsac/Highway-v0 or edsac/SumoHighway-v0 (SumoHighwayEnv subclasses it)."""
    return cast("EDSACHighwayEnv", env.unwrapped)  # not checked at run time: any env with config and task works


class SteeringDisturbance(gym.Wrapper):
    """Override the steering of the wrapped highway env for a time interval (see the module docstring).

    ``info["disturbance"]`` is True on the overridden steps; ``info["policy_action"]`` holds what the policy asked for.

    :param env: an ``edsac/Highway-v0`` / ``edsac/SumoHighway-v0`` env (or a wrapper of one) in policy-driver mode
    :param angle_deg: steering-wheel angle held during the disturbance (deg; negative = to the right)
    :param start_s: onset, time after the reset (s)
    :param duration_s: how long the wheel is held (s)
    :param hold_speed_kmh: replace the policy's acceleration command on every step by a speed hold at this speed
        (km/h; ``None``: the policy drives longitudinally too)
    """

    angle: float
    start_step: int
    end_step: int

    def __init__(
        self,
        env: gym.Env,
        angle_deg: float = -50.0,
        start_s: float = 5.0,
        duration_s: float = 1.0,
        hold_speed_kmh: float | None = None,
    ) -> None:
        super().__init__(env)
        if hold_speed_kmh is not None and not (math.isfinite(hold_speed_kmh) and hold_speed_kmh > 0):
            raise ValueError(f"hold_speed_kmh must be a positive speed (km/h) or None, got {hold_speed_kmh}")
        if duration_s <= 0 or start_s < 0:
            raise ValueError(f"need start_s >= 0 and duration_s > 0, got start_s={start_s}, duration_s={duration_s}")
        if not math.isfinite(angle_deg):
            raise ValueError(f"angle_deg must be finite, got {angle_deg}")
        cfg = _highway(env).config
        if cfg.get("sumo", {}).get("ego_driver", "policy") == "sumo":
            raise ValueError(
                "SteeringDisturbance needs the env in policy-driver mode (sumo.ego_driver='sumo' ignores actions)"
            )
        self.dt = 1.0 / float(cfg["policy_frequency"])
        self.angle = math.radians(float(angle_deg))
        self.angle_deg = float(angle_deg)
        self.start_s, self.duration_s = float(start_s), float(duration_s)
        if hold_speed_kmh is not None:  # the env's own lateral-only mode: its speed hold replaces acc_x_exp every step
            _highway(env).configure({"speed_hold_kmh": float(hold_speed_kmh)})
        self.start_step = round(start_s / self.dt)
        self.end_step = round((start_s + duration_s) / self.dt)
        self._k = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self._k = 0
        obs, info = self.env.reset(**kwargs)
        info["disturbance"] = False
        return obs, info

    def active(self, step: int | None = None) -> bool:
        """Whether step ``step`` (default: the next one) is overridden."""
        k = self._k if step is None else step
        return self.start_step <= k < self.end_step

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        policy_action = np.asarray(action, dtype=np.float32).reshape(-1).copy()
        applied = policy_action.copy()
        on = self.active()
        ego = _highway(self.env).task.ego
        if on:
            applied[0] = float(np.clip(self.angle - float(ego.xi), -_DXI_MAX, _DXI_MAX))
        self._k += 1
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info["disturbance"] = on
        info["policy_action"] = policy_action
        return obs, reward, terminated, truncated, info


def disturbance_metrics(trace: EpisodeTrace, tol: float = 0.3, settle_s: float = 1.0) -> dict[str, Any]:
    """Peak lateral deviation, time to return within ``tol`` of a lane centre, failure.

    :param trace: an episode with ``trace.disturbance = (first_step, end_step)`` (action steps; trace index = step + 1
        is the state after that step)
    :param tol: lane-centre tolerance (m)
    :param settle_s: the ego must stay within ``tol`` this long (s) to count as returned (or until the episode ends)
    :return: ``peak_deviation_m`` (max |d - centre of the onset lane| from the onset on), ``return_time_s`` (from the
        release; NaN if it never returned), ``returned_lane`` (lane at the return, -1 if none), ``onset_lane``,
        ``failure`` (type or "none"), ``failed`` (bool), ``reached`` (False if the episode ended before the onset:
        then nothing else is measured)
    """
    if trace.disturbance is None:
        raise ValueError("trace has no disturbance window")
    first, end = trace.disturbance
    d = trace.data
    n = len(trace)
    out: dict[str, Any] = {
        "reached": first < n - 1,
        "onset_lane": -1,
        "peak_deviation_m": float("nan"),
        "return_time_s": float("nan"),
        "returned_lane": -1,
        "failure": trace.failure or NO_FAILURE,
        "failed": trace.failure is not None,
    }
    if not out["reached"]:  # the episode ended before the first overridden step
        return out
    onset = first  # trace index of the state at the onset (before the first overridden step)
    onset_lane = int(d["lane"][onset])
    dev = np.abs(d["d"][onset:] - trace.lane_centers[onset_lane])
    out["onset_lane"], out["peak_deviation_m"] = onset_lane, float(np.nanmax(dev))
    release = end  # trace index of the state right after the last overridden step
    if release >= n:
        return out
    # "Back" means after the largest deviation: a car still near its lane centre at the release that drifts away
    # afterwards (the wheel is released at the held angle) has not come back yet at the release.
    search = max(release, onset + int(np.nanargmax(dev)))
    inside = np.abs(d["d_center"][search:]) <= tol
    hold = max(round(settle_s / trace.dt), 1)
    # first index j with inside[j : j + hold] all True (or all True until the end of the episode)
    csum = np.concatenate([[0], np.cumsum(~inside)])
    m = inside.size
    j = np.arange(m)
    stop = np.minimum(j + hold, m)
    ok = (csum[stop] - csum[j] == 0) & inside
    if trace.failure is not None:
        ok &= stop < m  # a failure at the end: settling must complete before it
    if ok.any():
        first_ok = int(np.flatnonzero(ok)[0]) + search - release
        out["return_time_s"] = first_ok * trace.dt
        out["returned_lane"] = int(d["lane"][release + first_ok])
    return out
