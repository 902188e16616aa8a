"""A Stable-Baselines3 ``VecEnv`` over herd's native vector env (imports SB3 on import of this
module only: ``import herd`` never does).

``CrowdNavSB3VecEnv(num_envs, seed=0, **options)`` steps all worlds in one native call with
SB3's conventions: done = terminated or truncated, the world resets at once (SAME_STEP) and
``infos[i]["terminal_observation"]`` holds the last observation; ``"TimeLimit.truncated"``
marks timeouts; ``infos[i]["episode"]`` has SB3's ``r`` (return), ``l`` (length) and ``t``
(seconds since start) at each episode end, plus herd's own summary under ``"herd"``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .vector import CrowdNavVectorEnv

Indices = int | Iterable[int] | None


class CrowdNavSB3VecEnv(VecEnv):  # type: ignore[misc]  # SB3 ships no type information
    """``num_envs`` worlds of ``herd/CrowdNav-v0`` (``options`` as for ``gymnasium.make``)."""

    def __init__(self, num_envs: int = 8, seed: int | None = 0, **options: Any):
        self.venv = CrowdNavVectorEnv(num_envs=num_envs, autoreset_mode="same_step", **options)
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._seed_value = seed
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(num_envs)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._t0 = time.time()

    def reset(self) -> Any:
        obs, _ = self.venv.reset(seed=self._seed_value)
        self._seed_value = None
        self._returns[:] = 0
        self._lengths[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() before step_async(actions)")
        obs, rewards, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        self._returns += rewards
        self._lengths += 1
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            ep = {k: v[i] for k, v in info["herd"].items() if not k.startswith("_")}
            infos[i] = {
                "terminal_observation": info["final_obs"][i],
                "TimeLimit.truncated": bool(trunc[i]),
                "episode": {"r": float(self._returns[i]), "l": int(self._lengths[i]), "t": time.time() - self._t0},
                "herd": ep,
            }
            self._returns[i] = 0
            self._lengths[i] = 0
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seed_value = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: Indices = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Indices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Indices = None, **kwargs: Any) -> list[Any]:
        raise NotImplementedError("the worlds are native: they have no per-world Python methods")

    def env_is_wrapped(self, wrapper_class: type, indices: Indices = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
