"""n-step returns for Dict observations: known answers on a hand-built buffer, and the same samples as SB3's own
``NStepReplayBuffer`` (Box observations) on random episodes with terminations, timeouts and a wrapped-around buffer."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_edsac import DSAC, ESAC, ETD3
from sb3_edsac.buffers import NStepDictReplayBuffer, grow_replay_buffer
from sb3_edsac.toy_envs import SetToyEnv

BOX = spaces.Box(-10.0, 10.0, shape=(3,), dtype=np.float32)
ACT = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def dict_buffer(size: int, n_envs: int, n_steps: int, gamma: float) -> NStepDictReplayBuffer:
    return NStepDictReplayBuffer(size, spaces.Dict({"x": BOX}), ACT, device="cpu", n_envs=n_envs, n_steps=n_steps, gamma=gamma)


def test_hand_built_returns_discounts_and_done_flags() -> None:
    gamma, n = 0.5, 3
    buf = dict_buffer(16, 1, n, gamma)
    # Episode A: steps 0..2, terminated at 2. Episode B: steps 3..5, truncated (timeout) at 5. Then steps 6, 7 open.
    for t in range(8):
        done = t in (2, 5)
        buf.add(
            {"x": np.full((1, 3), t, np.float32)},
            {"x": np.full((1, 3), t + 1, np.float32)},
            np.zeros((1, 1)),
            np.array([t + 1.0]),
            np.array([done]),
            [{"TimeLimit.truncated": t == 5}],
        )
    s = buf._get_samples(np.array([0, 1, 2, 3, 4, 6, 7]))
    r = s.rewards.numpy().ravel()
    d = s.discounts.numpy().ravel()
    np.testing.assert_allclose(
        r, [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3, 4 + 0.5 * 5 + 0.25 * 6, 5 + 0.5 * 6, 7 + 0.5 * 8, 8]
    )
    np.testing.assert_allclose(d, [0.125, 0.25, 0.5, 0.125, 0.25, 0.25, 0.5])
    # Terminated: no bootstrap; truncated and the still-open newest step: bootstrap.
    np.testing.assert_array_equal(s.dones.numpy().ravel(), [1, 1, 1, 0, 0, 0, 0])
    # Bootstrap observation: next_obs of the last step summed (the window stops at ends and at the newest step 7).
    np.testing.assert_array_equal(s.next_observations["x"].numpy()[:, 0], [3, 3, 3, 6, 6, 8, 8])
    np.testing.assert_array_equal(s.observations["x"].numpy()[:, 0], [0, 1, 2, 3, 4, 6, 7])


@pytest.mark.parametrize("n_steps, normalized", [(1, False), (3, False), (5, False), (3, True)])
def test_same_samples_as_sb3_nstep_buffer(n_steps: int, normalized: bool) -> None:
    rng = np.random.default_rng(0)
    size, n_envs, gamma = 50, 2, 0.9
    ours = dict_buffer(size, n_envs, n_steps, gamma)
    ref = NStepReplayBuffer(size, BOX, ACT, device="cpu", n_envs=n_envs, n_steps=n_steps, gamma=gamma)
    for _ in range(83):  # wraps around: the oldest steps are overwritten
        obs, nxt = rng.normal(size=(n_envs, 3)).astype(np.float32), rng.normal(size=(n_envs, 3)).astype(np.float32)
        act, rew = rng.uniform(-1, 1, size=(n_envs, 1)), rng.normal(size=n_envs)
        done = rng.random(n_envs) < 0.15
        infos = [{"TimeLimit.truncated": bool(d and rng.random() < 0.5)} for d in done]
        ours.add({"x": obs}, {"x": nxt}, act, rew, done, infos)
        ref.add(obs, nxt, act, rew, done, infos)
    inds = np.arange(ours.buffer_size)  # per env: SB3 divides buffer_size by n_envs
    norm = None
    if normalized:  # VecNormalize's reward scaling applies to the sampled rewards in both buffers
        norm = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_obs=False, norm_reward=True)
        norm.ret_rms.var = np.array(4.0)
    np.random.seed(3)
    a = ours._get_samples(inds, norm)
    np.random.seed(3)
    b = ref._get_samples(inds, norm)
    for name in ("rewards", "discounts", "dones", "actions"):
        np.testing.assert_allclose(getattr(a, name).numpy(), getattr(b, name).numpy(), rtol=1e-6, err_msg=name)
    np.testing.assert_array_equal(a.observations["x"].numpy(), b.observations.numpy())
    np.testing.assert_array_equal(a.next_observations["x"].numpy(), b.next_observations.numpy())


def test_dsac_with_dict_observations_uses_nstep_buffer_and_reloads_it(tmp_path: Path) -> None:
    env = SetToyEnv()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored" warning would be wrong here
        model = DSAC(
            "MultiInputPolicy",
            env,
            n_steps=3,
            learning_starts=20,
            batch_size=16,
            buffer_size=500,
            policy_kwargs=dict(net_arch=[16]),
            seed=0,
        )
        assert isinstance(model.replay_buffer, NStepDictReplayBuffer) and model.replay_buffer.n_steps == 3
        model.learn(60)
        model.save(tmp_path / "m.zip")
        loaded = DSAC.load(tmp_path / "m.zip", env=env)
    assert isinstance(loaded.replay_buffer, NStepDictReplayBuffer)
    assert loaded.replay_buffer.n_steps == 3 and loaded.replay_buffer.gamma == model.gamma
    sample = model.replay_buffer.sample(16)
    assert float(sample.discounts.min()) >= model.gamma**3 - 1e-6 and float(sample.discounts.max()) <= model.gamma + 1e-6


def test_rejects_bad_n_steps() -> None:
    with pytest.raises(ValueError, match="n_steps"):
        dict_buffer(8, 1, 0, 0.9)


@pytest.mark.parametrize("cls", [ESAC, ETD3])
def test_presets_take_n_steps_on_set_observations(cls: type) -> None:
    env = SetToyEnv()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = cls(
            "MultiInputPolicy",
            env,
            n_steps=4,
            learning_starts=20,
            batch_size=16,
            buffer_size=500,
            seed=0,
            policy_kwargs=dict(net_arch=[16], features_extractor_kwargs=dict(net_arch=[16])),
        )
    assert isinstance(model.replay_buffer, NStepDictReplayBuffer) and model.replay_buffer.n_steps == 4
    model.learn(60)
    assert float(model.replay_buffer.sample(16).discounts.min()) >= model.gamma**4 - 1e-6


def _fill(buf: ReplayBuffer, steps: range, n_envs: int) -> None:
    """Distinct transitions t (observation t, reward t + 1, done every 4th step) for each env."""
    for t in steps:
        obs = np.full((n_envs, 3), t, np.float32) + np.arange(n_envs, dtype=np.float32)[:, None] / 10
        if isinstance(buf.observation_space, spaces.Dict):
            o, o2 = {"x": obs}, {"x": obs + 1}
        else:
            o, o2 = obs, obs + 1
        infos = [{"TimeLimit.truncated": t % 7 == 6} for _ in range(n_envs)]
        buf.add(o, o2, np.full((n_envs, 1), t / 10), np.full(n_envs, t + 1.0), np.full(n_envs, t % 4 == 3), infos)


@pytest.mark.parametrize("kind", ["box", "dict", "nstep_dict"])
def test_grown_buffer_equals_one_made_at_the_larger_size(kind: str) -> None:
    """Grow a 6-step buffer holding 4 steps to 10 and add 6 more: every array and every sample equals those of a buffer
    made with 10 steps and fed the same 10 (a regression check: a resumed run keeps all its transitions, and the
    grown buffer wraps around at the new size, not the old)."""

    def make(size: int) -> ReplayBuffer:
        if kind == "box":
            return ReplayBuffer(size * 2, BOX, ACT, device="cpu", n_envs=2)
        if kind == "dict":
            return DictReplayBuffer(size * 2, spaces.Dict({"x": BOX}), ACT, device="cpu", n_envs=2)
        return dict_buffer(size * 2, 2, 3, 0.9)

    grown, fresh = make(6), make(10)
    _fill(grown, range(4), 2)
    grow_replay_buffer(grown, 20)
    _fill(grown, range(4, 10), 2)
    _fill(fresh, range(10), 2)
    assert grown.buffer_size == fresh.buffer_size == 10 and grown.full and fresh.full and grown.pos == fresh.pos == 0
    for name in ("actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(grown, name), getattr(fresh, name))
    for name in ("observations", "next_observations"):
        g, f = getattr(grown, name), getattr(fresh, name)
        for key in g if isinstance(g, dict) else [None]:
            np.testing.assert_array_equal(g if key is None else g[key], f if key is None else f[key])
    samples = []
    for buf in (grown, fresh):
        np.random.seed(0)  # the env index of each sample is drawn from numpy's global generator
        samples.append(buf._get_samples(np.arange(10), env=None))
    for a, b in zip(*samples, strict=True):  # every field of the samples (Dict fields key by key)
        if a is None or b is None:  # a field this buffer does not fill (discounts of one-step buffers)
            assert a is None and b is None
            continue
        for x, y in zip(*(v.values() if isinstance(v, dict) else [v] for v in (a, b)), strict=True):
            np.testing.assert_array_equal(x.numpy(), y.numpy())


def test_grow_refuses_a_full_buffer_and_a_smaller_size() -> None:
    buf = ReplayBuffer(4, BOX, ACT, device="cpu")
    _fill(buf, range(3), 1)
    with pytest.raises(ValueError, match="buffer_size=3"):
        grow_replay_buffer(buf, 3)
    _fill(buf, range(3, 4), 1)
    with pytest.raises(ValueError, match="full"):
        grow_replay_buffer(buf, 8)
