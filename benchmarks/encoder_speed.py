"""E-DSAC's cost: gradient updates per second and ``model.learn`` env steps per second, fast path vs float32, against
DSAC + FixedPermutationExtractor (k = 6) and SB3 SAC with the same state and nets, all measured in one run.

Models (all 5 x 128 GELU actor and critic nets, batch 256):

- ``E-DSAC fast``: E-DSAC (ESC over all real rows of N_max = 20, feature net 5 x 128 GELU -> 121) with the defaults,
  i.e. ``precision="auto"``: the feature net in bf16 autocast inside updates where the CPU has AMX / AVX512-BF16;
- ``E-DSAC fp32``: the same model with ``features_extractor_kwargs=dict(precision="fp32")``;
- ``DSAC-FP``: DSAC-v1 on the fixed-permutation state of the 6 nearest rows, encoder shared as in E-DSAC;
- ``SAC-FP``: SB3's SAC on the same fixed-permutation state, same nets (SB3 defaults otherwise);
- optional (``--models``): ``E-DSAC (M=6)`` (ESC over the 6 nearest rows, fast path), ``DSAC-MLP`` (an MLP on the
  flattened Dict), ``E-DSAC fast 2T`` (the fast path with ``torch_threads=2``).

Phases, each interleaved over the models (A, B, C, A, B, C, ...; medians reported):

1. updates/s: ``model.train`` on a replay buffer of 2000 random transitions of ``SetToyEnv`` with the paper's
   observation shape (20 x 6 rows, mask, 20-d ego) and 4 to 20 real rows (mean 12);
2. env steps/s of ``model.learn`` on ``edsac/Highway-v0`` with one env in the process, one update per step
   (``train_freq=1``, ``gradient_steps=1``), after ``--learning-starts`` steps of warm-up;
3. this machine's GEMM peak (a 4096^3 ``torch.mm`` in float32 and bf16, best of 3) and the matmul FLOPs of one
   update (``torch.utils.flop_counter``), giving the fraction of the peak each update reaches.

``--profile N`` adds a torch.profiler breakdown of N updates of each E-DSAC model (h = the feature net: ops on more
than 2 x batch rows; heads = everything on batch rows) and the replay buffer's share. ``--feature-net`` times the
feature net alone (forward + backward on ~3000 rows) in float32 / bf16 (row counts bucketed or not), eager and
``torch.compile``, with the compile time.

    python benchmarks/encoder_speed.py                     # ~4 min on 2 shared vCPUs
    python benchmarks/encoder_speed.py --profile 50 --steps 0 --learn-steps 0
    python benchmarks/encoder_speed.py --feature-net
"""

from __future__ import annotations

import collections
import os
import statistics
import sys
import time
from typing import Any

import numpy as np
import torch as th
from _common import fill_buffer, machine, time_updates, timing_parser, write_json
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.torch_layers import CombinedExtractor
from torch.utils.flop_counter import FlopCounterMode

from sb3_edsac import DSAC, EDSAC, FixedPermutationExtractor, fast_path
from sb3_edsac.encoders.esc import PAPER_NET_ARCH, feature_net
from sb3_edsac.toy_envs import SetToyEnv

NET = list(PAPER_NET_ARCH)
DEFAULT_MODELS = ["E-DSAC fast", "E-DSAC fp32", "DSAC-FP", "SAC-FP"]
ALL_MODELS = [*DEFAULT_MODELS, "E-DSAC (M=6)", "DSAC-MLP", "E-DSAC fast 2T"]


def toy_env() -> Any:
    return make_vec_env(SetToyEnv, n_envs=1, seed=0, env_kwargs=dict(n_max=20, d1=6, d2=20, min_vehicles=4))


def highway_env() -> Any:
    import edsac_envs  # noqa: F401  (registers edsac/Highway-v0)

    return make_vec_env("edsac/Highway-v0", n_envs=1, seed=0)


