"""The Rust worlds behind an env, their Gymnasium spaces (finite observation bounds from the
Rust core) and their observations as the env's mode shapes them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NoReturn, TypeAlias

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from . import _herd
from ._options import WorldOptions

#: One world's observation: SARL's rows as float32 (``obs="flat"`` or ``"rows"``), or the
#: world-frame state ``{"robot": (9,), "humans": (N, 5)}`` as float64 (``obs="dict"``), with
#: ``humans_mask`` ``(N,)`` bool and ``lidar`` ``(rays,)`` float64 where the world has them.
Observation: TypeAlias = npt.NDArray[np.float32] | dict[str, npt.NDArray[np.float64] | npt.NDArray[np.bool_]]
#: One world's action: an index into the action set, or a continuous command ``(2,)``.
Action: TypeAlias = int | np.integer[Any] | npt.NDArray[np.floating[Any]] | Sequence[float]
#: The vector env's: indices ``(n,)`` or commands ``(n, 2)``.
Actions: TypeAlias = npt.NDArray[np.integer[Any]] | npt.NDArray[np.floating[Any]] | Sequence[Any]


def observation_space(worlds: _herd.Worlds, obs: str) -> spaces.Space[Any]:
    """The single-world observation space of ``worlds`` in mode ``obs`` (``N`` humans: the
    most an episode can have)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in worlds.bounds)
    n = worlds.humans
    if obs == "dict":
        parts: dict[str, spaces.Space[Any]] = {
            "robot": spaces.Box(lo[:9], hi[:9], dtype=np.float64),
            "humans": spaces.Box(np.tile(lo[9:], (n, 1)), np.tile(hi[9:], (n, 1)), dtype=np.float64),
        }
        if worlds.masked:
            parts["humans_mask"] = spaces.MultiBinary(n)
        if worlds.lidar is not None:
            rays, reach = worlds.lidar
            parts["lidar"] = spaces.Box(0.0, reach, (rays,), dtype=np.float64)
        return spaces.Dict(parts)
    low = np.tile(lo, (n, 1)).astype(np.float32)
    high = np.tile(hi, (n, 1)).astype(np.float32)
    if obs == "flat":
        low, high = low.reshape(-1), high.reshape(-1)
    return spaces.Box(low, high, dtype=np.float32)


def action_space(worlds: _herd.Worlds) -> spaces.Space[Any]:
    """``Discrete`` over the action set, or the continuous ``Box(-1, 1, (2,))``."""
    if worlds.n_actions:
        return spaces.Discrete(worlds.n_actions)
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


def make_worlds(options: WorldOptions, num_envs: int, autoreset: str, record: bool) -> _herd.Worlds:
    """The Rust worlds of resolved ``options``."""
    layout = "dict" if options.obs == "dict" else "rows"
    return _herd.Worlds(options.env_json, num_envs, layout, options.action_space, autoreset, record)


def as_observation(raw: Any, obs: str, lead: tuple[int, ...], humans: int) -> Any:
    """The env's observation from the arrays ``Worlds`` returned (``lead``: the batch shape)."""
    if obs == "dict":
        robot, people, mask, lidar = raw
        out = {"robot": robot, "humans": people}
        if mask is not None:
            out["humans_mask"] = mask
        if lidar is not None:
            out["lidar"] = lidar
        return out
    if obs == "rows":
        return raw.reshape(*lead, humans, 13)
    return raw


def check_render_mode(render_mode: str | None) -> None:
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode={render_mode!r} is unknown (allowed: None, 'rgb_array')")


class WorldsBacked:
    """What the env and the vector env share: the Rust worlds behind them and how their
    observations are shaped (``_lead``: the batch shape, ``()`` for one world)."""

    _w: _herd.Worlds
    _lead: tuple[int, ...]
    options: WorldOptions

    @property
    def worlds(self) -> _herd.Worlds:
        """The Rust worlds behind this env (for ``herd.Policy.act``)."""
        return self._w

    def _obs(self, raw: Any) -> Any:
        return as_observation(raw, self.options.obs, self._lead, self._w.humans)

    def __reduce__(self) -> NoReturn:
        """Refuses, saying why (the worlds live in Rust) and what to do instead."""
        raise TypeError(
            f"a herd {type(self).__name__} cannot be pickled or copied: its worlds live in Rust. "
            "Make one env per process instead, e.g. gymnasium.make('herd/CrowdNav-v0', **options) "
            "(or make_vec) in each worker, passing the options (or an env_fn that makes the env) "
            "rather than the env"
        )
