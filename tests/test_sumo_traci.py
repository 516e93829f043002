"""Several ``edsac/SumoHighway-v0`` envs in one process: the first on libsumo, the others on TraCI (a ``sumo``
subprocess each). Same episode per seed on both routes, independent simulations, libsumo handed on after a close, no
``sumo`` process left behind, and SB3's train env + ``EvalCallback`` env pattern. Real SUMO, tiny budgets (6 km road,
30 vehicles, <= 300 training steps).
"""

from __future__ import annotations

import gc
import os
import signal
import subprocess
from collections.abc import Callable, Iterator

import edsac_envs  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from edsac_envs.sumo_driver import SumoDriver
from edsac_envs.traffic.sumo_session import SumoSession

SMALL = {"road": {"length": 6000.0}, "traffic": {"vehicles_count": 30}}


@pytest.fixture
def make() -> Iterator[Callable[..., gym.Env]]:
    envs: list[gym.Env] = []

    def _make(config: dict | None = None) -> gym.Env:
        env = gym.make("edsac/SumoHighway-v0", config={**SMALL, **(config or {})})
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
    assert not SumoSession.active_in_process()


def _api(env: gym.Env) -> str:
    return env.unwrapped.session.api


def _sumo_process(env: gym.Env) -> subprocess.Popen:
    proc = env.unwrapped.session.libsumo.process
    assert proc is not None and proc.poll() is None
    return proc


