"""Robots from Python: ``Policy`` (a trained run of ``herd train``, any network kind) and
``OrcaPolicy`` (CrowdNav's ORCA robot), acting on herd's envs exactly as ``herd test`` and
``herd simulate`` act.

``Policy.act(env)`` decides from the world inside the env (the robot's full state and what it
sees of the humans, in float64), so a Python loop over ``env.step(policy.act(env))`` gives
``herd test``'s episodes bit for bit. On a vector env it decides for every world in one call.
It also takes a ``dict`` observation (``obs="dict"``) of any source.

A ``Policy`` pickles (its run folder's path, configuration and weights), so Ray and
``multiprocessing`` can ship it to workers that may not see the run folder. One policy is not
thread-safe: a second thread calling it while it decides gets a ``RuntimeError`` saying so.
"""

from __future__ import annotations

import json
import os
import pathlib
import tempfile
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _herd


def _worlds_of(env: Any) -> _herd.Worlds | None:
    base = getattr(env, "unwrapped", env)
    w = getattr(base, "worlds", None)
    return w if isinstance(w, _herd.Worlds) else None


class Policy:
    """A trained robot: a value run's network, encoder, action set and one-step lookahead, or
    a PPO run's policy network (its deterministic action: the categorical's argmax or the
    Gaussian's mean). A recurrent PPO network (DS-RNN) keeps one state per world, started
    afresh at each episode's first step."""

    def __init__(self, inner: _herd.Policy):
        self._p = inner
        #: Lookahead values of the last ``act(..., annotate=True)``: ``(actions,)`` or ``(n, actions)``.
        self.action_values: np.ndarray | None = None
        #: Attention weights over the humans of the last annotated decision (NaN without attention).
        self.attention: np.ndarray | None = None

    @classmethod
    def load(cls, run_dir: str | os.PathLike[str]) -> Policy:
        """The final policy of a finished run folder (``config.toml`` + ``model.safetensors``).

        ``run_dir`` is resolved as Python resolves paths (``~`` expanded, a relative path from
        the current directory); the policy keeps it absolute (``run_dir``), and an error names
        the folder it tried."""
        return cls(_herd.Policy.load(_resolve(run_dir)))

    def __reduce__(self) -> tuple[Any, tuple[str, str, bytes]]:
        # By value: a worker that cannot see the run folder still gets the same policy.
        return _unpickle, (self.run_dir, self._p.config_toml, self._p.model_bytes())

    @property
    def run_dir(self) -> str:
        """The run folder it was loaded from, absolute."""
        return self._p.run_dir

    @property
    def algorithm(self) -> str:
        """The run's learner: ``"value"`` or ``"ppo"``."""
        return self._p.algorithm

    @property
    def kind(self) -> str:
        """The network: ``"sarl"``, ``"cadrl"``, ``"lstm_rl"`` or ``"om_sarl"`` (value runs),
        ``"mlp"`` or ``"dsrnn"`` (PPO runs)."""
        return self._p.kind

    @property
    def action_space(self) -> str | None:
        """The action set it picks from; None for a PPO policy of continuous commands."""
        return self._p.action_space

    @property
    def lookahead(self) -> str | None:
        """``"cvm"`` (humans at constant velocity) or ``"query_env"`` (the true simulator);
        None for a PPO policy."""
        return self._p.lookahead

    @property
    def num_params(self) -> int:
        return self._p.num_params

    @property
    def config_toml(self) -> str:
        """The run's resolved configuration."""
        return self._p.config_toml

    def env_options(self) -> dict[str, Any]:
        """Options for ``gymnasium.make("herd/CrowdNav-v0", **options)`` giving the world the
        run was trained and tested in, with the policy's action set (``continuous=True`` for a
        PPO policy of continuous commands)."""
        env: dict[str, Any] = json.loads(self._p.env_json)
        env.pop("name", None)  # a scenario world's name: its fields are all here, resolved
        if self.action_space is None:
            return {**env, "continuous": True}
        return {**env, "action_space": self.action_space}

    def weights(self) -> dict[str, npt.NDArray[np.float32]]:
        """The network's tensors by name (PyTorch layout, float32 copies)."""
        return self._p.weights()

    def act(self, env_or_obs: Any, annotate: bool = False) -> Any:
        """The greedy action index: for a herd env (an ``int``), a herd vector env (an int64
        array, one per world), or a dict observation ``{"robot": (9,), "humans": (N, 5)}``
        (value policies). A PPO policy of continuous commands gives a float32 command
        ``(2,)`` for an env, ``(n, 2)`` for a vector env."""
        worlds = _worlds_of(env_or_obs)
        single = getattr(getattr(env_or_obs, "unwrapped", env_or_obs), "num_envs", None) is None
        if worlds is not None and self.algorithm == "ppo" and self.action_space is None:
            self.action_values = self.attention = None
            cmds = self._p.act_commands(worlds)
            return cmds[0] if single else cmds
        if worlds is not None:
            idx, values, attention = self._p.act_worlds(worlds, annotate)
            if single:
                self.action_values = None if values is None else values[0]
                self.attention = None if attention is None else attention[0]
                return int(idx[0])
            self.action_values, self.attention = values, attention
            return idx
        if isinstance(env_or_obs, dict) and {"robot", "humans"} <= set(env_or_obs):
            robot = np.ascontiguousarray(env_or_obs["robot"], dtype=np.float64)
            humans = np.ascontiguousarray(env_or_obs["humans"], dtype=np.float64)
            if humans.ndim != 2:
                raise ValueError(f"humans must be (N, 5), got shape {humans.shape}")
            self.action_values = self.attention = None
            return int(self._p.act_joint(robot, humans))
        raise TypeError(
            "Policy.act takes a herd env, a herd vector env, or a dict observation "
            "{'robot', 'humans'} (obs='dict'), not "
            f"{type(env_or_obs).__name__}: SARL's rows lack the world-frame state the lookahead needs"
        )

    def __repr__(self) -> str:
        return f"Policy(kind={self.kind!r}, action_space={self.action_space!r}, params={self.num_params})"


def _resolve(run_dir: str | os.PathLike[str]) -> str:
    return os.path.abspath(os.path.expanduser(os.fspath(run_dir)))


def _unpickle(run_dir: str, config_toml: str, model: bytes) -> Policy:
    """A pickled ``Policy``, rebuilt from its configuration and weights (in a temporary copy
    of its run folder), remembering the folder it came from."""
    with tempfile.TemporaryDirectory(prefix="herd-policy-") as d:
        (pathlib.Path(d) / "config.toml").write_text(config_toml)
        (pathlib.Path(d) / "model.safetensors").write_bytes(model)
        return Policy(_herd.Policy.load(d, run_dir))


class OrcaPolicy:
    """CrowdNav's ORCA robot (it sees every human), for envs made with ``continuous=True``:
    ``act(env)`` returns the command ``velocity / v_pref`` that the env scales back."""

    def __init__(self, safety_space: float = 0.0) -> None:
        self.safety_space = float(safety_space)

    def act(self, env: Any) -> np.ndarray:
        """The command for a herd env (``(2,)``) or every world of a vector env (``(n, 2)``)."""
        worlds = _worlds_of(env)
        if worlds is None:
            raise TypeError(f"OrcaPolicy.act takes a herd env or vector env, not {type(env).__name__}")
        if worlds.n_actions:
            raise ValueError("OrcaPolicy commands velocities: make the env with continuous=True")
        cmds = worlds.orca_commands(self.safety_space)
        if getattr(getattr(env, "unwrapped", env), "num_envs", None) is None:
            first: np.ndarray = cmds[0]
            return first
        return cmds
