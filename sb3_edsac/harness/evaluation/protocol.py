"""The behaviour-evaluation protocol of the paper's Sec. IV-D: many fixed-seed episodes of 100 s from the right lane.

``evaluate_policy_protocol(policy, EvalConfig(...))`` runs episode ``i`` with ``reset(seed=seed + i,
options={"start_lane": start_lane})``, so every policy starts from the same road position, speed and traffic. Episodes
last ``duration_s`` (``max_episode_steps`` is set to ``duration_s * policy_frequency``) unless a failure ends them
(or the road ends). Per-step quantities come from the task core (:mod:`sb3_edsac.harness.evaluation.metrics`); the result
holds the traces, a per-episode table, a per-lane-change table and optional disturbance results.

One env per call, closed at the end (libsumo allows one SUMO simulation per process). With ``progress`` it reports
``[evaluate] <name>: <done>/<total> episodes, <elapsed> s, ETA <eta> s`` lines (see :func:`evaluate_progress_line`).
"""

from __future__ import annotations

import copy
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids make_env creates)
import gymnasium as gym
import numpy as np
from edsac_envs.highway_env import EDSACHighwayEnv

from sb3_edsac.harness.evaluation.disturbance import SteeringDisturbance, disturbance_metrics
from sb3_edsac.harness.evaluation.metrics import (
    TRACE_FIELDS,
    EpisodeTrace,
    episode_metrics,
    lane_change_events,
    step_quantities,
    traffic_snapshot,
)
from sb3_edsac.harness.evaluation.policies import PolicyAdapter, make_policy

__all__ = [
    "PAPER_TEST_SPEED_KMH",
    "DisturbanceConfig",
    "EvalConfig",
    "EvaluationResult",
    "evaluate_policy_protocol",
    "evaluate_progress_line",
    "make_env",
    "run_episode",
]

#: default seconds between two progress lines of one policy (the first and the last episode always report)
PROGRESS_EVERY_S = 5.0


@dataclass
class EvalConfig:
    """Protocol settings.

    :param env_id: ``edsac/Highway-v0`` or ``edsac/SumoHighway-v0``
    :param n_episodes: episodes per policy (paper: 100)
    :param duration_s: episode length (s; paper: 100)
    :param start_lane: start lane (0 = rightmost, the paper's choice; None = random)
    :param seed: seed of episode 0 (episode i uses seed + i)
    :param env_config: env config overrides (deep-merged by the env)
    :param gap_range: leader / follower search range (m)
    :param lane_change_window_s: window of the before/after lane-change comparison (s; 0 = adjacent steps)
    :param snapshot_every_s: period of traffic snapshots for the trajectory figure (s; 0 = none)
    :param snapshot_episodes: record snapshots in the first this-many episodes
    """

    env_id: str = "edsac/Highway-v0"
    n_episodes: int = 100
    duration_s: float = 100.0
    start_lane: int | None = 0
    seed: int = 0
    env_config: dict[str, Any] = field(default_factory=dict)
    gap_range: float = 200.0
    lane_change_window_s: float = 0.0
    snapshot_every_s: float = 10.0
    snapshot_episodes: int = 1

    def __post_init__(self) -> None:
        if self.n_episodes < 1:
            raise ValueError(f"n_episodes must be >= 1, got {self.n_episodes}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")


PAPER_TEST_SPEED_KMH = 20.0
"""Speed of the paper's real-vehicle disturbance test (Sec. V, Experiment 2: lateral control only, 20 km/h)."""
TEST_ROAD_MARGIN_KMH = 10.0
"""Half width of the lanes' speed limits around the held speed on the disturbance test road (km/h)."""