def _gone(pid: int) -> bool:
    """Whether process ``pid`` no longer exists: exited *and* reaped (a zombie still answers signal 0)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def _lockstep(a: gym.Env, b: gym.Env, seed: int, n: int, policy: Callable[[dict, np.random.Generator], np.ndarray]) -> int:
    """Reset both envs with ``seed`` and step them alternately with the same actions; asserts the same episode.

    :return: the largest number of vehicles the observation held (so the comparison is not about an empty road)
    """
    oa, ia = a.reset(seed=seed)
    ob, ib = b.reset(seed=seed)
    rng = np.random.default_rng(seed)
    seen = 0
    for _ in range(n):
        for key in oa:
            np.testing.assert_allclose(oa[key], ob[key], rtol=0.0, atol=1e-5, err_msg=key)
        assert ia["failure"] == ib["failure"] is None
        seen = max(seen, int(oa["mask"].sum()))
        act = policy(oa, rng)
        oa, ra, ta, tra, ia = a.step(act)
        ob, rb, tb, trb, ib = b.step(act)
        assert ra == pytest.approx(rb, rel=1e-6, abs=1e-6) and (ta, tra) == (tb, trb)
        assert not (ta or tra), ia["failure"]
    assert a.unwrapped.backend.n_vehicles == b.unwrapped.backend.n_vehicles
    return seen


def test_second_env_runs_on_traci_and_gives_the_same_episode(make) -> None:
    a, b = make(), make()  # libsumo holds one simulation per process: the second env runs on TraCI
    assert (_api(a), _api(b)) == ("libsumo", "traci")
    _sumo_process(b)

    def small(obs: dict, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(-0.002, 0.002), rng.uniform(-0.5, 0.5)], dtype=np.float32)

    assert _lockstep(a, b, seed=3, n=30, policy=small) > 0  # policy ego: pose pushed, context read, recycling
    # SUMO-driver ego (its own subscription, lane-change modes), and resets reload both simulations
    da, db = SumoDriver(a), SumoDriver(b)
    assert _lockstep(a, b, seed=8, n=30, policy=lambda obs, rng: da.predict(obs)[0]) > 0
    assert db.predict(b.reset(seed=8)[0])[0].shape == (2,)
    # Two independent simulations: other seeds, other scenes, stepping one leaves the other's clock alone.
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=2)
    assert not np.array_equal(oa["vehicles"], ob["vehicles"])
    for _ in range(3):
        a.step(np.zeros(2, dtype=np.float32))
    b.step(np.zeros(2, dtype=np.float32))
    t_a = a.unwrapped.session.libsumo.simulation.getTime()
    t_b = b.unwrapped.session.libsumo.simulation.getTime()
    assert t_a == pytest.approx(t_b + 0.2)


def test_closing_hands_libsumo_on_and_reaps_sumo(make) -> None:
    a, b = make(), make()
    proc = _sumo_process(b)
    a.close()
    c = make()  # libsumo is free again: the next env takes it, the TraCI one keeps running
    assert (_api(b), _api(c)) == ("traci", "libsumo")
    b.reset(seed=0)
    c.reset(seed=0)
    assert b.step(np.zeros(2, dtype=np.float32))[4]["failure"] is None
    assert c.step(np.zeros(2, dtype=np.float32))[4]["failure"] is None
    b.close()
    assert proc.returncode is not None and _gone(proc.pid)  # exited and reaped: no zombie
    b.close()  # idempotent

    # A SUMO killed under a TraCI env: the episode ends as a simulator error, the next reset starts a new sumo.
    d = make()
    assert _api(d) == "traci"
    d.reset(seed=4)
    old = _sumo_process(d)
    os.kill(old.pid, signal.SIGKILL)
    _, reward, terminated, truncated, info = d.step(np.zeros(2, dtype=np.float32))
    assert info["failure"] == "simulator_error" and truncated and not terminated and reward == 0.0
    _, info = d.reset(seed=4)
    new = _sumo_process(d)
    assert info["failure"] is None and new.pid != old.pid and _gone(old.pid)
    assert d.step(np.zeros(2, dtype=np.float32))[4]["failure"] is None

    # An env dropped without close() still ends its sumo when it is garbage collected.
    e = gym.make("edsac/SumoHighway-v0", config=SMALL)
    assert _api(e) == "traci"
    pid = _sumo_process(e).pid
    del e
    gc.collect()
    assert _gone(pid)


def test_sync_vector_env_of_two_sumo_envs() -> None:
    venv = gym.vector.SyncVectorEnv([lambda: gym.make("edsac/SumoHighway-v0", config=SMALL)] * 2)
    try:
        assert [env.unwrapped.session.api for env in venv.envs] == ["libsumo", "traci"]
        obs, _ = venv.reset(seed=[5, 5])
        for _ in range(5):
            np.testing.assert_allclose(obs["vehicles"][0], obs["vehicles"][1], rtol=0.0, atol=1e-5)
            obs, _, _, _, info = venv.step(np.zeros((2, 2), dtype=np.float32))
            assert list(info["failure"]) == [None, None]
    finally:
        venv.close()
    assert not SumoSession.active_in_process()


def test_train_env_and_eval_callback_env_in_one_process(tmp_path) -> None:
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_edsac import EDSAC

    cfg = {**SMALL, "max_episode_steps": 60}
    train = make_vec_env("edsac/SumoHighway-v0", n_envs=1, seed=0, env_kwargs={"config": cfg})
    evaluation = make_vec_env("edsac/SumoHighway-v0", n_envs=1, seed=1, env_kwargs={"config": cfg})
    try:
        assert train.get_attr("session")[0].api == "libsumo" and evaluation.get_attr("session")[0].api == "traci"
        callback = EvalCallback(evaluation, eval_freq=100, n_eval_episodes=1, log_path=str(tmp_path), verbose=0)
        model = EDSAC(
            "MultiInputPolicy",
            train,
            learning_starts=100,
            batch_size=32,
            buffer_size=1000,
            seed=0,
            policy_kwargs=dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16])),
        )
        model.learn(300, callback=callback)
        assert model.num_timesteps == 300
        assert callback.evaluations_timesteps == [100, 200, 300]
        results = np.array(callback.evaluations_results)
        assert results.shape == (3, 1) and np.isfinite(results).all()
        assert all(length >= 1 for (length,) in callback.evaluations_length)
    finally:
        train.close()
        evaluation.close()
    assert not SumoSession.active_in_process()
