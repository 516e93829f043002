"""Tiny real environments shared by the tests (no mocks), and the loader of the ``benchmarks/`` scripts."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from torch import nn


class TargetDictEnv(gym.Env):
    """A 2-key Dict-observation task: reward is ``-|a - tanh(W x)|^2``; episodes of 20 steps.

    Small and fast, with a learnable optimum, to exercise MultiInputPolicy / DictReplayBuffer paths.
    """

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {"pos": spaces.Box(-1.0, 1.0, (3,), np.float32), "vel": spaces.Box(-1.0, 1.0, (2,), np.float32)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._w = np.array([[0.5, -0.3, 0.2, 0.1, 0.0], [0.0, 0.4, -0.5, 0.3, 0.2]], dtype=np.float32)
        self._t = 0
        self._obs: dict[str, np.ndarray] = {}

    def _draw(self) -> dict[str, np.ndarray]:
        x = self.np_random.uniform(-1, 1, 5).astype(np.float32)
        return {"pos": x[:3], "vel": x[3:]}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        self._obs = self._draw()
        return self._obs, {}

    def step(self, action):
        x = np.concatenate([self._obs["pos"], self._obs["vel"]])
        reward = -float(np.sum((np.asarray(action) - np.tanh(self._w @ x)) ** 2))
        self._t += 1
        self._obs = self._draw()
        return self._obs, reward, False, self._t >= 20, {}


class ConstantRewardBandit(gym.Env):
    """One-step episodes with a known value: every step pays ``reward`` and terminates.

    Observations are U(-1, 1)^3 from the env's seeded generator, actions lie in [-1, 1]^2. The soft return of any
    state-action pair is therefore exactly ``reward`` (no bootstrapping after a terminal step).

    :param reward: the constant reward of every step (reward units)
    """

    def __init__(self, reward: float = 2.0) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.reward = float(reward)

    def _draw(self) -> np.ndarray:
        return self.np_random.uniform(-1, 1, 3).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self._draw(), {}

    def step(self, action):
        return self._draw(), self.reward, True, False, {}


def set_action_critics(model: Any, rows: list[tuple[float, float]]) -> None:
    """Give a DSAC model's critics hand-set output layers: critic i's ``mu_i = mean_slope_i * a_last`` and raw std
    ``= std_slope_i * a_last`` (``a_last`` the last action dimension, scaled to [-1, 1]), nothing from the state.

    A real ``nn.Linear`` over the critic's input (features + action), so the code under test runs unchanged on it.

    The target critic gets the same layers.

    :param model: a DSAC / E-DSAC model
    :param rows: ``(mean_slope, std_slope)`` per critic
    """
    for critic in (model.policy.critic, model.policy.critic_target):  # the target alike, so Polyak updates keep working
        width = critic.q_networks[0][0].in_features  # features + action
        layers = []
        for mean_slope, std_slope in rows:
            layer = nn.Linear(width, 2)
            with th.no_grad():
                layer.weight.zero_()
                layer.bias.zero_()
                layer.weight[0, -1] = mean_slope
                layer.weight[1, -1] = std_slope
            layers.append(layer)
        critic.q_networks = nn.ModuleList(layers)


def benchmark_script(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` as a module (the benchmarks are scripts, not a package).

    :param name: the script's file name without ``.py``
    :return: the executed module, with ``benchmarks/`` on ``sys.path`` as for a script run (registered in
        ``sys.modules`` as ``benchmarks_<name>``, as an import would, so that a script's dataclasses can resolve their
        string annotations)
    """
    path = Path(__file__).resolve().parent.parent / "benchmarks" / f"{name}.py"
    if str(path.parent) not in sys.path:  # as running the script would: its folder first, for ``_common``
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(f"benchmarks_{name}", path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