def build(name: str, env: Any, batch_size: int, learning_starts: int = 0) -> BaseAlgorithm:
    """One of :data:`ALL_MODELS` on ``env``.

    :param name: model name
    :param env: the vec env
    :param batch_size: minibatch size (samples)
    :param learning_starts: env steps before the first update
    :return: the model (seed 0)
    """
    common: dict[str, Any] = dict(batch_size=batch_size, learning_starts=learning_starts, seed=0)
    if name.startswith("E-DSAC"):
        extractor: dict[str, Any] = {}
        if name == "E-DSAC fp32":
            extractor["precision"] = "fp32"
        if name == "E-DSAC (M=6)":
            extractor["nearest_k"] = 6
        threads = 2 if name.endswith("2T") else None
        return EDSAC(
            "MultiInputPolicy", env, policy_kwargs=dict(features_extractor_kwargs=extractor), torch_threads=threads, **common
        )
    kwargs: dict[str, Any] = dict(net_arch=NET, activation_fn=th.nn.GELU)
    if name == "SAC-FP":
        return SAC(
            "MultiInputPolicy", env, policy_kwargs=dict(kwargs, features_extractor_class=FixedPermutationExtractor), **common
        )
    kwargs["share_features_extractor"] = True
    kwargs["features_extractor_class"] = FixedPermutationExtractor if name == "DSAC-FP" else CombinedExtractor
    if name not in ("DSAC-FP", "DSAC-MLP"):
        raise ValueError(f"unknown model {name!r}; choose from {ALL_MODELS}")
    return DSAC("MultiInputPolicy", env, variant="v1", policy_kwargs=kwargs, **common)


def random_action(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1, 1, (1, 2)).astype(np.float32)


def time_learn(models: dict[str, BaseAlgorithm], steps: int, rounds: int, warmup: int) -> dict[str, list[float]]:
    """Env steps per second of ``model.learn`` in interleaved rounds, after ``warmup`` steps of each model.

    :param models: name -> model (learning_starts below ``warmup``)
    :param steps: env steps per timed round
    :param rounds: rounds
    :param warmup: env steps of the first, untimed ``learn`` call
    :return: name -> steps/s of each round
    """
    for model in models.values():
        model.learn(warmup)
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(rounds):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates[name].append(steps / (time.perf_counter() - t0))
    return rates


def gemm_gflops(dtype: th.dtype, n: int = 4096, repeats: int = 3) -> float:
    """Best of ``repeats`` n x n x n ``torch.mm`` in ``dtype`` (GFLOP/s, 2 n^3 FLOPs each).

    :param dtype: float32 or bfloat16
    :param n: matrix size
    :param repeats: timed calls (after one warm-up call)
    :return: GFLOP/s
    """
    a, b = th.randn(n, n).to(dtype), th.randn(n, n).to(dtype)
    th.mm(a, b)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        th.mm(a, b)
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best / 1e9


def update_flops(model: BaseAlgorithm, batch_size: int, updates: int = 10) -> float:
    """Matmul FLOPs of one gradient update (mean over ``updates``), counted by ``torch.utils.flop_counter``.

    :param model: a model with a filled buffer
    :param batch_size: minibatch size
    :param updates: updates counted (even, so the actor's every-second-step update is averaged in)
    :return: FLOPs per update
    """
    counter = FlopCounterMode(display=False)
    with counter:
        model.train(gradient_steps=updates, batch_size=batch_size)
    return counter.get_total_flops() / updates


def profile_updates(model: BaseAlgorithm, updates: int, batch_size: int) -> dict[str, float]:
    """ms per update by category from torch.profiler (self CPU time of each op), plus the replay buffer's sampling.

    h (the feature net) = matmuls, GELUs and casts/copies with an input dimension above 2 x batch (its rows); heads =
    the other matmuls and GELUs (actor and critics on batch rows); optimizer = everything under ``Optimizer.step`` /
    ``zero_grad``; other ops = indexing, pooling, losses, Polyak updates; untracked = the wall time of the profiled
    updates not spent in any op (Python, numpy, the profiler itself).

    :param model: a model with a filled buffer
    :param updates: profiled updates
    :param batch_size: minibatch size
    :return: category -> ms per update
    """
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        t0 = time.perf_counter()
        model.train(gradient_steps=updates, batch_size=batch_size)
        wall = time.perf_counter() - t0
    shares: collections.Counter[str] = collections.Counter()
    for event in prof.events():
        parent, in_optimizer = event.cpu_parent, event.name.startswith("Optimizer.")
        while parent is not None and not in_optimizer:
            in_optimizer = parent.name.startswith("Optimizer.")
            parent = parent.cpu_parent
        name = event.name
        shapes = [s for s in (event.input_shapes or []) if isinstance(s, list)]
        on_rows = any(dim > 2 * batch_size for s in shapes for dim in s)
        if in_optimizer:
            key = "optimizer"
        elif name in ("aten::mm", "aten::addmm", "aten::bmm"):
            key = "h matmul" if on_rows else "heads matmul"
        elif "gelu" in name:
            key = "h GELU" if on_rows else "heads GELU"
        elif on_rows and name in ("aten::copy_", "aten::_to_copy", "aten::cat"):
            key = "h casts/copies"
        else:
            key = "other ops"
        shares[key] += event.self_cpu_time_total / 1000 / updates
    shares["untracked"] = max(wall * 1000 / updates - sum(shares.values()), 0.0)
    t0 = time.perf_counter()
    for _ in range(updates):
        model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)  # type: ignore[union-attr]
    shares["(replay sampling, part of other ops + untracked)"] = (time.perf_counter() - t0) * 1000 / updates
    return dict(shares)


