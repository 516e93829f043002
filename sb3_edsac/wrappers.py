"""Observation wrappers for set observations.

SB3 rejects ``Sequence`` spaces ("pad your observation to have a fixed size instead"); :class:`PadSequence` does
that padding, producing the set-observation contract of :mod:`sb3_edsac.encoders.sets`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_edsac.encoders.sets import check_distance_columns

__all__ = ["PadSequence"]

OVERFLOW_MODES = ("error", "nearest")


class PadSequence(gym.ObservationWrapper):
    """Pad a ``Sequence`` of row vectors to a fixed ``(max_len, d1)`` array plus a mask.

    Input space: ``Dict`` with ``vehicles_key``: ``Sequence(Box((d1,)))`` and any number of other ``Box`` keys
    (e.g. ``"ego"``), which are passed through unchanged. Output space: ``Dict`` with ``vehicles_key``:
    ``Box(-inf, inf, (max_len, d1), float32)`` (real rows first, padded rows zeros), ``mask_key``:
    ``Box(0, 1, (max_len,), float32)`` (1 real, 0 padding), then the other keys.

    When more than ``max_len`` rows arrive: ``overflow="error"`` raises a ``ValueError``; ``overflow="nearest"``
    keeps the ``max_len`` rows nearest to the origin (Euclidean distance over ``distance_columns``, e.g. D_long and
    D_lat in m), ties broken by the row contents, so the kept set does not depend on the input order. Kept rows are
    written in that nearest-first order.

    :param env: environment with a ``Dict`` observation space as above
    :param max_len: number of rows N_max of the padded array
    :param vehicles_key: key of the ``Sequence`` observation
    :param mask_key: key of the mask added to the observation (must not exist yet)
    :param overflow: ``"error"`` or ``"nearest"``
    :param distance_columns: the two row columns the distance for ``overflow="nearest"`` is computed over
    """

    max_len: int
    d1: int
    vehicles_key: str
    mask_key: str
    overflow: str
    distance_columns: tuple[int, int]

    def __init__(
        self,
        env: gym.Env,
        max_len: int,
        vehicles_key: str = "vehicles",
        mask_key: str = "mask",
        overflow: str = "error",
        distance_columns: Sequence[int] = (0, 1),
    ) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict):
            raise ValueError(f"PadSequence needs a gymnasium.spaces.Dict observation space, got {space!r}")
        if vehicles_key not in space.spaces:
            raise ValueError(f"PadSequence: observation space has no key {vehicles_key!r}; keys are {list(space.spaces)}")
        seq = space.spaces[vehicles_key]
        if not isinstance(seq, spaces.Sequence):
            raise ValueError(f"PadSequence: observation key {vehicles_key!r} must be a gymnasium.spaces.Sequence, got {seq!r}")
        row = seq.feature_space
        if not isinstance(row, spaces.Box) or len(row.shape) != 1:
            raise ValueError(
                f"PadSequence: observation key {vehicles_key!r} must be a Sequence of 1-D Box rows (d1,), got {row!r}"
            )
        if mask_key in space.spaces:
            raise ValueError(f"PadSequence: mask_key {mask_key!r} already exists in the observation space")
        for key, sub in space.spaces.items():
            if key != vehicles_key and not isinstance(sub, spaces.Box):
                raise ValueError(f"PadSequence: observation key {key!r} must be a Box to be passed through, got {sub!r}")
        if isinstance(max_len, bool) or int(max_len) != max_len or max_len < 1:
            raise ValueError(f"max_len must be a positive int, got {max_len!r}")
        if overflow not in OVERFLOW_MODES:
            raise ValueError(f"overflow must be one of {OVERFLOW_MODES}, got {overflow!r}")
        self.max_len, self.d1 = int(max_len), int(row.shape[0])
        self.vehicles_key, self.mask_key, self.overflow = vehicles_key, mask_key, overflow
        self.distance_columns = check_distance_columns(distance_columns, self.d1)
        items: list[tuple[str, spaces.Space]] = [
            (vehicles_key, spaces.Box(-np.inf, np.inf, (self.max_len, self.d1), np.float32)),
            (mask_key, spaces.Box(0.0, 1.0, (self.max_len,), np.float32)),
        ]
        items += [(k, s) for k, s in space.spaces.items() if k != vehicles_key]
        self.observation_space = spaces.Dict(items)

    def _nearest(self, rows: np.ndarray) -> np.ndarray:
        c0, c1 = self.distance_columns
        dist2 = rows[:, c0] ** 2 + rows[:, c1] ** 2
        # np.lexsort: the LAST key is the primary one -> distance first, then columns 0, 1, ... as tie-breakers.
        order = np.lexsort([rows[:, c] for c in range(self.d1 - 1, -1, -1)] + [dist2])
        return rows[order[: self.max_len]]

    def observation(self, observation: dict[str, Any]) -> dict[str, np.ndarray]:
        """Pad one observation.

        :param observation: dict with a sequence (tuple of ``(d1,)`` rows or an ``(M, d1)`` array) under ``vehicles_key``
        :return: padded dict (see the class docstring)
        """
        raw = observation[self.vehicles_key]
        rows = np.asarray(raw, dtype=np.float32)
        if rows.size == 0:
            rows = rows.reshape(0, self.d1)
        if rows.ndim != 2 or rows.shape[1] != self.d1:
            raise ValueError(
                f"PadSequence: observation key {self.vehicles_key!r} must hold rows of shape ({self.d1},), "
                f"got an array of shape {rows.shape}"
            )
        if len(rows) > self.max_len:
            if self.overflow == "error":
                raise ValueError(
                    f"PadSequence: {len(rows)} rows arrived under {self.vehicles_key!r} but max_len={self.max_len}; "
                    "raise max_len or use overflow='nearest'"
                )
            rows = self._nearest(rows)
        m = len(rows)
        vehicles = np.zeros((self.max_len, self.d1), np.float32)
        vehicles[:m] = rows
        mask = np.zeros(self.max_len, np.float32)
        mask[:m] = 1.0
        out = {self.vehicles_key: vehicles, self.mask_key: mask}
        out.update({k: v for k, v in observation.items() if k != self.vehicles_key})
        return out
