"""``CrowdNavEnv``: CrowdNav's crowd world as a ``gymnasium.Env`` (``herd/CrowdNav-v0``).

One world of the Rust core (``herd._herd.Worlds``): each ``step`` is one call into Rust.

- ``reset(seed=s)`` seeds the world; each reset without options then plays the world's next
  training case (a function of ``s`` and the number of resets since, so the same seed gives
  the same episodes). ``reset(options={"phase": "test", "case": k})`` plays exactly
  ``herd simulate``'s case ``k`` of that phase (seed 1000 + k for test, k for val, 2000 + k
  for train) and leaves the training sequence where it was.
- ``terminated`` on ReachGoal or Collision, ``truncated`` on Timeout (the world's own time
  limit: no ``TimeLimit`` wrapper is needed). ``info`` has ``event`` (``"Nothing"``,
  ``"Danger"``, ``"ReachGoal"``, ``"Collision"``, ``"Timeout"``, and in worlds with obstacles
  ``"CollisionObstacle"``, ``"CollisionWall"``) and ``min_dist`` (the smallest boundary
  distance to a human during the step, m), and at the end ``herd``: the episode's summary
  (outcome, steps, time, discounted reward, Danger steps, path length; in worlds with
  obstacles ``obstacle_world`` and ``collider``: ``"human"``, ``"obstacle"``, ``"wall"`` or
  None), what ``herd.metrics`` aggregates into ``herd test``'s numbers (with
  ``collision_human_rate`` / ``collision_obstacle_rate`` / ``collision_wall_rate`` there). ``info["episode"]`` is left
  to Gymnasium's ``RecordEpisodeStatistics`` (and SB3's and CleanRL's loggers), whose key it is.
- ``continuous=True``: the action is a ``Box(-1, 1, (2,))`` command; values outside the box
  are clipped to it (as ``gymnasium.wrappers.ClipAction`` would), NaN or ∞ is a ``ValueError``.
- ``render_mode="rgb_array"``: ``render()`` returns the world now as ``(H, W, 3)`` uint8,
  drawn by herd's own renderer (no matplotlib, no ffmpeg).
- An env lives in Rust: it neither pickles nor is thread-safe. Make one per process (e.g.
  ``gymnasium.make`` in each worker) and one per thread, or one vector env for many worlds.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import _herd, _options, _spaces
from ._spaces import Action, Observation

EVENTS: tuple[str, ...] = tuple(_herd.EVENT_NAMES)
_OPTION_KEYS = frozenset({"phase", "case"})


def check_reset_options(options: dict[str, Any] | None, allowed: frozenset[str]) -> tuple[str | None, int | None]:
    """``(phase, case)`` from reset options, refusing unknown keys and wrong types."""
    if options is None:
        return None, None
    if not isinstance(options, dict):
        raise TypeError(f"reset(options=...) takes a dict, not {type(options).__name__}")
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"reset: unknown option {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")
    phase, case = options.get("phase"), options.get("case")
    if phase is not None and phase not in ("train", "val", "test"):
        raise ValueError(f"reset: phase={phase!r} is unknown (allowed: 'train', 'val', 'test')")
    if case is not None:
        if isinstance(case, bool) or not isinstance(case, (int, np.integer)) or case < 0:
            raise ValueError(f"reset: case={case!r} must be an integer >= 0")
        case = int(case)
    if phase is not None and case is None:
        raise ValueError(f"reset: options={{'phase': {phase!r}}} needs a 'case' too")
    return phase, case


class CrowdNavEnv(_spaces.WorldsBacked, gym.Env[Observation, Action]):
    """A robot crossing a circle of radius 4 m through humans moved by ORCA (see the module doc;
    every option is described in ``herd._options``). With ``continuous=True`` an action
    outside the ``Box(-1, 1, (2,))`` is clipped to it."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, render_size: int = 480, **options: Any) -> None:
        _spaces.check_render_mode(render_mode)
        self.options = _options.resolve(options)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        self._w = _spaces.make_worlds(self.options, 1, "disabled", render_mode is not None)
        self.observation_space = _spaces.observation_space(self._w, self.options.obs)
        self.action_space = _spaces.action_space(self._w)
        self._discrete = self._w.n_actions > 0
        self._seeded = False
        self._lead = ()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=seed)
        phase, case = check_reset_options(options, _OPTION_KEYS)
        if seed is not None:
            self._w.seed(0, int(seed) & (2**64 - 1))
            self._seeded = True
        elif not self._seeded:
            self._w.seed(0, int(self.np_random.integers(2**63)))
            self._seeded = True
        self._w.reset(0, phase, case)
        obs = self._w.observe()
        phase_now, case_now = self._w.episode(0)
        first = obs[0] if not isinstance(obs, tuple) else tuple(None if a is None else a[0] for a in obs)
        return self._obs(first), {
            "phase": phase_now,
            "case": case_now,
        }

    def step(self, action: Action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if not self._discrete:
            try:
                action = np.asarray(action, dtype=np.float32)
            except (TypeError, ValueError):
                raise TypeError(
                    f"action: expected 2 floats in [-1, 1] (values outside are clipped to it), not {action!r}"
                ) from None
        obs, reward, terminated, truncated, event, dmin = self._w.step_single(action)
        info: dict[str, Any] = {"event": EVENTS[event], "min_dist": dmin}
        if terminated or truncated:
            info["herd"] = self._w.summary(0)
        return self._obs(obs), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override,unused-ignore]  # gymnasium 1.1: TypeVar
        if self.render_mode is None:
            gym.logger.warn("render() needs render_mode='rgb_array' when making the env")
            return None
        return self._w.render(0, self.render_size, self.render_size)