def feature_net_speed(rounds: int, rows: int = 3000) -> dict[str, Any]:
    """The feature net alone: forward + backward on ~``rows`` rows (row count drawn per call), float32 / bf16 (bucketed
    as the fast path does, and unbucketed: a new row count every call), eager / ``torch.compile`` (inductor,
    ``dynamic=True``); ms per call (median of rounds) and the cold compile seconds (inductor's caches disabled) of the
    first call's forward and backward graphs.

    :param rounds: timed rounds of 20 calls
    :param rows: mean row count
    :return: results
    """
    h = feature_net(6, 121, NET, th.nn.GELU)
    gen = th.Generator().manual_seed(0)

    def call(f: Any, bf16: bool, bucket: bool = True) -> None:
        n = rows - 150 + int(th.randint(0, 300, (1,), generator=gen))
        x = th.randn(fast_path.bucket_rows(n) if bf16 and bucket else n, 6, generator=gen)
        with th.autocast("cpu", dtype=th.bfloat16, enabled=bf16):
            y = f(x)
        y[:n].float().sum().backward()

    variants: dict[str, tuple[Any, ...]] = {"fp32": (h, False), "bf16": (h, True), "bf16 unbucketed": (h, True, False)}
    compile_s: dict[str, Any] = {}
    for name, bf16 in (("fp32 compile", False), ("bf16 compile", True)):
        try:
            import torch._inductor.config as inductor_config

            inductor_config.force_disable_caches = True  # cold compile times, as on a fresh machine
            compiled = th.compile(h, dynamic=True)
            t0 = time.perf_counter()
            call(compiled, bf16)
            compile_s[name] = time.perf_counter() - t0
            variants[name] = (compiled, bf16)
        except Exception as err:  # no C++ compiler / inductor backend: say so and go on
            compile_s[name] = f"unavailable: {type(err).__name__}: {err}"
            print(f"torch.compile unavailable ({name}): {err}")
    ms: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(rounds):
        for name, variant in variants.items():
            t0 = time.perf_counter()
            for _ in range(20):
                call(*variant)
            ms[name].append((time.perf_counter() - t0) * 1000 / 20)
    return {
        "ms_per_call_median": {n: statistics.median(v) for n, v in ms.items()},
        "ms_rounds": ms,
        "compile_seconds": compile_s,
    }


