"""Env steps per second: ``edsac/SumoHighway-v0`` vs a bare libsumo loop vs ``edsac/Highway-v0``.

One run measures, per vehicle count, with the same road, window and traffic draws:

1. **sumo_env**: ``gym.make("edsac/SumoHighway-v0")`` with small random actions; episodes reset on termination.
   Step time and reset time are measured apart (process CPU time; libsumo runs in-process, so it covers SUMO), and
   the time inside ``backend.step`` (SUMO step + ego push + subscription -> arrays + recycling) is timed as well.
2. **bare**: a plain libsumo loop on the *same* network, vehicle types, SUMO options, traffic (inserted by the env's
   backend, re-inserted every mean episode length of run 1 so both see the same traffic states) and context
   subscription, without env or task core: the ego moves along its lane centre at constant speed
   (``moveToXY`` + ``simulationStep`` + ``setPreviousSpeed``), the subscription is read into numpy arrays and the
   backend's recycling runs every ``recycle_every`` steps. This is the SUMO floor.
3. **bare_replay**: the same bare libsumo loop, but replaying run 1 exactly: each episode starts from the env's own
   RNG state (same traffic, same SUMO ``--seed``), the ego poses the env pushed are pushed again and every recycling
   pass starts from the RNG state the env's pass saw (the env also draws sensor noise from that generator), so SUMO
   simulates the very same states as in run 1 (checked: ``context_count_match``, the fraction of steps whose context
   holds as many vehicles as in the env run). Run 2's lane-centre ego at constant speed makes SUMO's own step
   cheaper than the env's weaving, braking ego does; the replay removes that difference, so env minus replay is the
   env's own code.
4. **highway_env**: ``gym.make("edsac/Highway-v0")`` with the same config, random actions.

Reported: ``env_overhead_vs_bare`` = env ms/step / bare ms/step - 1 (the issue's target is <= 30 %), and its split:
``backend_overhead_vs_bare`` = backend ms/step / bare ms/step - 1 (the SUMO coupling's own cost), and the same two
against the replay (``env_overhead_vs_replay``, ``backend_overhead_vs_replay``); the rest is the
task core (bicycle model, Frenet projection, sensors, observation, reward, failure checks) and the gymnasium
wrappers, i.e. the same code ``edsac/Highway-v0`` runs. Usage::

    OMP_NUM_THREADS=1 python benchmarks/sumo_speed.py --steps 2000 --vehicles 50 100 --json out.json

With ``--traci`` the script measures only the in-process fallback instead: two ``edsac/SumoHighway-v0`` envs in one
process, the first on libsumo, the second on TraCI (a ``sumo`` subprocess), same config, seeds and actions, stepped in
interleaved blocks of ``--steps`` (libsumo, TraCI, libsumo, ...; ``--repeats`` each, best block reported). Wall-clock
time here: the TraCI env's SUMO runs in another process, which process CPU time would miss. Resets are timed apart::

    OMP_NUM_THREADS=1 python benchmarks/sumo_speed.py --traci --steps 1000 --repeats 3 --vehicles 50
"""

from __future__ import annotations

import argparse
import copy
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


