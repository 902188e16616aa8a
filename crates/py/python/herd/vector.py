"""``CrowdNavVectorEnv``: N crowd worlds stepped in one call into Rust, with the GIL
released (the ``vector_entry_point`` of ``herd/CrowdNav-v0``).

World i of an env reset with ``seed=s`` plays what a single ``CrowdNavEnv`` reset with
``seed=s + i`` plays, step for step. ``options={"phase": "test", "case": k}`` resets world i
to case ``k + i``, so 500 test cases take 500 / N resets. Autoreset (``autoreset_mode``,
declared in ``metadata["autoreset_mode"]``):

- ``NEXT_STEP`` (default): the step after an episode ended resets that world (its action is
  ignored) and returns its first observation with reward 0;
- ``SAME_STEP``: the ending step resets it at once; ``info["final_obs"]`` (object array,
  mask ``info["_final_obs"]``) holds the ended episode's last observation;
- ``DISABLED``: an ended world must be reset with ``reset(options={"reset_mask": mask})``.

``info`` per step: ``event`` (names, ``herd.EVENTS``), ``min_dist`` (m), and for the worlds
whose episode ended, ``herd`` (the summaries, as arrays, mask ``_herd``; in worlds with
obstacles with ``obstacle_world`` and ``collider``, as ``herd.env`` describes); every key has Gymnasium's
``_key`` mask of the worlds it holds values for. ``info["episode"]`` is left to
``gymnasium.wrappers.vector.RecordEpisodeStatistics``, whose key it is (it counts SAME_STEP
episodes right from Gymnasium 1.4 on; earlier versions count them as NEXT_STEP ones).

Continuous commands outside the ``Box(-1, 1)`` are clipped to it, as for the single env. The
worlds live in Rust: the env neither pickles nor is thread-safe (see ``herd.env``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _options, _spaces
from ._spaces import Actions, Observation
from .env import EVENTS, check_reset_options

_EVENTS = np.array(EVENTS)
_VECTOR_OPTION_KEYS = frozenset({"phase", "case", "reset_mask"})
_OUTCOMES = np.array([None, "ReachGoal", "Collision", "Timeout"], dtype=object)
_COLLIDERS = np.array([None, "human", "obstacle", "wall"], dtype=object)


def _mode(mode: AutoresetMode | str) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if mode in (m.value, m.name, m.name.lower()):
            return m
    raise ValueError(f"autoreset_mode={mode!r} is unknown (allowed: NEXT_STEP, SAME_STEP, DISABLED)")


class CrowdNavVectorEnv(_spaces.WorldsBacked, gym.vector.VectorEnv[Observation, Actions, np.ndarray]):
    """``num_envs`` worlds of ``herd/CrowdNav-v0`` with the same options (see the module doc).
    With ``continuous=True`` a command outside the ``Box(-1, 1, (2,))`` is clipped to it."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        render_size: int = 480,
        **options: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be an integer >= 1")
        _spaces.check_render_mode(render_mode)
        mode = _mode(autoreset_mode)
        self.options = _options.resolve(options)
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._w = _spaces.make_worlds(self.options, self.num_envs, mode.name.lower(), render_mode is not None)
        self.single_observation_space = _spaces.observation_space(self._w, self.options.obs)
        self.single_action_space = _spaces.action_space(self._w)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._discrete = self._w.n_actions > 0
        self._seeded = False
        self._lead = (self.num_envs,)

    def _seed(self, seed: int | list[int] | None) -> None:
        if seed is None:
            if self._seeded:
                return
            seed = int(self.np_random.integers(2**63))
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, bool):
            raise TypeError(f"reset: seed={seed!r} must be an integer or a list of integers")
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset: {len(seeds)} seeds given for {self.num_envs} worlds")
        for i, s in enumerate(seeds):
            self._w.seed(i, s & (2**64 - 1))
        self._seeded = True

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        phase, case = check_reset_options(options, _VECTOR_OPTION_KEYS)
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(f"reset: reset_mask must be a bool array of shape ({self.num_envs},)")
        self._seed(seed)
        for i in np.flatnonzero(mask):
            self._w.reset(int(i), phase, None if case is None else case + int(i))
        episodes = [self._w.episode(i) for i in range(self.num_envs)]
        info = {"phase": np.array([p for p, _ in episodes]), "case": np.array([c for _, c in episodes])}
        return self._obs(self._w.observe()), self._masked(info)

    def step(
        self, actions: Actions
    ) -> tuple[Observation, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        arr: np.ndarray
        if self._discrete:
            given = np.asarray(actions)
            if given.dtype.kind not in "iu":
                raise TypeError(f"actions: expected integer indices, not an array of {given.dtype}")
            arr = np.ascontiguousarray(given, dtype=np.int64)
        else:
            try:
                arr = np.ascontiguousarray(actions, dtype=np.float32)
            except (TypeError, ValueError):
                raise TypeError(
                    f"actions: expected ({self.num_envs}, 2) floats in [-1, 1] (values outside are clipped to it)"
                ) from None
        obs, reward, terminated, truncated, event, dmin, final_obs = self._w.step(arr)
        info: dict[str, Any] = self._masked({"event": _EVENTS[event], "min_dist": dmin})
        ended = terminated | truncated
        if ended.any():
            info["herd"], info["_herd"] = self._summaries(ended), ended
            if final_obs is not None:
                fin = self._obs(final_obs)
                objs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    objs[i] = {k: v[i] for k, v in fin.items()} if isinstance(fin, dict) else fin[i]
                info["final_obs"], info["_final_obs"] = objs, ended
        return self._obs(obs), reward, terminated, truncated, info

    def _masked(self, info: dict[str, Any]) -> dict[str, Any]:
        """``info`` with Gymnasium's mask ``_key`` (every world) beside each of its keys."""
        for k in list(info):
            info["_" + k] = np.ones(self.num_envs, dtype=bool)
        return info

    def _summaries(self, ended: np.ndarray) -> dict[str, np.ndarray]:
        out = self._w.ended_summaries()
        out["outcome"] = _OUTCOMES[out["outcome"]]
        if "collider" in out:
            out["collider"] = _COLLIDERS[out["collider"]]
        for k in list(out):
            out["_" + k] = ended
        return out

    def render(self) -> tuple[np.ndarray, ...] | None:  # type: ignore[override,unused-ignore]  # as in env.py
        if self.render_mode is None:
            gym.logger.warn("render() needs render_mode='rgb_array' when making the env")
            return None
        return tuple(self._w.render(i, self.render_size, self.render_size) for i in range(self.num_envs))