def main() -> None:
    parser = timing_parser(__doc__, steps=100)
    parser.add_argument("--models", nargs="+", default=DEFAULT_MODELS, choices=ALL_MODELS)
    parser.add_argument("--learn-steps", type=int, default=200, help="env steps per timed learn round (0: skip)")
    parser.add_argument("--learn-rounds", type=int, default=3)
    parser.add_argument("--learning-starts", type=int, default=300, help="warm-up env steps of the learn phase")
    parser.add_argument("--profile", type=int, default=0, help="profile this many updates of each E-DSAC model")
    parser.add_argument("--feature-net", action="store_true", help="only time the feature net alone (incl. compile)")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    command = "python " + " ".join(sys.argv)
    load = {"start": [round(x, 2) for x in os.getloadavg()]}
    payload: dict[str, Any] = {
        "command": command,
        "machine": machine(),
        "load_average": load,
        "native_bf16_cpu": fast_path.native_bf16("cpu"),
    }

    if args.feature_net:
        payload["feature_net"] = result = feature_net_speed(args.rounds)
        print("| feature net fwd+bwd | ms per call |\n|---|---|")
        for name, v in result["ms_per_call_median"].items():
            print(f"| {name} | {v:.2f} |")
        print("compile seconds:", result["compile_seconds"])
        load["end"] = [round(x, 2) for x in os.getloadavg()]
        print("written", write_json("encoder_speed_feature_net.json", payload))
        return

    models = {name: build(name, toy_env(), args.batch_size) for name in args.models}
    for model in models.values():
        fill_buffer(model, 2000, random_action)
        model.set_logger(configure(None, [""]))
    if args.steps > 0:
        rates = time_updates(models, args.steps, args.rounds, args.batch_size)
        payload["updates_per_s_rounds"] = rates
        payload["updates_per_s_median"] = {n: statistics.median(r) for n, r in rates.items()}
    flops = {name: update_flops(model, args.batch_size) for name, model in models.items()}
    payload["matmul_gflop_per_update"] = {n: f / 1e9 for n, f in flops.items()}
    if args.profile:
        payload["profile_ms_per_update"] = {
            name: profile_updates(model, args.profile, args.batch_size)
            for name, model in models.items()
            if name.startswith("E-DSAC") or name == "DSAC-FP"
        }
    del models

    if args.learn_steps > 0:
        learners = {name: build(name, highway_env(), args.batch_size, args.learning_starts) for name in args.models}
        warmup = args.learning_starts + 20
        steps_rates = time_learn(learners, args.learn_steps, args.learn_rounds, warmup)
        payload["learn_steps_per_s_rounds"] = steps_rates
        payload["learn_steps_per_s_median"] = {n: statistics.median(r) for n, r in steps_rates.items()}
        buffer = next(iter(learners.values())).replay_buffer
        filled = buffer.observations["mask"][: buffer.size()]  # type: ignore[index, union-attr]
        payload["highway_mean_real_rows"] = float((filled > 0.5).sum(axis=-1).mean())
        del learners

    peak = {"float32": gemm_gflops(th.float32), "bfloat16": gemm_gflops(th.bfloat16)}
    payload["gemm_peak_gflops"] = peak
    load["end"] = [round(x, 2) for x in os.getloadavg()]
    report(payload)
    print("written", write_json("encoder_speed.json", payload))


def report(payload: dict[str, Any]) -> None:
    """Print the Markdown tables of a run.

    :param payload: the results dict of :func:`main`
    """
    upd = payload.get("updates_per_s_median", {})
    learn = payload.get("learn_steps_per_s_median", {})
    flops = payload["matmul_gflop_per_update"]
    peak = payload["gemm_peak_gflops"]
    print(
        f"GEMM peak (4096^3 torch.mm): float32 {peak['float32']:.0f} GFLOP/s, bf16 {peak['bfloat16']:.0f} GFLOP/s; "
        f"load average {payload['load_average']}"
    )
    print("| model | updates/s | vs DSAC-FP | learn env steps/s | vs E-DSAC fp32 | matmul GFLOP/update | % of GEMM peak |")
    print("|---|---|---|---|---|---|---|")
    for name in flops:
        u = upd.get(name, float("nan"))
        s = learn.get(name, float("nan"))
        fp = upd.get("DSAC-FP", float("nan"))
        ref = learn.get("E-DSAC fp32", float("nan"))
        dtype = "bfloat16" if "fast" in name or name == "E-DSAC (M=6)" else "float32"
        frac = 100 * flops[name] * u / peak[dtype]  # GFLOP/update x updates/s vs GFLOP/s
        print(f"| {name} | {u:.1f} | {u / fp:.2f}x | {s:.1f} | {s / ref:.2f}x | {flops[name]:.2f} | {frac:.0f}% ({dtype}) |")
    for name, shares in payload.get("profile_ms_per_update", {}).items():
        total = sum(v for k, v in shares.items() if not k.startswith("("))
        print(
            f"profile {name}: {total:.1f} ms/update: "
            + ", ".join(f"{k} {v:.1f} ms ({100 * v / total:.0f}%)" for k, v in sorted(shares.items(), key=lambda kv: -kv[1]))
        )


if __name__ == "__main__":
    main()