def bare_loop(env: Any, steps: int, seed: int, episode_len: int) -> dict[str, float]:
    """The bare libsumo loop on the SUMO env's own network, options, traffic and subscription (no env code).

    Setup (untimed) reuses the env's backend to insert the same number of vehicles in the same window; the timed loop
    is raw libsumo: ``moveToXY`` + ``simulationStep`` + ``setPreviousSpeed`` + reading the context subscription into
    arrays, and the backend's window recycling every ``recycle_every`` steps.

    :param env: an unwrapped ``SumoHighwayEnv`` (its backend, road and ego size are used)
    :param steps: steps to time
    :param seed: RNG seed of the traffic
    :param episode_len: steps between (untimed) re-insertions of the traffic, the env run's mean episode length, so
        both loops simulate the same traffic states (fresh traffic is denser than a long-run window)
    """
    from edsac_envs.core import EgoPose

    be = env.backend
    road = env.task.road
    lib = be.session.libsumo
    s_ego, d_ego, v = 0.35 * road.length, float(road.lane_center(1)), 25.0
    length, width = env.task.ego.params.length, env.task.ego.params.width
    half = 0.5 * length
    rng = np.random.default_rng(seed)
    s_start = s_ego
    clock = {"reset_s": 0.0}

    def reset() -> None:
        nonlocal s_ego
        t0 = time.process_time()
        s_ego = s_start
        x, y, h = road.to_world(s_ego, d_ego)
        be.reset(road, EgoPose(float(x), float(y), float(h), v, length, width, s_ego, d_ego), rng)
        clock["reset_s"] += time.process_time() - t0

    reset()

    def run() -> None:
        nonlocal s_ego
        for i in range(steps):
            if i and i % episode_len == 0:
                reset()
            s_ego += v * 0.1
            x, y, h = road.to_world(s_ego, d_ego)
            lib.vehicle.moveToXY(
                "ego",
                "",
                -1,
                float(x) + half * math.cos(h),
                float(y) + half * math.sin(h),
                (90.0 - math.degrees(float(h))) % 360.0,
                keepRoute=2,
            )
            lib.simulationStep()
            lib.vehicle.setPreviousSpeed("ego", v)
            res = lib.vehicle.getContextSubscriptionResults("ego")
            rows = np.array([(*r[0x42], r[0x43], r[0x40]) for k, r in res.items() if k != "ego"], dtype=np.float64)
            if rows.size:
                _ = np.deg2rad(90.0 - rows[:, 2])
            if i % be.recycle_every == be.recycle_every - 1:
                be._recycle(s_ego)

    _, cpu = _timed(run)
    n_veh = lib.vehicle.getIDCount() - 1
    be.close()
    cpu -= clock["reset_s"]
    return {
        "steps": steps,
        "cpu_s": cpu,
        "cpu_steps_per_s": steps / cpu,
        "ms_per_step": 1e3 * cpu / steps,
        "episode_len": episode_len,
        "vehicles_at_end": n_veh,
    }


def replay_loop(env: Any, episodes: list[dict[str, Any]]) -> dict[str, float]:
    """The bare libsumo loop replaying the SUMO env run ``episodes`` (see :func:`env_loop`) on the same backend.

    Untimed: each episode's ``backend.reset`` from the env's RNG state, and restoring the RNG state before each
    recycling pass. Timed: ``moveToXY`` + ``simulationStep`` + ``setPreviousSpeed`` of the recorded ego poses, the
    context subscription read into arrays, and the recycling passes at the env's cadence.

    :param env: the unwrapped ``SumoHighwayEnv`` whose run recorded ``episodes``
    :param episodes: per episode ``{"ego": EgoPose, "rng": state, "poses": [...], "recycle_rng": [...], "counts": [...]}``
    """
    be = env.backend
    road = env.task.road
    lib = be.session.libsumo
    half = 0.5 * env.task.ego.params.length
    every = be.recycle_every
    steps = match = 0
    cpu = 0.0
    for ep in episodes:
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = ep["rng"]
        be.reset(road, ep["ego"], rng)
        recycle_rng = iter(ep["recycle_rng"])
        counts = ep["counts"]
        sets = 0.0
        c0 = time.process_time()
        for i, (x, y, h, v, s_ego) in enumerate(ep["poses"]):
            lib.vehicle.moveToXY(
                "ego", "", -1, x + half * math.cos(h), y + half * math.sin(h), (90.0 - math.degrees(h)) % 360.0, keepRoute=2
            )
            lib.simulationStep()
            lib.vehicle.setPreviousSpeed("ego", max(v, 0.0))
            if (i + 1) % every == 0:
                t0 = time.process_time()
                rng.bit_generator.state = next(recycle_rng)
                sets += time.process_time() - t0
                be._recycle(s_ego)
            res = lib.vehicle.getContextSubscriptionResults("ego")
            rows = np.array([(*r[0x42], r[0x43], r[0x40]) for k, r in res.items() if k != "ego"], dtype=np.float64)
            if rows.size:
                _ = np.deg2rad(90.0 - rows[:, 2])
            match += int(rows.shape[0] == counts[i])
        cpu += time.process_time() - c0 - sets
        steps += len(ep["poses"])
    be.close()
    return {
        "steps": steps,
        "cpu_s": cpu,
        "cpu_steps_per_s": steps / cpu,
        "ms_per_step": 1e3 * cpu / steps,
        "context_count_match": match / max(steps, 1),
    }


