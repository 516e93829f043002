"""Task reference numbers: what rule drivers, a lane keeper, the zero action and random actions score on the task.

These are the numbers every learned policy is compared to, and the check that the task is the paper's (traffic at
~100 km/h, survival pays, no unavoidable start-up failures). On each backend (``edsac/Highway-v0`` and
``edsac/SumoHighway-v0``), for fixed seeds:

* ``episodes``: 500-step episodes from a random lane (seeds 100, 101, ...);
* ``protocol``: the paper's 100 s behaviour episodes from the rightmost lane (1000 steps, ``start_lane`` 0);
* per policy: return (mean +- std; the protocol's over its first 500 steps too), ego speed, failures by type,
  failures in the first 10 s, and the observed traffic's speed (all observed vehicles, and every simulated vehicle
  per lane);
* ``starts``: over ``--resets`` resets (seeds 5000, ...), failures of the reference driver in the first 10 s, and
  collisions with a *leader* while holding the lane (the driver's steering) and braking at -4 m/s^2 for 10 s.

Policies: ``idm_mobil`` (IDM + MOBIL reference driver, privileged scene), ``lane_keeper`` (the same driver with lane
changes off), ``zero`` (action [0, 0]), ``random`` (uniform in the action box, seeded) and, on SUMO, ``sumo_driver``
(SUMO's Krauss + SL2015 drives the ego, the paper's rule-based baseline).

    python benchmarks/task_reference.py --tag after            # results/task_reference_after.json + markdown
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

import edsac_envs  # noqa: F401  (registers the env ids)
import gymnasium as gym
import numpy as np
from edsac_envs.drivers import IDMMobilDriver

RESULTS = Path(__file__).resolve().parent / "results"
BACKENDS = {"highway": "edsac/Highway-v0", "sumo": "edsac/SumoHighway-v0"}
FIRST_SECONDS = 10.0  # s, "start-up" failures
BRAKE = -4.0  # m/s^2


class _Zero:
    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.zeros(2, dtype=np.float32), None


class _Random:
    def __init__(self, env: gym.Env, seed: int) -> None:
        self.space, self.rng = env.action_space, np.random.default_rng(seed)

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return self.rng.uniform(self.space.low, self.space.high).astype(np.float32), None


class _Braking:
    """The reference driver's steering (holds the lane) with a constant -4 m/s^2 expected acceleration."""

    def __init__(self, env: gym.Env) -> None:
        self.driver = IDMMobilDriver(env, min_acc_gain=1e9)

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        action, _ = self.driver.predict(obs, deterministic=True)
        return np.array([action[0], BRAKE], dtype=np.float32), None


def _policy(name: str, env: gym.Env, seed: int) -> Any:
    if name == "idm_mobil":
        return IDMMobilDriver(env)
    if name == "lane_keeper":
        return IDMMobilDriver(env, min_acc_gain=1e9)  # no lane change is ever worth it
    if name == "zero":
        return _Zero()
    if name == "random":
        return _Random(env, seed)
    if name == "sumo_driver":
        from edsac_envs.sumo_driver import SumoDriver

        return SumoDriver(env)
    raise ValueError(f"unknown policy {name!r}")


def _episode(env: gym.Env, policy: Any, seed: int, steps: int, start_lane: int | None) -> dict[str, Any]:
    options = {} if start_lane is None else {"start_lane": start_lane}
    obs, _ = env.reset(seed=seed, options=options)
    u = env.unwrapped
    dt = 1.0 / float(u.config["policy_frequency"])
    ret = ret500 = 0.0
    speed, seen = [], []
    lanes: dict[int, list[float]] = {}
    failure, t_fail, n = None, None, 0
    for n in range(1, steps + 1):
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        if n <= 500:
            ret500 = ret
        speed.append(info["speed"])
        task = u.task
        if task.observed.size:
            seen.append(float(task.traffic.speed[task.observed].mean()))
        if n % 10 == 0 and len(task.traffic):
            lane = np.asarray(u.edsac_road.lane_index(task.traffic_d)).reshape(-1)
            for k in np.unique(lane):
                lanes.setdefault(int(k), []).append(float(task.traffic.speed[lane == k].mean()))
        if terminated or truncated:
            failure = info["failure"]
            t_fail = n * dt if failure is not None else None
            break
    return {
        "seed": seed,
        "return": ret,
        "return_500": ret500,
        "steps": n,
        "failure": failure,
        "t_fail": t_fail,
        "ego_kmh": 3.6 * float(np.mean(speed)),
        "observed_kmh": 3.6 * float(np.mean(seen)) if seen else None,
        "lane_kmh": {k: 3.6 * float(np.mean(v)) for k, v in lanes.items()},
    }


def _make(env_id: str, steps: int, extra: dict | None = None) -> gym.Env:
    cfg: dict[str, Any] = {"max_episode_steps": steps}
    cfg.update(extra or {})
    return gym.make(env_id, config=cfg)


