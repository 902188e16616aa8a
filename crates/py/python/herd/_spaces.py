"""The Gymnasium spaces of a world: finite observation bounds from the Rust core."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from . import _herd


def observation_space(worlds: _herd.Worlds, obs: str) -> spaces.Space:
    """The single-world observation space of ``worlds`` in mode ``obs``."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in worlds.bounds)
    n = worlds.humans
    if obs == "dict":
        robot = spaces.Box(lo[:9], hi[:9], dtype=np.float64)
        humans = spaces.Box(np.tile(lo[9:], (n, 1)), np.tile(hi[9:], (n, 1)), dtype=np.float64)
        return spaces.Dict({"robot": robot, "humans": humans})
    low = np.tile(lo, (n, 1)).astype(np.float32)
    high = np.tile(hi, (n, 1)).astype(np.float32)
    if obs == "flat":
        low, high = low.reshape(-1), high.reshape(-1)
    return spaces.Box(low, high, dtype=np.float32)


def action_space(worlds: _herd.Worlds) -> spaces.Space:
    """``Discrete`` over the action set, or the continuous ``Box(-1, 1, (2,))``."""
    if worlds.n_actions:
        return spaces.Discrete(worlds.n_actions)
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