def env_loop(env_id: str, config: dict, steps: int, seed: int) -> tuple[dict[str, float], Any]:
    """Random-action env steps per second; resets are timed apart (the bare loop has none).

    For the SUMO env the time spent inside ``backend.step`` (SUMO + subscription + recycling) is timed as well, which
    splits the env's overhead over the bare loop into the backend's share and the shared task core's share.

    :param env_id: gymnasium id
    :param config: env config
    :param steps: steps to time
    :param seed: seed of the first reset and of the action sampler
    """
    import edsac_envs  # noqa: F401  (registers the ids)
    import gymnasium as gym

    env = gym.make(env_id, config=config)
    base = env.unwrapped
    sumo = hasattr(base.backend, "session")
    episodes: list[dict[str, Any]] = []  # SUMO env: what the replay needs (see replay_loop)
    if sumo:
        be = base.backend
        inner_reset, inner_recycle = be.reset, be._recycle

        def rec_reset(road: Any, ego: Any, rng: Any, placed: Any = None) -> Any:
            state = copy.deepcopy(rng.bit_generator.state)
            out = inner_reset(road, ego, rng, placed)
            episodes.append({"ego": copy.copy(ego), "rng": state, "poses": [], "recycle_rng": [], "counts": []})
            return out

        def rec_recycle(s_ego: float) -> None:
            episodes[-1]["recycle_rng"].append(copy.deepcopy(be._rng.bit_generator.state))
            inner_recycle(s_ego)

        be.reset, be._recycle = rec_reset, rec_recycle  # instance attributes shadow the methods
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() * np.array([0.02, 0.5], dtype=np.float32) for _ in range(steps)]
    acc = {"resets": 0, "reset_s": 0.0, "backend_s": 0.0}
    inner = base.backend.step if sumo else None
    if inner is not None:

        def timed_step(ego: Any, dt: float) -> Any:
            t0 = time.process_time()
            out = inner(ego, dt)
            acc["backend_s"] += time.process_time() - t0
            ep = episodes[-1]  # recorded outside the timed span (the env's step time includes it: < 1 us)
            ep["poses"].append((ego.x, ego.y, ego.heading, ego.speed, ego.s))
            ep["counts"].append(len(out))
            return out

        base.backend.step = timed_step  # instance attribute: the task calls backend.step(...)

    def run() -> None:
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                t0 = time.process_time()
                env.reset()
                acc["reset_s"] += time.process_time() - t0
                acc["resets"] += 1

    wall, cpu = _timed(run)
    cpu_steps = cpu - acc["reset_s"]
    res = {
        "steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "steps_per_s_incl_resets": steps / wall,
        "resets": acc["resets"],
        "reset_ms": 1e3 * acc["reset_s"] / max(acc["resets"], 1),
        "cpu_steps_per_s": steps / cpu_steps,
        "ms_per_step": 1e3 * cpu_steps / steps,
    }
    if inner is not None:
        res["backend_ms_per_step"] = 1e3 * acc["backend_s"] / steps
        base.backend.step = inner
        del base.backend.reset, base.backend._recycle
        # The episode cut at the end of the run (and the one started by a final reset) is replayed as far as it ran.
        res["episodes"] = [ep for ep in episodes if ep["poses"]]
    return res, env