def _summary(eps: list[dict[str, Any]]) -> dict[str, Any]:
    r500 = [e["return_500"] for e in eps]
    fails = Counter(e["failure"] for e in eps if e["failure"] is not None)
    obs = [e["observed_kmh"] for e in eps if e["observed_kmh"] is not None]
    lanes: dict[int, list[float]] = {}
    for e in eps:
        for k, v in e["lane_kmh"].items():
            lanes.setdefault(int(k), []).append(v)
    return {
        "return_500_mean": float(np.mean(r500)),
        "return_500_std": float(np.std(r500)),
        "return_mean": float(np.mean([e["return"] for e in eps])),
        "ego_kmh": float(np.mean([e["ego_kmh"] for e in eps])),
        "failures": dict(fails),
        "failures_total": int(sum(fails.values())),
        "failures_first_10s": int(sum(1 for e in eps if e["t_fail"] is not None and e["t_fail"] <= FIRST_SECONDS)),
        "observed_traffic_kmh": float(np.mean(obs)) if obs else None,
        "lane_traffic_kmh": {k: float(np.mean(v)) for k, v in sorted(lanes.items())},
        "episodes": len(eps),
    }


def run_policies(backend: str, policies: list[str], n_eps: int) -> dict[str, Any]:
    env_id = BACKENDS[backend]
    out: dict[str, Any] = {}
    for protocol, steps, lane, seed0 in (("episodes", 500, None, 100), ("protocol", 1000, 0, 200)):
        out[protocol] = {}
        for name in policies:
            extra = {"sumo": {"ego_driver": "sumo"}} if name == "sumo_driver" else None
            env = _make(env_id, steps, extra)
            try:
                t0 = time.time()
                eps = []
                for i in range(n_eps):
                    policy = _policy(name, env, seed0 + i)
                    eps.append(_episode(env, policy, seed0 + i, steps, lane))
                out[protocol][name] = {**_summary(eps), "per_episode": eps, "seconds": time.time() - t0}
                s = out[protocol][name]
                print(
                    f"{backend:8s} {protocol:8s} {name:12s} return(500) {s['return_500_mean']:9.0f} +- "
                    f"{s['return_500_std']:7.0f}  ego {s['ego_kmh']:5.1f} km/h  "
                    f"traffic {s['observed_traffic_kmh'] or 0:5.1f}  "
                    f"failures {s['failures']}  first 10 s {s['failures_first_10s']}",
                    flush=True,
                )
            finally:
                env.close()
    return out


def run_starts(backend: str, resets: int) -> dict[str, Any]:
    env_id = BACKENDS[backend]
    steps = round(FIRST_SECONDS * 10)
    res: dict[str, Any] = {"resets": resets}
    env = _make(env_id, steps)
    try:
        u = env.unwrapped
        driver_fail: Counter = Counter()
        brake_leader: Counter = Counter()
        brake_other: Counter = Counter()
        for i in range(resets):
            seed = 5000 + i
            e = _episode(env, IDMMobilDriver(env), seed, steps, None)
            if e["failure"] is not None:
                driver_fail[e["failure"]] += 1
            obs, _ = env.reset(seed=seed)
            policy = _Braking(env)
            for _ in range(steps):
                action, _ = policy.predict(obs)
                obs, _, terminated, truncated, info = env.step(action)
                if terminated:
                    hit = u.task.collided()
                    ahead = bool(hit.size) and bool(np.any(u.task.traffic_s[hit] > u.task.s))
                    (brake_leader if ahead else brake_other)[info["failure"]] += 1
                    break
                if truncated:
                    break
        res.update(
            driver_failures_first_10s=dict(driver_fail),
            brake_collisions_with_leader=dict(brake_leader),
            brake_other_failures=dict(brake_other),
        )
    finally:
        env.close()
    print(
        f"{backend:8s} starts ({resets} resets): driver failures in 10 s {dict(driver_fail)}; braking at -4 m/s^2: "
        f"with a leader {dict(brake_leader)}, other {dict(brake_other)}",
        flush=True,
    )
    return res


def markdown(results: dict[str, Any]) -> str:
    lines = [
        "| backend | protocol | policy | return / 500 steps | ego km/h | observed traffic km/h | failures | in first 10 s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for backend, res in results["backends"].items():
        for protocol in ("episodes", "protocol"):
            for name, s in res[protocol].items():
                fails = ", ".join(f"{k} {v}" for k, v in s["failures"].items()) or "0"
                lines.append(
                    f"| {backend} | {protocol} | {name} | {s['return_500_mean']:.0f} +- {s['return_500_std']:.0f} | "
                    f"{s['ego_kmh']:.1f} | {s['observed_traffic_kmh'] or float('nan'):.1f} | "
                    f"{fails} / {s['episodes']} | "
                    f"{s['failures_first_10s']} |"
                )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backends", nargs="+", default=list(BACKENDS), choices=list(BACKENDS))
    ap.add_argument("--episodes", type=int, default=20, help="episodes per policy and protocol")
    ap.add_argument("--resets", type=int, default=1000, help="resets of the start-safety check (0 = skip)")
    ap.add_argument("--policies", nargs="+", default=["idm_mobil", "lane_keeper", "zero", "random", "sumo_driver"])
    ap.add_argument("--tag", default="after", help="result file suffix")
    ap.add_argument("--starts-only", action="store_true", help="only the start-safety check")
    args = ap.parse_args(argv)
    t0 = time.time()
    results: dict[str, Any] = {"command": " ".join(["python", "benchmarks/task_reference.py", *(argv or [])]), "backends": {}}
    for backend in args.backends:
        policies = [p for p in args.policies if p != "sumo_driver" or backend == "sumo"]
        results["backends"][backend] = {} if args.starts_only else run_policies(backend, policies, args.episodes)
        if args.resets:
            results["backends"][backend]["starts"] = run_starts(backend, args.resets)
    results["seconds"] = time.time() - t0
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"task_reference_{args.tag}.json"
    path.write_text(json.dumps(results, indent=1, default=str))
    if not args.starts_only:
        print(markdown(results))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
