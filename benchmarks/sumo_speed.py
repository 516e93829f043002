"""Env steps per second: ``edsac/SumoHighway-v0`` vs a bare libsumo loop vs ``edsac/Highway-v0`` (issue 5).

One run measures, on the same road, at the same density:

1. **bare**: a plain libsumo loop on the *same* network, vehicle types, SUMO options, vehicles (same count in the same
   window) and context subscription, without any env: the ego moves along its lane centre at constant speed
   (``moveToXY`` + ``simulationStep`` + ``setPreviousSpeed``), the subscription is read into numpy arrays and the
   window is recycled every second. This is the SUMO floor an env can not beat.
2. **sumo_env**: ``gym.make("edsac/SumoHighway-v0")`` with random actions (episodes reset on termination; resets are
   counted in the time, as in training).
3. **highway_env**: ``gym.make("edsac/Highway-v0")`` at the same density and window, random actions.

Overhead of the env over the bare loop = (bare steps/s) / (env steps/s) - 1 (target <= 30 %). Times are wall-clock
and CPU (process time; libsumo runs in-process, so CPU time covers SUMO). Usage::

    OMP_NUM_THREADS=1 python benchmarks/sumo_speed.py --steps 2000 --density 30 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from typing import Any

import numpy as np


def _timed(fn: Any) -> tuple[float, float]:
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def bare_loop(env: Any, steps: int, seed: int) -> dict[str, float]:
    """The bare libsumo loop on the SUMO env's own network, options, traffic and subscription (no env code).

    Setup (untimed) reuses the env's backend to insert the same number of vehicles in the same window; the timed loop
    is raw libsumo: ``moveToXY`` + ``simulationStep`` + ``setPreviousSpeed`` + reading the context subscription into
    arrays, and the backend's window recycling every ``recycle_every`` steps.

    :param env: an unwrapped ``SumoHighwayEnv`` (its backend, road and ego size are used)
    :param steps: steps to time
    :param seed: RNG seed of the traffic
    """
    from edsac_envs.traffic.base import EgoPose

    be = env.backend
    road = env.task.road
    lib = be.session.libsumo
    s_ego, d_ego, v = 0.35 * road.length, float(road.lane_center(1)), 25.0
    length, width = env.task.ego.params.length, env.task.ego.params.width
    half = 0.5 * length
    x, y, h = road.to_world(s_ego, d_ego)
    be.reset(road, EgoPose(float(x), float(y), float(h), v, length, width, s_ego, d_ego), np.random.default_rng(seed))

    def run() -> None:
        nonlocal s_ego
        for i in range(steps):
            s_ego += v * 0.1
            x, y, h = road.to_world(s_ego, d_ego)
            lib.vehicle.moveToXY("ego", "", -1, float(x) + half * math.cos(h), float(y) + half * math.sin(h),
                                 (90.0 - math.degrees(float(h))) % 360.0, keepRoute=2)
            lib.simulationStep()
            lib.vehicle.setPreviousSpeed("ego", v)
            res = lib.vehicle.getContextSubscriptionResults("ego")
            rows = np.array([(*r[0x42], r[0x43], r[0x40]) for k, r in res.items() if k != "ego"], dtype=np.float64)
            if rows.size:
                _ = np.deg2rad(90.0 - rows[:, 2])
            if i % be.recycle_every == be.recycle_every - 1:
                be._recycle(s_ego)

    wall, cpu = _timed(run)
    n_veh = lib.vehicle.getIDCount()
    be.close()
    return {"steps": steps, "wall_s": wall, "cpu_s": cpu, "steps_per_s": steps / wall, "cpu_steps_per_s": steps / cpu,
            "vehicles_at_end": n_veh}


def env_loop(env_id: str, config: dict, steps: int, seed: int) -> tuple[dict[str, float], Any]:
    """Random-action env steps per second (resets included).

    :param env_id: gymnasium id
    :param config: env config
    :param steps: steps to time
    :param seed: seed of the first reset and of the action sampler
    """
    import edsac_envs  # noqa: F401  (registers the ids)
    import gymnasium as gym

    env = gym.make(env_id, config=config)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() * np.array([0.05, 0.5], dtype=np.float32) for _ in range(steps)]
    counts = {"resets": 0}

    def run() -> None:
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
                counts["resets"] += 1

    wall, cpu = _timed(run)
    return {"steps": steps, "wall_s": wall, "cpu_s": cpu, "steps_per_s": steps / wall, "cpu_steps_per_s": steps / cpu,
            "resets": counts["resets"]}, env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=str, default=None, help="write the results here")
    ap.add_argument("--config", type=str, default="{}", help="JSON config overrides shared by both envs")
    args = ap.parse_args()
    shared = json.loads(args.config)
    out: dict[str, Any] = {"command": "python benchmarks/sumo_speed.py " + " ".join(
        f"--{k} {v}" for k, v in vars(args).items() if v is not None and k != "json"),
        "machine": f"{platform.node()} {platform.processor() or platform.machine()} {os.cpu_count()} cpus, "
                   f"python {platform.python_version()}, load avg {os.getloadavg()[0]:.2f}"}
    sumo_res, env = env_loop("edsac/SumoHighway-v0", shared, args.steps, args.seed)
    out["sumo_env"] = sumo_res
    out["n_vehicles"] = env.unwrapped.backend.n_vehicles
    out["bare"] = bare_loop(env.unwrapped, args.steps, args.seed)
    env.close()
    out["highway_env"], henv = env_loop("edsac/Highway-v0", shared, args.steps, args.seed)
    henv.close()
    out["overhead_vs_bare"] = out["bare"]["steps_per_s"] / out["sumo_env"]["steps_per_s"] - 1.0
    out["overhead_vs_bare_cpu"] = out["bare"]["cpu_steps_per_s"] / out["sumo_env"]["cpu_steps_per_s"] - 1.0
    out["sumo_env_vs_highway_env"] = out["sumo_env"]["steps_per_s"] / out["highway_env"]["steps_per_s"]
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
