"""Replay-buffer tools: n-step returns for Dict observations (the set observations of the paper's task), and a larger
budget for a resumed run (:func:`grow_replay_buffer`).

SB3's ``NStepReplayBuffer`` computes n-step returns at sampling time from a plain ``ReplayBuffer``'s storage, but
``OffPolicyAlgorithm`` refuses ``n_steps > 1`` for Dict observation spaces ("not supported for Dict observation spaces
yet"). :class:`NStepDictReplayBuffer` is the same computation on a ``DictReplayBuffer``: the index arithmetic is shared
(:func:`n_step_targets`), so both buffers give the same returns, discounts and bootstrap observations for the same
stored transitions (tests/test_buffers.py checks that against SB3's buffer).

For a sampled index t and ``n = n_steps``: the return is sum_{k<m} gamma^k r_{t+k} over the first m <= n steps up to
and including the first done or timeout, the bootstrap observation is ``next_obs[t+m-1]``, the per-sample discount
``gamma^m`` replaces gamma in the target, and the done flag is that of step t+m-1 unless it was a timeout
(``handle_timeout_termination``). The newest stored step is treated as a cut, so a sequence never runs from the
newest transition into the oldest one of a full circular buffer.

:class:`DriverLabelledDictReplayBuffer` also keeps, per transition, what a reference driver would have done in its
observation (``sb3_edsac.driver_guidance``: the labels of a Q-filtered behaviour-cloning term).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

__all__ = [
    "DRIVER_ACTION_KEY",
    "DriverLabelledDictReplayBuffer",
    "DriverLabelledSamples",
    "NStepDictReplayBuffer",
    "grow_replay_buffer",
    "n_step_dict_buffer",
    "n_step_targets",
]

DRIVER_ACTION_KEY = "driver_action"
"""The ``info`` key under which a transition's driver label (its action in the scaled units [-1, 1]) reaches
:class:`DriverLabelledDictReplayBuffer`."""


def n_step_targets(
    rewards: np.ndarray,
    dones: np.ndarray,
    timeouts: np.ndarray,
    pos: int,
    buffer_size: int,
    batch_inds: np.ndarray,
    env_indices: np.ndarray,
    n_steps: int,
    gamma: float,
    normalize_reward: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n-step returns of the sampled transitions, vectorised over the batch.

    :param rewards: stored rewards, shape (buffer_size, n_envs) (scaled as they entered the buffer)
    :param dones: stored done flags (terminated or truncated), same shape
    :param timeouts: stored timeout flags (truncation), same shape
    :param pos: the buffer's write position (the newest stored step is ``pos - 1``)
    :param buffer_size: storage length
    :param batch_inds: sampled step indices, shape (batch,)
    :param env_indices: sampled env indices, shape (batch,)
    :param n_steps: n
    :param gamma: discount factor
    :param normalize_reward: applied to the gathered (batch, n) rewards only (e.g. ``VecNormalize``), not the storage
    :return: ``(returns (batch, 1), discounts gamma^m (batch, 1), last indices (batch,), done flags (batch, 1))``
    """
    idx = (batch_inds[:, None] + np.arange(n_steps)[None, :]) % buffer_size  # (batch, n)
    col = env_indices[:, None]
    # The newest step ends every sequence: the slot after it may hold the oldest transition of a full buffer.
    newest = idx == (pos - 1) % buffer_size
    ends = dones[idx, col].astype(bool) | timeouts[idx, col].astype(bool) | newest
    # Index of the first end within the window, else n - 1 (the full window).
    last = np.where(ends.any(axis=1), ends.argmax(axis=1), n_steps - 1)
    mask = np.arange(n_steps)[None, :] <= last[:, None]
    powers = gamma ** np.arange(n_steps, dtype=np.float32)[None, :]
    window = rewards[idx, col] if normalize_reward is None else normalize_reward(rewards[idx, col])
    returns = (window * powers * mask).sum(axis=1, keepdims=True).astype(np.float32)
    discounts = (gamma ** mask.sum(axis=1, keepdims=True)).astype(np.float32)
    last_inds = (batch_inds + last) % buffer_size
    final_dones = (dones[last_inds, env_indices] * (1.0 - timeouts[last_inds, env_indices]))[:, None].astype(np.float32)
    return returns, discounts, last_inds, final_dones