def traci_vs_libsumo(config: dict, steps: int, seed: int, repeats: int) -> dict[str, Any]:
    """Env steps/s of the libsumo env and of the TraCI env of one process, interleaved blocks, best of ``repeats``.

    Both envs get the same seeds and the same small random actions, so they simulate the same episodes (a block's
    first observation is compared as a check, ``same_episodes``); episodes reset on failure, resets timed apart.

    :param config: env config of both envs
    :param steps: env steps per block
    :param seed: seed of the first block's reset and of the actions (block ``k`` resets with ``seed + k``)
    :param repeats: blocks per env
    """
    import edsac_envs  # noqa: F401  (registers the ids)
    import gymnasium as gym

    envs = {"libsumo": gym.make("edsac/SumoHighway-v0", config=config)}
    envs["traci"] = gym.make("edsac/SumoHighway-v0", config=config)
    try:
        apis = {name: env.unwrapped.session.api for name, env in envs.items()}
        assert apis == {"libsumo": "libsumo", "traci": "traci"}, apis
        rng = np.random.default_rng(seed)
        scale = np.array([0.02, 0.5], dtype=np.float32)
        blocks: dict[str, list[dict[str, float]]] = {name: [] for name in envs}
        same = True
        for k in range(repeats):
            actions = [(rng.uniform(-1.0, 1.0, size=2) * scale).astype(np.float32) for _ in range(steps)]
            first: dict[str, Any] = {}
            for name, env in envs.items():
                first[name], _ = env.reset(seed=seed + k)
                resets, reset_s = 0, 0.0
                w0 = time.perf_counter()
                for a in actions:
                    _, _, term, trunc, _ = env.step(a)
                    if term or trunc:
                        t0 = time.perf_counter()
                        env.reset()
                        reset_s += time.perf_counter() - t0
                        resets += 1
                step_s = time.perf_counter() - w0 - reset_s
                blocks[name].append(
                    {
                        "steps_per_s": steps / step_s,
                        "ms_per_step": 1e3 * step_s / steps,
                        "resets": resets,
                        "reset_ms": 1e3 * reset_s / max(resets, 1),
                    }
                )
            same &= all(np.array_equal(first["libsumo"][key], first["traci"][key]) for key in first["libsumo"])
    finally:
        for env in envs.values():
            env.close()
    best = {name: max(b, key=lambda r: r["steps_per_s"]) for name, b in blocks.items()}
    return {
        "steps_per_block": steps,
        "repeats": repeats,
        "blocks": blocks,
        "best": best,
        "same_episodes": bool(same),
        "traci_vs_libsumo": best["traci"]["steps_per_s"] / best["libsumo"]["steps_per_s"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vehicles", type=int, nargs="+", default=[50, 100], help="traffic.vehicles_count values")
    ap.add_argument("--config", type=str, default="{}", help="JSON config overrides shared by both envs")
    ap.add_argument("--sumo-config", type=str, default="{}", help="JSON overrides of the SUMO env's sumo section")
    ap.add_argument("--json", type=str, default=None, help="write the results here")
    ap.add_argument("--traci", action="store_true", help="only measure the libsumo env vs the TraCI env of one process")
    ap.add_argument("--repeats", type=int, default=3, help="--traci: interleaved blocks per env (best reported)")
    args = ap.parse_args()
    out: dict[str, Any] = {
        "command": "python benchmarks/sumo_speed.py "
        + " ".join(
            f"--{k.replace('_', '-')}" + ("" if v is True else f" {' '.join(map(str, v)) if isinstance(v, list) else v}")
            for k, v in vars(args).items()
            if v is not None and v is not False and k != "json"
        ),
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cpus, python {platform.python_version()}, "
        f"load avg at start {os.getloadavg()[0]:.2f}",
        "runs": [],
    }
    for n in args.vehicles:
        shared = json.loads(args.config)
        shared.setdefault("traffic", {})["vehicles_count"] = n
        sumo_cfg = {**shared, "sumo": json.loads(args.sumo_config)}
        if args.traci:
            out["runs"].append({"vehicles": n, **traci_vs_libsumo(sumo_cfg, args.steps, args.seed, args.repeats)})
            continue
        sumo_res, env = env_loop("edsac/SumoHighway-v0", sumo_cfg, args.steps, args.seed)
        episodes = sumo_res.pop("episodes")
        bare = bare_loop(env.unwrapped, args.steps, args.seed, max(1, round(args.steps / (sumo_res["resets"] + 1))))
        replay = replay_loop(env.unwrapped, episodes)
        env.close()
        hw, henv = env_loop("edsac/Highway-v0", shared, args.steps, args.seed)
        henv.close()
        bare_ms = 1e3 * bare["cpu_s"] / bare["steps"]
        out["runs"].append(
            {
                "vehicles": n,
                "sumo_env": sumo_res,
                "bare": bare,
                "bare_replay": replay,
                "highway_env": hw,
                "env_overhead_vs_bare": sumo_res["ms_per_step"] / bare_ms - 1.0,
                "backend_overhead_vs_bare": sumo_res["backend_ms_per_step"] / bare_ms - 1.0,
                "env_overhead_vs_replay": sumo_res["ms_per_step"] / replay["ms_per_step"] - 1.0,
                "backend_overhead_vs_replay": sumo_res["backend_ms_per_step"] / replay["ms_per_step"] - 1.0,
                "sumo_env_vs_highway_env": sumo_res["cpu_steps_per_s"] / hw["cpu_steps_per_s"],
            }
        )
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
