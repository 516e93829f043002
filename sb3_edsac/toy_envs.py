"""Small, fast, deterministic set-observation environments for tests and docs.

:class:`SetToyEnv` follows the set-observation contract (:mod:`sb3_edsac.encoders.sets`); :class:`SequenceSetToyEnv`
emits the same scene with ``vehicles`` as a variable-length ``gymnasium.spaces.Sequence`` (for
:class:`sb3_edsac.wrappers.PadSequence`).

The task is a contextual bandit with a set-dependent optimum. Each step draws a fresh scene from the env's seeded
generator: M ~ U{min_vehicles, ..., n_max} rows ("vehicles") with features U(-1, 1), the first two being a relative
position (unitless), placed at random slots among the N_max rows (padding is zeros, mask 0), and an ego vector
U(-1, 1). The best action is the set-dependent, permutation-invariant

    a*(O) = tanh(sum_{x in X} x[:2] + ego[:2]) (elementwise; zero set sum for an empty set),

and the reward is r = -||a - a*||^2 (in [-8, 0]). Episodes are truncated after ``max_steps`` steps; there is no
termination. All quantities are unitless.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["SequenceSetToyEnv", "SetToyEnv"]


# Observations are dict[str, np.ndarray]; ObsType says dict[str, Any] because gymnasium types spaces.Dict as a
# Space[dict[str, Space]], which Env.observation_space (a Space[ObsType]) accepts only with Any values.
class SetToyEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Toy set-observation env: padded ``vehicles`` ``(n_max, d1)``, ``mask`` ``(n_max,)``, ``ego`` ``(d2,)``.

    :param n_max: number of rows N_max
    :param d1: features per row (>= 2; the first two are the position used for distances)
    :param d2: size of the ego vector (>= 2)
    :param min_vehicles: smallest number of real rows per step (0 allows empty sets)
    :param max_vehicles: largest number of real rows per step (default ``n_max``)
    :param max_steps: episode length (truncation)
    """

    metadata: dict[str, Any] = {"render_modes": []}
    n_max: int
    d1: int
    d2: int
    min_vehicles: int
    max_vehicles: int
    max_steps: int
    observation_space: spaces.Dict
    action_space: spaces.Box

    def __init__(
        self,
        n_max: int = 5,
        d1: int = 3,
        d2: int = 2,
        min_vehicles: int = 0,
        max_vehicles: int | None = None,
        max_steps: int = 20,
    ) -> None:
        super().__init__()
        max_vehicles = n_max if max_vehicles is None else max_vehicles
        if d1 < 2 or d2 < 2:
            raise ValueError(f"d1 and d2 must be >= 2, got d1={d1}, d2={d2}")
        if not 0 <= min_vehicles <= max_vehicles:
            raise ValueError(f"need 0 <= min_vehicles <= max_vehicles, got {min_vehicles}, {max_vehicles}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        self.n_max, self.d1, self.d2 = int(n_max), int(d1), int(d2)
        self.min_vehicles, self.max_vehicles, self.max_steps = int(min_vehicles), int(max_vehicles), int(max_steps)
        self._check_sizes()
        self.observation_space = self._make_observation_space()
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._steps = 0
        self._rows = np.zeros((0, self.d1), np.float32)
        self._ego = np.zeros(self.d2, np.float32)

    def _check_sizes(self) -> None:
        if self.max_vehicles > self.n_max or self.n_max < 1:
            raise ValueError(f"need 1 <= n_max and max_vehicles <= n_max, got n_max={self.n_max}, {self.max_vehicles}")

    def _make_observation_space(self) -> spaces.Dict:
        return spaces.Dict(
            [
                ("vehicles", spaces.Box(-np.inf, np.inf, (self.n_max, self.d1), np.float32)),
                ("mask", spaces.Box(0.0, 1.0, (self.n_max,), np.float32)),
                ("ego", spaces.Box(-np.inf, np.inf, (self.d2,), np.float32)),
            ]
        )

    def _draw_scene(self) -> None:
        m = int(self.np_random.integers(self.min_vehicles, self.max_vehicles + 1))
        self._rows = self.np_random.uniform(-1.0, 1.0, (m, self.d1)).astype(np.float32)
        self._ego = self.np_random.uniform(-1.0, 1.0, self.d2).astype(np.float32)

    def best_action(self) -> np.ndarray:
        """The optimal action a*(O) = tanh(sum_x x[:2] + ego[:2]) for the current scene.

        :return: ``(2,)`` float32 in (-1, 1)
        """
        return np.tanh(self._rows[:, :2].sum(axis=0) + self._ego[:2]).astype(np.float32)

    def _observation(self) -> dict[str, np.ndarray]:
        vehicles = np.zeros((self.n_max, self.d1), np.float32)
        mask = np.zeros(self.n_max, np.float32)
        slots = self.np_random.permutation(self.n_max)[: len(self._rows)]  # real rows at random slots
        vehicles[slots] = self._rows
        mask[slots] = 1.0
        return {"vehicles": vehicles, "mask": mask, "ego": self._ego.copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        """Start an episode.

        :param seed: seed of the env's generator
        :param options: unused
        :return: observation and an empty info dict
        """
        super().reset(seed=seed)
        self._steps = 0
        self._draw_scene()
        return self._observation(), {}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Score the action against the current scene and draw the next one.

        :param action: ``(2,)`` in [-1, 1]
        :return: observation, reward -||a - a*||^2, terminated (always False), truncated, info with ``best_action``
        """
        action = np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action}")
        best = self.best_action()
        reward = -float(np.sum((np.clip(action, -1.0, 1.0) - best) ** 2))
        self._steps += 1
        self._draw_scene()
        return self._observation(), reward, False, self._steps >= self.max_steps, {"best_action": best}


class SequenceSetToyEnv(SetToyEnv):
    """The same task with ``{"vehicles": Sequence(Box(d1)), "ego": Box(d2)}`` observations (only real rows).

    ``max_vehicles`` may exceed any padding length, to exercise :class:`sb3_edsac.wrappers.PadSequence` overflow.

    :param d1: features per row (>= 2)
    :param d2: size of the ego vector (>= 2)
    :param min_vehicles: smallest number of rows per step
    :param max_vehicles: largest number of rows per step
    :param max_steps: episode length (truncation)
    """

    def __init__(self, d1: int = 3, d2: int = 2, min_vehicles: int = 0, max_vehicles: int = 5, max_steps: int = 20) -> None:
        super().__init__(
            n_max=max_vehicles, d1=d1, d2=d2, min_vehicles=min_vehicles, max_vehicles=max_vehicles, max_steps=max_steps
        )

    def _make_observation_space(self) -> spaces.Dict:
        return spaces.Dict(
            [
                ("vehicles", spaces.Sequence(spaces.Box(-np.inf, np.inf, (self.d1,), np.float32))),
                ("ego", spaces.Box(-np.inf, np.inf, (self.d2,), np.float32)),
            ]
        )

    def _observation(self) -> dict[str, Any]:
        order = self.np_random.permutation(len(self._rows))  # arbitrary row order, as a sensor would give
        return {"vehicles": tuple(self._rows[order]), "ego": self._ego.copy()}