class NStepDictReplayBuffer(DictReplayBuffer):
    """``DictReplayBuffer`` whose samples carry n-step returns and per-sample discounts ``gamma^m``.

    :param args: ``DictReplayBuffer`` arguments (buffer_size, observation_space, action_space, device, n_envs)
    :param n_steps: n, the number of rewards summed before bootstrapping
    :param gamma: discount factor of the sum and of the bootstrap
    :param kwargs: further ``DictReplayBuffer`` keywords (``handle_timeout_termination``, ...)
    """

    n_steps: int
    gamma: float

    def __init__(self, *args: Any, n_steps: int = 3, gamma: float = 0.99, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        if self.optimize_memory_usage:
            raise NotImplementedError("NStepDictReplayBuffer does not support optimize_memory_usage=True")
        self.n_steps = int(n_steps)
        self.gamma = float(gamma)

    def _get_samples(  # type: ignore[override]  # as SB3's DictReplayBuffer: ReplayBuffer declares ReplayBufferSamples
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        return self._samples_at(batch_inds, env_indices, env)

    def _samples_at(
        self, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        """The n-step samples of the stored transitions ``(batch_inds[i], env_indices[i])``."""
        returns, discounts, last, dones = n_step_targets(
            self.rewards,
            self.dones,
            self.timeouts,
            self.pos,
            self.buffer_size,
            batch_inds,
            env_indices,
            self.n_steps,
            self.gamma,
            None if env is None else lambda r: self._normalize_reward(r, env),
        )
        obs = self._normalize_obs({k: v[batch_inds, env_indices, :] for k, v in self.observations.items()}, env)
        next_obs = self._normalize_obs({k: v[last, env_indices, :] for k, v in self.next_observations.items()}, env)
        assert isinstance(obs, dict) and isinstance(next_obs, dict)
        return DictReplayBufferSamples(
            observations={k: self.to_torch(v) for k, v in obs.items()},
            actions=self.to_torch(self.actions[batch_inds, env_indices]),
            next_observations={k: self.to_torch(v) for k, v in next_obs.items()},
            dones=self.to_torch(dones),
            rewards=self.to_torch(returns),
            discounts=self.to_torch(discounts),
        )


class DriverLabelledSamples(NamedTuple):
    """:class:`~stable_baselines3.common.type_aliases.DictReplayBufferSamples` plus each sample's driver label."""

    observations: dict[str, th.Tensor]
    actions: th.Tensor
    next_observations: dict[str, th.Tensor]
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor | None
    #: what the label driver would have done in ``observations`` (scaled units [-1, 1]); NaN rows: no label
    driver_actions: th.Tensor


class DriverLabelledDictReplayBuffer(NStepDictReplayBuffer):
    """:class:`NStepDictReplayBuffer` that also stores, per transition, a driver's action for its observation.

    The label comes with the transition, in ``infos[i][DRIVER_ACTION_KEY]`` (the action in the scaled units [-1, 1]
    that a reference driver would have taken in the transition's observation, whoever acted); a transition without
    one is stored as NaN, which the learner reads as "no label". Samples are :class:`DriverLabelledSamples`; the
    label belongs to the sampled observation (step t), not to the n-step bootstrap one.

    :param args: ``DictReplayBuffer`` arguments (buffer_size, observation_space, action_space, device, n_envs)
    :param kwargs: :class:`NStepDictReplayBuffer` keywords (``n_steps``, ``gamma``, ``handle_timeout_termination``)
    """

    driver_actions: np.ndarray
    #: fill value of the stored arrays that :func:`grow_replay_buffer` pads (NaN labels: none, not a zero action)
    grow_fill: ClassVar[dict[str, float]] = {"driver_actions": float("nan")}

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.driver_actions = np.full((self.buffer_size, self.n_envs, self.action_dim), np.nan, dtype=np.float32)

    def add(  # type: ignore[override]  # DictReplayBuffer's signature
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        labels = np.full((self.n_envs, self.action_dim), np.nan, dtype=np.float32)
        for i, info in enumerate(infos):
            label = info.get(DRIVER_ACTION_KEY)
            if label is not None:
                labels[i] = np.asarray(label, dtype=np.float32).reshape(self.action_dim)
        self.driver_actions[self.pos] = labels  # before super().add moves pos on
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(  # type: ignore[override]  # as SB3's DictReplayBuffer: ReplayBuffer declares ReplayBufferSamples
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DriverLabelledSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        samples = self._samples_at(batch_inds, env_indices, env)
        return DriverLabelledSamples(*samples, driver_actions=self.to_torch(self.driver_actions[batch_inds, env_indices]))


@contextlib.contextmanager
def n_step_dict_buffer(model: Any) -> Iterator[None]:
    """Around ``OffPolicyAlgorithm._setup_model``: give a Dict-observation learner with ``n_steps > 1`` and no buffer
    class of its own :class:`NStepDictReplayBuffer`, the buffer SB3 would pick for Box observations (a loaded model
    already names it).

    SB3 warns that ``n_steps`` is ignored whenever a buffer class is set; here the class is the n-step one, so that
    warning is wrong and is filtered.

    :param model: the learner being set up (reads ``observation_space``, ``n_steps``, ``gamma``, ``replay_buffer_class``)
    """
    cls = model.replay_buffer_class
    ours = cls is None or (isinstance(cls, type) and issubclass(cls, NStepDictReplayBuffer))  # None: a new model
    if not (isinstance(model.observation_space, spaces.Dict) and model.n_steps > 1 and ours):
        yield
        return
    model.replay_buffer_class = cls or NStepDictReplayBuffer
    model.replay_buffer_kwargs = {**model.replay_buffer_kwargs, "n_steps": model.n_steps, "gamma": model.gamma}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored because a custom `replay_buffer_class`")
        yield


def grow_replay_buffer(buffer: ReplayBuffer, buffer_size: int) -> None:
    """Enlarge ``buffer`` in place to hold ``buffer_size`` transitions, keeping the stored ones where they are.

    For a run resumed with a longer budget whose buffer was sized to keep every transition of the shorter one (the
    learning benchmark's ``buffer_size = steps + 1``): without it, the resumed run would drop its oldest transitions
    once the old size is reached, unlike a run started with the longer budget. Works for ``ReplayBuffer``,
    ``DictReplayBuffer`` and their subclasses (every array whose first axis is the buffer's size grows, zero-padded, or
    padded with the buffer's ``grow_fill`` value for that array).

    :param buffer: a buffer that has not wrapped around yet (``full`` is False)
    :param buffer_size: the new total size (transitions over all envs, as SB3's ``buffer_size`` argument)
    :raises ValueError: when the buffer is full (its order is circular) or the new size is not larger
    """
    old = buffer.buffer_size
    new = max(buffer_size // buffer.n_envs, 1)
    if buffer.full:
        raise ValueError(f"buffer_size: cannot grow a full (wrapped-around) replay buffer of {old} steps per env")
    if new <= old:
        raise ValueError(f"buffer_size={buffer_size}: the buffer already holds {old * buffer.n_envs} transitions")

    fills: dict[str, float] = getattr(buffer, "grow_fill", {})

    def grown(a: np.ndarray, fill: float = 0.0) -> np.ndarray:
        out = np.full((new, *a.shape[1:]), fill, dtype=a.dtype)
        out[:old] = a
        return out

    for name, value in vars(buffer).items():
        if isinstance(value, np.ndarray) and value.ndim > 0 and value.shape[0] == old:
            setattr(buffer, name, grown(value, fills.get(name, 0.0)))
        elif (
            isinstance(value, dict) and value and all(isinstance(v, np.ndarray) and v.shape[0] == old for v in value.values())
        ):
            setattr(buffer, name, {k: grown(v) for k, v in value.items()})
    buffer.buffer_size = new