@dataclass
class DisturbanceConfig:
    """Steering disturbances (the paper's Experiment 2): one episode per (angle, seed).

    :param angles_deg: held steering-wheel angles (deg; the paper's tester used -50 and -35)
    :param start_s: onset (s after the reset)
    :param duration_s: hold time (s)
    :param episode_s: episode length (s)
    :param n_seeds: seeds per angle
    :param start_lane: lane at the start (default 1, so that a right-hand disturbance has room)
    :param tol: lane-centre tolerance for the return (m)
    :param settle_s: the ego must stay within ``tol`` this long (s)
    :param hold_speed_kmh: lateral control only: the ego starts at this speed and a speed hold replaces the policy's
        acceleration (km/h; default :data:`PAPER_TEST_SPEED_KMH`, the paper's real-vehicle test; ``None``: the policy
        drives at its own speed, where a 1 s hold of -50 deg at highway speed puts every driver off the road)
    :param empty_road: no traffic in the disturbance episodes (a test-track setting; the paper's test had a car ahead)
    :param test_road: with a speed hold, every lane's speed limits become the held speed +- :data:`TEST_ROAD_MARGIN_KMH`
        (10-30 km/h at 20 km/h; the traffic drives at those speeds): a road where the held speed is legal, as on the
        paper's test road, unless the protocol's env config sets ``road.speed_ranges_kmh`` itself. ``False`` keeps the
        highway's lanes (60-120 km/h), where the 20 km/h ego is 40-80 km/h below its lane's minimum (its observed
        ``v_ego - v_lower``) and in traffic five times its speed, outside anything a highway policy was trained on
    """

    angles_deg: tuple[float, ...] = (-50.0, -35.0)
    start_s: float = 5.0
    duration_s: float = 1.0
    episode_s: float = 20.0
    n_seeds: int = 1
    start_lane: int | None = 1
    tol: float = 0.3
    settle_s: float = 1.0
    hold_speed_kmh: float | None = PAPER_TEST_SPEED_KMH
    empty_road: bool = False
    test_road: bool = True

    def env_config(self, base: dict[str, Any] | None) -> dict[str, Any]:
        """The env config of the disturbance episodes: ``base`` with the start speed, the test road's lane limits and
        the empty road applied.

        :param base: the protocol's env config overrides (not modified)
        :return: a new config dict
        """
        config = copy.deepcopy(base) if base else {}
        if self.hold_speed_kmh is not None:
            hold = float(self.hold_speed_kmh)
            config["start_speed_kmh"] = hold
            if self.test_road and "speed_ranges_kmh" not in config.get("road", {}):
                road = config.setdefault("road", {})
                lanes = int(road.get("lanes_count", EDSACHighwayEnv.default_config()["road"]["lanes_count"]))
                limits = [max(hold - TEST_ROAD_MARGIN_KMH, 0.0), hold + TEST_ROAD_MARGIN_KMH]
                road["speed_ranges_kmh"] = [list(limits) for _ in range(lanes)]
        if self.empty_road:
            config.setdefault("traffic", {}).update({"vehicles_count": 0})
        return config


@dataclass
class EvaluationResult:
    """What the protocol produced for one policy.

    :param name: policy label
    :param traces: one :class:`EpisodeTrace` per episode
    :param episodes: per-episode metric rows (dicts, see :func:`episode_metrics`)
    :param lane_changes: per-lane-change rows
    :param disturbance_traces: traces of the disturbance episodes
    :param disturbances: per-disturbance rows (see :func:`disturbance_metrics`)
    """

    name: str
    traces: list[EpisodeTrace] = field(default_factory=list)
    episodes: list[dict[str, Any]] = field(default_factory=list)
    lane_changes: list[dict[str, Any]] = field(default_factory=list)
    disturbance_traces: list[EpisodeTrace] = field(default_factory=list)
    disturbances: list[dict[str, Any]] = field(default_factory=list)


def evaluate_progress_line(name: str, done: int, total: int, elapsed_s: float) -> str:
    """Format one progress line of the protocol (a pure function of its arguments).

    ``"[evaluate] idm: 3/10 episodes, 12.0 s, ETA 28.0 s"``: the ETA assumes the remaining episodes take the mean
    time of the done ones; it reads ``n/a`` before the first episode.

    :param name: policy label
    :param done: episodes finished
    :param total: episodes of the protocol
    :param elapsed_s: time since the first episode started (s)
    :return: the line, without a newline
    """
    eta = f"{elapsed_s / done * max(total - done, 0):.1f} s" if done > 0 else "n/a"
    return f"[evaluate] {name}: {done}/{total} episodes, {elapsed_s:.1f} s, ETA {eta}"


