"""PadSequence on the Sequence toy env, and the toy set envs themselves (SB3 check_env, determinism)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_checker import check_env

from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor
from sb3_edsac.toy_envs import SequenceSetToyEnv, SetToyEnv
from sb3_edsac.wrappers import PadSequence


def test_pad_sequence_shapes_and_mask():
    env = PadSequence(SequenceSetToyEnv(d1=3, d2=2, min_vehicles=0, max_vehicles=4), max_len=6)
    space = env.observation_space
    assert list(space.spaces) == ["vehicles", "mask", "ego"]
    assert space["vehicles"].shape == (6, 3) and space["mask"].shape == (6,) and space["ego"].shape == (2,)
    raw_env = SequenceSetToyEnv(d1=3, d2=2, min_vehicles=0, max_vehicles=4)
    raw, _ = raw_env.reset(seed=3)
    obs, _ = env.reset(seed=3)
    counts = set()
    for _ in range(30):
        m = len(raw["vehicles"])
        counts.add(m)
        assert space.contains(obs)
        np.testing.assert_array_equal(obs["mask"], [1.0] * m + [0.0] * (6 - m))
        np.testing.assert_array_equal(obs["vehicles"][:m], np.asarray(raw["vehicles"]).reshape(m, 3))
        np.testing.assert_array_equal(obs["vehicles"][m:], 0.0)
        np.testing.assert_array_equal(obs["ego"], raw["ego"])
        action = env.action_space.sample()
        raw, *_ = raw_env.step(action)
        obs, *_ = env.step(action)
    assert 0 in counts and len(counts) > 2  # empty sets and several sizes were exercised


def test_pad_sequence_overflow_error():
    env = PadSequence(SequenceSetToyEnv(min_vehicles=5, max_vehicles=5), max_len=4)
    with pytest.raises(ValueError, match=r"5 rows.*'vehicles'.*max_len=4"):
        env.reset(seed=0)


def test_pad_sequence_overflow_nearest():
    wrapper = PadSequence(SequenceSetToyEnv(d1=3), max_len=2, overflow="nearest")
    # distances over (0, 1): 5, 1, 5 (tie with the first, broken by column 0), 2
    rows = (np.array([3.0, 4.0, 0.0]), np.array([1.0, 0.0, 1.0]), np.array([-4.0, 3.0, 2.0]), np.array([0.0, 2.0, 3.0]))
    obs = wrapper.observation({"vehicles": rows, "ego": np.zeros(2, np.float32)})
    np.testing.assert_array_equal(obs["vehicles"], [[1.0, 0.0, 1.0], [0.0, 2.0, 3.0]])
    np.testing.assert_array_equal(obs["mask"], [1.0, 1.0])
    wide = PadSequence(SequenceSetToyEnv(d1=3), max_len=3, overflow="nearest")
    for order in ([0, 1, 2, 3], [3, 2, 1, 0], [2, 0, 3, 1]):
        obs = wide.observation({"vehicles": tuple(rows[i] for i in order), "ego": np.zeros(2, np.float32)})
        np.testing.assert_array_equal(obs["vehicles"], [[1.0, 0.0, 1.0], [0.0, 2.0, 3.0], [-4.0, 3.0, 2.0]])


def test_pad_sequence_accepts_stacked_arrays_and_rejects_bad_rows():
    wrapper = PadSequence(SequenceSetToyEnv(d1=3), max_len=3)
    obs = wrapper.observation({"vehicles": np.ones((2, 3), np.float32), "ego": np.zeros(2, np.float32)})
    np.testing.assert_array_equal(obs["mask"], [1.0, 1.0, 0.0])
    empty = wrapper.observation({"vehicles": (), "ego": np.zeros(2, np.float32)})
    np.testing.assert_array_equal(empty["mask"], 0.0)
    with pytest.raises(ValueError, match=r"'vehicles'.*\(3,\)"):
        wrapper.observation({"vehicles": np.ones((2, 4), np.float32), "ego": np.zeros(2, np.float32)})


class _SpaceEnv(gym.Env):
    def __init__(self, observation_space: spaces.Space) -> None:
        self.observation_space = observation_space
        self.action_space = spaces.Box(-1, 1, (1,), np.float32)


@pytest.mark.parametrize(
    ("space", "kwargs", "match"),
    [
        (spaces.Box(-1, 1, (3,)), {}, "Dict"),
        (spaces.Dict({"ego": spaces.Box(-1, 1, (2,))}), {}, "no key 'vehicles'"),
        (spaces.Dict({"vehicles": spaces.Box(-1, 1, (4, 3))}), {}, "'vehicles'.*Sequence"),
        (spaces.Dict({"vehicles": spaces.Sequence(spaces.Discrete(3))}), {}, "'vehicles'.*1-D Box"),
        (spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (2, 2)))}), {}, "'vehicles'.*1-D Box"),
        (
            spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (3,))), "lane": spaces.Discrete(4)}),
            {},
            "'lane'.*Box",
        ),
        (
            spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (3,))), "mask": spaces.Box(0, 1, (2,))}),
            {},
            "'mask' already exists",
        ),
        (spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (3,)))}), {"max_len": 0}, "max_len"),
        (spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (3,)))}), {"overflow": "drop"}, "overflow"),
        (spaces.Dict({"vehicles": spaces.Sequence(spaces.Box(-1, 1, (3,)))}), {"distance_columns": (0, 3)}, "distance"),
    ],
)
def test_pad_sequence_rejects_bad_spaces(space, kwargs, match):
    with pytest.raises(ValueError, match=match):
        PadSequence(_SpaceEnv(space), **{"max_len": 4, **kwargs})


def test_padded_envs_pass_sb3_check_env():
    for env in (SetToyEnv(), PadSequence(SequenceSetToyEnv(max_vehicles=4), max_len=4)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "clean": no warning either, except the one the contract implies:
            # SB3 flags any 2-D Box as unconventional ("... or use a custom policy"); our extractors are that policy.
            warnings.filterwarnings("ignore", message="Your observation vehicles has an unconventional shape")
            check_env(env, warn=True)


def test_toy_env_is_deterministic_and_reward_depends_on_the_set():
    a, b = SetToyEnv(max_steps=25), SetToyEnv(max_steps=25)
    obs_a, _ = a.reset(seed=7)
    obs_b, _ = b.reset(seed=7)
    rewards, truncations = [], []
    for _ in range(25):
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
        real = obs_a["mask"] > 0.5
        best = np.tanh(obs_a["vehicles"][real][:, :2].sum(0) + obs_a["ego"][:2])
        np.testing.assert_allclose(a.best_action(), best, atol=1e-6)
        obs_a, r_best, *_ = a.step(best)
        obs_b, r_zero, _, truncated, _ = b.step(np.zeros(2, np.float32))
        assert r_best == pytest.approx(0.0, abs=1e-10)
        rewards.append(r_zero)
        truncations.append(truncated)
    assert truncations == [False] * 24 + [True]
    assert min(rewards) < -0.01  # the zero action is not optimal: the reward depends on the scene


def test_padded_toy_env_feeds_both_extractors():
    env = PadSequence(SequenceSetToyEnv(max_vehicles=4), max_len=5)
    obs, _ = env.reset(seed=0)
    batch = {k: th.as_tensor(v)[None] for k, v in obs.items()}
    assert ESCExtractor(env.observation_space, net_arch=(8,))(batch).shape == (1, 5 * 3 + 1 + 2)
    assert FixedPermutationExtractor(env.observation_space, k=3)(batch).shape == (1, 3 * 3 + 2)
