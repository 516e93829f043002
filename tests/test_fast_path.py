"""The learner's fast path (sb3_edsac.fast_path): bf16 feature net inside updates only, fallbacks, threads, round trips.

bf16 is forced where a test needs it (``native_bf16`` patched to True): torch's CPU autocast computes bf16 on any
CPU (emulated where AMX / AVX512-BF16 are missing), so these tests check behaviour, not speed, on every machine.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from torch import nn

from sb3_edsac import EDSAC, ESCExtractor, fast_path
from sb3_edsac.harness.export import build_deployable
from sb3_edsac.toy_envs import SetToyEnv

ENV_KWARGS = dict(n_max=6, d1=4, d2=3, min_vehicles=1)
SMALL = {"net_arch": [32, 32], "features_extractor_kwargs": {"net_arch": [32, 32]}}
# One SGD step of E-DSAC with a bf16 feature net vs float32, same batch and noise: relative L2 difference of each
# parameter group's step. Measured 2e-3 to 4e-3 for the encoder and heads (bf16 keeps 8 significant bits); the bound leaves
# a margin for other seeds and CPUs, and is far below what a wrong update (e.g. a row counted twice) gives.
STEP_RTOL = 0.03
# Features (pooled encodings, float32 out of a bf16 h) vs float32, relative to their scale.
FEATURE_RTOL = 0.02


def set_space(n_max: int = 6, d1: int = 4, d2: int = 3) -> spaces.Dict:
    return spaces.Dict(
        {
            "vehicles": spaces.Box(-np.inf, np.inf, (n_max, d1), np.float32),
            "mask": spaces.Box(0.0, 1.0, (n_max,), np.float32),
            "ego": spaces.Box(-np.inf, np.inf, (d2,), np.float32),
        }
    )


def random_batch(gen: th.Generator, batch: int = 64, n_max: int = 6, d1: int = 4, d2: int = 3) -> dict[str, th.Tensor]:
    """Real rows first (counts 0..n_max), padded rows zeros."""
    counts = th.arange(batch) % (n_max + 1)
    mask = (th.arange(n_max).expand(batch, n_max) < counts[:, None]).float()
    vehicles = th.randn(batch, n_max, d1, generator=gen) * mask[..., None]
    return {"vehicles": vehicles, "mask": mask, "ego": th.randn(batch, d2, generator=gen)}


@pytest.fixture
def native(monkeypatch: pytest.MonkeyPatch):
    """Set what the machine reports about native bf16 (and forget earlier fallback warnings)."""
    monkeypatch.setattr(fast_path, "_FALLBACK_WARNED", set())

    def set_native(value: bool) -> None:
        monkeypatch.setattr(fast_path, "native_bf16", lambda device_type: value)

    return set_native


def make_edsac(precision: str, seed: int = 0, **kwargs) -> EDSAC:
    """Small E-DSAC on the toy set env with 300 identical random transitions in its buffer (no training yet)."""
    env = make_vec_env(SetToyEnv, n_envs=1, seed=seed, env_kwargs=ENV_KWARGS)
    policy_kwargs = {**SMALL, "features_extractor_kwargs": {**SMALL["features_extractor_kwargs"], "precision": precision}}
    policy_kwargs.update(kwargs.pop("policy_kwargs", {}))
    model = EDSAC("MultiInputPolicy", env, learning_starts=0, batch_size=64, seed=seed, policy_kwargs=policy_kwargs, **kwargs)
    rng = np.random.default_rng(seed)
    obs = env.reset()
    for _ in range(300):
        action = rng.uniform(-1, 1, (1, 2)).astype(np.float32)
        next_obs, reward, done, infos = env.step(action)
        model.replay_buffer.add(obs, next_obs, action, reward, done, infos)
        obs = next_obs
    model.set_logger(configure(None, [""]))
    return model


def record_dtypes(model: EDSAC) -> tuple[dict[int, set[th.dtype]], list]:
    """Forward hooks on every module of the policy: ``id(module)`` -> output dtypes seen."""
    seen: dict[int, set[th.dtype]] = {}
    handles = []
    for module in model.policy.modules():

        def hook(m, _inp, out):
            outs = out if isinstance(out, tuple) else (out,)
            seen.setdefault(id(m), set()).update(o.dtype for o in outs if isinstance(o, th.Tensor))

        handles.append(module.register_forward_hook(hook))
    return seen, handles


def ids(module: nn.Module) -> set[int]:
    return {id(m) for m in module.modules()}


def numpy_obs(model: EDSAC, n: int) -> dict[str, np.ndarray]:
    return {k: v.numpy() for k, v in model.replay_buffer.sample(n).observations.items()}


# --- keywords and resolution -------------------------------------------------------------------------------------


def test_bad_precision_is_a_clear_error():
    with pytest.raises(ValueError, match=r"precision must be one of \('auto', 'bf16', 'fp32'\), got 'fp16'"):
        ESCExtractor(set_space(), precision="fp16")
    with pytest.raises(ValueError, match="precision must be one of"):
        fast_path.resolve_precision("BF16", "cpu")


def test_resolution_follows_the_hardware(native):
    native(True)
    assert fast_path.resolve_precision("auto", "cpu") == "bf16"
    assert fast_path.resolve_precision("bf16", "cpu") == "bf16"
    assert fast_path.resolve_precision("fp32", "cpu") == "fp32"
    native(False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "auto" falls back silently: float32 is the reference, not a slowdown
        assert fast_path.resolve_precision("auto", "cpu") == "fp32"


def test_bf16_without_native_support_falls_back_to_float32_with_a_warning(native):
    native(False)
    extractor = ESCExtractor(set_space(), net_arch=(16,), precision="bf16")
    seen: list[th.dtype] = []
    extractor.h.register_forward_hook(lambda _m, _i, out: seen.append(out.dtype))
    with pytest.warns(fast_path.FastPathWarning, match="no native bf16"), fast_path.update_scope():
        extractor(random_batch(th.Generator().manual_seed(0)))
    assert extractor.resolved_precision("cpu") == "fp32"
    assert seen == [th.float32]  # no emulated bf16: it would be slower than float32


def test_native_bf16_on_cpu_needs_the_cpu_flags(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(fast_path, "cpu_flags", lambda: frozenset({"avx512f", "avx2"}))
    assert not fast_path.native_bf16("cpu")
    assert not fast_path.native_bf16("mps")
    monkeypatch.setattr(fast_path, "cpu_flags", lambda: frozenset({"avx512f", "amx_bf16"}))
    assert fast_path.native_bf16("cpu") == bool(th.ops.mkldnn._is_mkldnn_bf16_supported())


def test_bucket_rows_rounds_up_by_at_most_one_part_in_32():
    sizes = [fast_path.bucket_rows(n) for n in range(0, 5000)]
    assert sizes[:64] == list(range(64))  # small batches (acting, tests) are not padded
    assert all(b >= n and b - n <= n / 32 for n, b in enumerate(sizes))
    assert len({fast_path.bucket_rows(n) for n in range(2900, 3400)}) <= 10  # a few kernel shapes, not 500


# --- where bf16 runs ---------------------------------------------------------------------------------------------


def test_bf16_touches_only_the_feature_net_and_only_inside_updates(native, monkeypatch: pytest.MonkeyPatch):
    native(True)
    model = make_edsac("auto", policy_delay=1)  # actor and alpha updates in the same step as the critic's
    losses: list[th.dtype] = []
    from sb3_edsac.dsac import dsac as dsac_module

    objective = dsac_module.critic_objective

    def recorded(*args, **kwargs):
        loss = objective(*args, **kwargs)
        losses.append(loss.dtype)
        return loss

    monkeypatch.setattr(dsac_module, "critic_objective", recorded)
    seen, _ = record_dtypes(model)
    model.train(gradient_steps=1, batch_size=64)

    online, target = model.critic.features_extractor.h, model.critic_target.features_extractor.h
    h_layers = ids(online) | ids(target)
    assert ids(online) <= set(seen) and ids(target) <= set(seen)  # the online pass (with gradient) and the target pass
    assert all(seen[i] == {th.bfloat16} for i in h_layers)  # (no gradient) both ran in bf16, every layer
    heads = [
        model.critic.q_networks[0],
        model.critic_target.q_networks[0],
        model.actor.latent_pi,
        model.actor.mu,
        model.actor.log_std,
        model.actor_target.latent_pi,
        model.critic.features_extractor,
    ]
    assert all(id(m) in seen for m in heads)
    others = {i: d for i, d in seen.items() if i not in h_layers}
    assert all(d == {th.float32} for d in others.values())  # pooled state, critic and actor heads: float32
    assert losses == [th.float32]
    assert model.logger.name_to_value["train/actor_loss"] != 0  # the actor and alpha updates ran too
    for p in model.policy.parameters():  # master weights and their gradients stay float32
        assert p.dtype == th.float32 and (p.grad is None or p.grad.dtype == th.float32)

    # Acting (predict) is inference: float32 everywhere, as the exported module.
    seen.clear()
    model.predict(numpy_obs(model, 4), deterministic=True)
    assert seen[id(model.actor.features_extractor.h[0])] == {th.float32}


def test_fp32_keyword_keeps_the_feature_net_in_float32(native):
    native(True)
    model = make_edsac("fp32")
    seen, _ = record_dtypes(model)
    model.train(gradient_steps=1, batch_size=64)
    assert seen[id(model.critic.features_extractor.h[0])] == {th.float32}
    assert seen[id(model.critic_target.features_extractor.h[0])] == {th.float32}


def test_bf16_features_ignore_padding_and_match_float32(native):
    native(True)
    th.manual_seed(0)
    extractor = ESCExtractor(set_space(), net_arch=(32, 32), precision="bf16")
    gen = th.Generator().manual_seed(1)
    obs = random_batch(gen, batch=200)  # ~600 real rows: the bf16 path pads them to a bucket size
    junk = dict(obs, vehicles=th.where(obs["mask"][..., None] > 0.5, obs["vehicles"], th.full_like(obs["vehicles"], th.inf)))
    with fast_path.update_scope():
        fast = extractor(obs)
        fast_junk = extractor(junk)
        fast_junk.sum().backward()
    reference = extractor(obs)  # outside the scope: float32
    assert fast.dtype == th.float32
    assert th.equal(fast, fast_junk)  # padded contents (inf) never reach the pooled state
    assert all(th.isfinite(p.grad).all() for p in extractor.parameters())
    err = (fast - reference).norm() / reference.norm()
    assert 0 < err < FEATURE_RTOL  # bf16 did run (not bit-equal), within its rounding
    # The pooling adds float32 copies of h's bf16 outputs (a bf16 sum would round every partial sum to 8 bits).
    batch_idx, row_idx = (obs["mask"] > 0.5).nonzero(as_tuple=True)
    rows = obs["vehicles"][batch_idx, row_idx]
    padded = th.cat([rows, rows.new_zeros(fast_path.bucket_rows(len(rows)) - len(rows), rows.shape[1])])
    with th.no_grad(), th.autocast("cpu", dtype=th.bfloat16):
        enc = extractor.h(padded)
    pooled = th.zeros(len(fast), extractor.encoding_dim).index_add(0, batch_idx, enc[: len(rows)].float())
    assert th.equal(fast[:, : extractor.encoding_dim], pooled)


def _one_step(precision: str) -> tuple[dict[str, th.Tensor], dict[str, float]]:
    """Parameter steps of one SGD update of the same model on the same batch and noise, by parameter group."""
    model = make_edsac(
        precision,
        policy_delay=1,
        learning_rate=1e-2,
        actor_learning_rate=1e-2,
        critic_learning_rate=1e-2,
        ent_coef_learning_rate=1e-2,
        policy_kwargs={"optimizer_class": th.optim.SGD},
    )
    th.manual_seed(123)  # the same initial weights for both precisions
    with th.no_grad():
        for p in model.policy.parameters():
            p.copy_(th.randn(p.shape) / max(p.shape[-1], 1) ** 0.5)
        model.policy.critic_target.load_state_dict(model.policy.critic.state_dict())
        model.policy.actor_target.load_state_dict(model.policy.actor.state_dict())
    groups = {
        "encoder": list(model.critic.features_extractor.parameters()),
        "critic": list(model.critic.q_networks.parameters()),
        "actor": [*model.actor.latent_pi.parameters(), *model.actor.mu.parameters(), *model.actor.log_std.parameters()],
    }
    before = {g: th.cat([p.detach().flatten() for p in params]) for g, params in groups.items()}
    np.random.seed(5)  # the replay buffer's sample
    th.manual_seed(5)  # target noise, actions
    model.train(gradient_steps=1, batch_size=64)
    steps = {g: th.cat([p.detach().flatten() for p in params]) - before[g] for g, params in groups.items()}
    logged = {k: float(v) for k, v in model.logger.name_to_value.items() if k.startswith("train/")}
    return steps, logged


def test_fast_update_matches_the_float32_update(native):
    native(True)
    fast, fast_log = _one_step("auto")
    ref, ref_log = _one_step("fp32")
    again, _ = _one_step("fp32")
    for group in ref:
        assert th.equal(again[group], ref[group])  # the comparison is deterministic: differences are bf16's
        assert ref[group].norm() > 0
        err = float((fast[group] - ref[group]).norm() / ref[group].norm())
        assert 0 < err < STEP_RTOL, (group, err)
    for key in ("train/critic_loss", "train/q_mean", "train/sigma_mean", "train/actor_loss"):
        assert fast_log[key] == pytest.approx(ref_log[key], rel=STEP_RTOL, abs=1e-4), key


def test_export_stays_float32_and_matches_predict(native):
    native(True)
    model = make_edsac("bf16")
    model.learn(20)  # bf16 updates
    module = build_deployable(model)
    assert all(p.dtype == th.float32 for p in module.parameters())
    obs = numpy_obs(model, 32)
    actions, _ = model.predict(obs, deterministic=True)
    with th.no_grad():
        exported = module(*(th.as_tensor(obs[k]) for k in ("vehicles", "mask", "ego"))).numpy()
    np.testing.assert_allclose(exported, actions, rtol=0, atol=1e-6)


# --- round trips -------------------------------------------------------------------------------------------------


def test_keywords_round_trip_through_save_and_load(tmp_path: Path, native):
    native(True)
    model = make_edsac("fp32", torch_threads=1)
    model.learn(10)
    model.save(tmp_path / "model.zip")
    loaded = EDSAC.load(tmp_path / "model.zip", env=model.get_env())
    assert loaded.policy.critic.features_extractor.precision == "fp32"
    assert loaded.policy.critic_target.features_extractor.precision == "fp32"
    assert loaded.torch_threads == 1
    assert loaded.policy_kwargs["features_extractor_kwargs"]["precision"] == "fp32"
    seen, _ = record_dtypes(loaded)
    loaded.learn(3)
    assert seen[id(loaded.critic_target.features_extractor.h[0])] == {th.float32}  # ran in the updates only


def test_zoo_style_policy_kwargs_carry_the_precision(tmp_path: Path, native):
    native(True)
    config = yaml.safe_load((Path(__file__).resolve().parents[1] / "zoo_configs" / "edsac.yml").read_text())
    text, n = re.subn(
        r"features_extractor_kwargs=dict\(",
        "features_extractor_kwargs=dict(precision='fp32', ",
        config["edsac/Highway-v0"]["policy_kwargs"],
    )
    assert n == 1, text
    policy_kwargs = eval(text, {"nn": nn, "dict": dict})  # what the zoo does with the YAML string
    policy_kwargs["net_arch"] = [16]
    policy_kwargs["features_extractor_kwargs"]["net_arch"] = [16]
    env = make_vec_env(SetToyEnv, n_envs=1, seed=0, env_kwargs=ENV_KWARGS)
    model = EDSAC("MultiInputPolicy", env, policy_kwargs=policy_kwargs, learning_starts=5, batch_size=8)
    model.learn(10)
    model.save(tmp_path / "zoo.zip")
    loaded = EDSAC.load(tmp_path / "zoo.zip", env=env)
    assert loaded.policy.critic.features_extractor.precision == "fp32"
    assert loaded.policy.critic.features_extractor.resolved_precision("cpu") == "fp32"


# --- threads -----------------------------------------------------------------------------------------------------


def test_update_scope_sets_the_learner_threads_and_restores_them(monkeypatch: pytest.MonkeyPatch):
    start = th.get_num_threads()
    monkeypatch.delenv(fast_path.THREADS_ENV, raising=False)
    other = 1 if start > 1 else 2
    with fast_path.update_scope():
        assert th.get_num_threads() == start and fast_path.in_update()  # None: the process's setting
    with fast_path.update_scope(other):
        assert th.get_num_threads() == other
    assert th.get_num_threads() == start and not fast_path.in_update()
    monkeypatch.setenv(fast_path.THREADS_ENV, str(other))
    with fast_path.update_scope():
        assert th.get_num_threads() == other
    monkeypatch.setenv(fast_path.THREADS_ENV, "auto")
    assert fast_path.learner_threads() == len(os.sched_getaffinity(0))
    assert th.get_num_threads() == start


def test_dsac_updates_run_with_torch_threads_and_acting_keeps_the_process_setting(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv(fast_path.THREADS_ENV, raising=False)
    start = th.get_num_threads()
    other = 1 if start > 1 else 2
    model = make_edsac("fp32", torch_threads=other)
    threads: list[tuple[bool, int]] = []
    model.actor.latent_pi.register_forward_hook(lambda *_: threads.append((fast_path.in_update(), th.get_num_threads())))
    model.learn(4)  # acting, then an update, per step; the actor's own update every second step
    assert {t for in_update, t in threads if in_update} == {other}
    assert {t for in_update, t in threads if not in_update} == {start}
    assert th.get_num_threads() == start


@pytest.mark.parametrize("value", [0, -1, "two", 1.5, True])
def test_bad_thread_settings_are_clear_errors(value, monkeypatch: pytest.MonkeyPatch):
    with pytest.raises(ValueError, match="torch_threads must be None, 'auto' or an int >= 1"):
        fast_path.learner_threads(value)
    monkeypatch.setenv(fast_path.THREADS_ENV, "x")
    with pytest.raises(ValueError, match=fast_path.THREADS_ENV):
        fast_path.learner_threads()


def test_bad_torch_threads_keyword_fails_at_construction():
    with pytest.raises(ValueError, match="torch_threads must be None, 'auto' or an int >= 1, got 0"):
        make_edsac("fp32", torch_threads=0)


@pytest.mark.parametrize("name", ["ESAC", "ETD3", "EDDPG"])
def test_presets_run_their_feature_net_in_bf16_inside_sb3_updates(native, name: str):
    """E-SAC/E-TD3/E-DDPG use SB3's own train(): the fast path must reach their ESC encoder too (and only in updates)."""
    import sb3_edsac

    native(True)
    env = make_vec_env(SetToyEnv, n_envs=1, seed=0, env_kwargs=ENV_KWARGS)
    model = getattr(sb3_edsac, name)("MultiInputPolicy", env, learning_starts=0, batch_size=32, seed=0, policy_kwargs=SMALL)
    model.learn(64)  # fills the buffer (and trains); the checked update follows
    seen, _ = record_dtypes(model)
    model.train(gradient_steps=1, batch_size=32)
    h = model.critic.features_extractor.h
    assert seen[id(h[0])] == {th.bfloat16}
    assert seen[id(model.critic.q_networks[0])] == {th.float32}
    seen.clear()
    model.predict(numpy_obs(model, 4), deterministic=True)
    assert all(d == {th.float32} for d in seen.values())