def _progress_sink(progress: bool | Callable[[str], None]) -> Callable[[str], None] | None:
    """``True``: print to stderr (flushed); ``False``: None; a callable: itself."""
    if callable(progress):
        return progress
    return (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None


def make_env(env_id: str, duration_s: float, env_config: dict[str, Any] | None = None, render_mode: str | None = None) -> Any:
    """Create an evaluation env whose episodes last ``duration_s`` seconds.

    :param env_id: gymnasium id
    :param duration_s: episode length (s)
    :param env_config: config overrides
    :param render_mode: ``None`` or ``"rgb_array"``
    :return: the env
    """
    cfg = copy.deepcopy(env_config or {})
    freq = float(cfg.get("policy_frequency", 10))
    cfg["max_episode_steps"] = round(duration_s * freq)
    return gym.make(env_id, config=cfg, render_mode=render_mode)


def _interventions(policy: PolicyAdapter) -> dict[str, int] | None:
    """The correction counts of the episode just run, if the bound policy reports them (the safety shield)."""
    counts = getattr(policy.policy, "last_interventions", None)
    return None if counts is None else {k: int(v) for k, v in counts.items()}


def run_episode(
    env: Any,
    policy: PolicyAdapter,
    seed: int,
    start_lane: int | None,
    episode: int = 0,
    gap_range: float = 200.0,
    snapshot_every_s: float = 0.0,
    frames: list | None = None,
    max_steps: int | None = None,
) -> EpisodeTrace:
    """Run one episode and record its trace.

    :param env: the env (possibly wrapped, e.g. in :class:`SteeringDisturbance`)
    :param policy: the bound policy
    :param seed: reset seed
    :param start_lane: start lane (None = random)
    :param episode: episode index (for the table)
    :param gap_range: leader / follower range (m)
    :param snapshot_every_s: traffic snapshot period (s; 0 = none)
    :param frames: if a list, rendered frames are appended to it (env needs ``render_mode="rgb_array"``)
    :param max_steps: stop after this many steps (default: until the env ends the episode)
    :return: the trace
    """
    base = env.unwrapped
    dt = 1.0 / float(base.config["policy_frequency"])
    options = {} if start_lane is None else {"start_lane": int(start_lane)}
    policy.reset(seed)
    obs, info = env.reset(seed=seed, options=options)
    task = base.task
    cols: dict[str, list[float]] = {k: [] for k in TRACE_FIELDS}
    snaps: list[dict[str, Any]] = []
    snap_every = round(snapshot_every_s / dt) if snapshot_every_s > 0 else 0

    def record(k: int, dxi: float, acc_exp: float, reward: float) -> None:
        task = base.task
        q = step_quantities(task, gap_range)
        q.update(t=k * dt, dxi=dxi, acc_x_exp=acc_exp, reward=reward)
        for name in TRACE_FIELDS:
            cols[name].append(q[name])
        if snap_every and k % snap_every == 0:
            snaps.append(traffic_snapshot(task, k * dt))
        if frames is not None:
            frames.append(env.render())

    record(0, 0.0, 0.0, np.nan)
    failure, k = None, 0
    while True:
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        k += 1
        applied = np.asarray(base.task.last_action, dtype=float)  # clipped / overridden / SUMO-implied action
        record(k, float(applied[0]), float(applied[1]), float(reward))
        if terminated or truncated or (max_steps is not None and k >= max_steps):
            failure = info.get("failure")
            break
    data = {name: np.asarray(v, dtype=float) for name, v in cols.items()}
    road = task.road
    return EpisodeTrace(
        data=data,
        dt=dt,
        failure=failure,
        policy=policy.name,
        seed=seed,
        episode=episode,
        snapshots=snaps,
        lane_centers=tuple(float(road.lane_center(i)) for i in range(road.n_lanes)),
        interventions=_interventions(policy),
    )


def evaluate_policy_protocol(
    policy: Any,
    config: EvalConfig | None = None,
    name: str | None = None,
    disturbance: DisturbanceConfig | None = None,
    algo: str | None = None,
    keep_traces: bool = True,
    progress: bool | Callable[[str], None] = False,
    progress_every_s: float = PROGRESS_EVERY_S,
    clock: Callable[[], float] = time.perf_counter,
) -> EvaluationResult:
    """Run the protocol (and optionally the disturbance experiment) for one policy.

    :param policy: SB3 model, policy-like object, ``.zip`` path or a builtin name (see
        :func:`sb3_edsac.harness.evaluation.policies.make_policy`)
    :param config: protocol settings (default :class:`EvalConfig`)
    :param name: label (default derived from ``policy``)
    :param disturbance: also run steering disturbances (skipped for the SUMO driver, which ignores actions)
    :param algo: algorithm of a zip (default detected)
    :param keep_traces: keep all traces (False keeps only the snapshot episodes, to save memory)
    :param progress: report progress after protocol episodes (not the disturbance ones): ``True`` prints
        :func:`evaluate_progress_line` lines to stderr, a callable receives each line, ``False`` is silent
    :param progress_every_s: at most one line per this many seconds (s), plus the first and the last episode's
        (0 = a line after every episode)
    :param clock: seconds since an arbitrary origin, read once before and once after each episode (tests pass a
        fake one so the throttle is checked without wall-clock time)
    :return: the result
    """
    cfg = config or EvalConfig()
    emit = _progress_sink(progress)
    result: EvaluationResult | None = None
    env = make_env(cfg.env_id, cfg.duration_s, cfg.env_config)
    try:
        adapter = make_policy(policy, env, name=name, algo=algo)
        result = EvaluationResult(adapter.name)
        n_lanes = int(env.unwrapped.config["road"]["lanes_count"])
        t0 = last = clock()
        for i in range(cfg.n_episodes):
            snap = cfg.snapshot_every_s if i < cfg.snapshot_episodes else 0.0
            tr = run_episode(env, adapter, cfg.seed + i, cfg.start_lane, i, cfg.gap_range, snap)
            row = episode_metrics(tr, n_lanes, cfg.lane_change_window_s)
            result.episodes.append(row)
            for ev in lane_change_events(tr, cfg.lane_change_window_s):
                result.lane_changes.append({"policy": adapter.name, "episode": i, **ev})
            if keep_traces or i < cfg.snapshot_episodes:
                result.traces.append(tr)
            now = clock()
            if emit is not None and (i == 0 or i == cfg.n_episodes - 1 or now - last >= progress_every_s):
                emit(evaluate_progress_line(adapter.name, i + 1, cfg.n_episodes, now - t0))
                last = now
    finally:
        env.close()
    sumo_driven = type(adapter.policy).__name__ == "SumoDriver"
    if disturbance is not None and not sumo_driven:
        run_disturbances(policy, result, cfg, disturbance, algo)
    return result


def run_disturbances(
    policy: Any, result: EvaluationResult, cfg: EvalConfig, dcfg: DisturbanceConfig, algo: str | None = None
) -> None:
    """Append the disturbance episodes of ``policy`` to ``result`` (one per angle and seed).

    :param policy: the policy spec (as for :func:`evaluate_policy_protocol`)
    :param result: the result to extend
    :param cfg: protocol settings (env id, config, base seed)
    :param dcfg: disturbance settings
    :param algo: algorithm of a zip
    """
    for angle in dcfg.angles_deg:
        env = SteeringDisturbance(
            make_env(cfg.env_id, dcfg.episode_s, dcfg.env_config(cfg.env_config)),
            angle,
            dcfg.start_s,
            dcfg.duration_s,
            hold_speed_kmh=dcfg.hold_speed_kmh,
        )
        try:
            adapter = make_policy(policy, env, name=result.name, algo=algo)
            for j in range(dcfg.n_seeds):
                tr = run_episode(env, adapter, cfg.seed + j, dcfg.start_lane, j, cfg.gap_range)
                tr.disturbance = (env.start_step, env.end_step)
                row = {
                    "policy": result.name,
                    "angle_deg": float(angle),
                    "seed": cfg.seed + j,
                    "start_s": dcfg.start_s,
                    "duration_s": dcfg.duration_s,
                    "hold_speed_kmh": dcfg.hold_speed_kmh,
                    "empty_road": dcfg.empty_road,
                    **disturbance_metrics(tr, dcfg.tol, dcfg.settle_s),
                }
                result.disturbances.append(row)
                result.disturbance_traces.append(tr)
        finally:
            env.close()
