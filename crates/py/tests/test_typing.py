"""The package's types as a user's type checker sees them: ``reset``/``step`` of the env and
the vector env are typed, and ``CrowdNavEnv`` is a parameterised ``gymnasium.Env``. mypy
checks a snippet whose lines marked ``# error`` must be (and no others may be) errors."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

import herd

SNIPPET = """
from typing import Any

import gymnasium as gym
import numpy as np

import herd

env = herd.CrowdNavEnv()
obs, info = env.reset(seed=0)
wrong_info: int = info  # error
obs, reward, terminated, truncated, info = env.step(0)
ok_reward: float = reward
wrong_reward: str = reward  # error
wrong_terminated: str = terminated  # error
as_env: gym.Env[np.ndarray | dict[str, np.ndarray], Any] = env
wrong_env: gym.Env[str, Any] = env  # error

envs = herd.CrowdNavVectorEnv(num_envs=2)
vobs, vinfo = envs.reset(seed=0)
wrong_vinfo: int = vinfo  # error
_, rewards, terms, truncs, _ = envs.step(np.zeros(2, dtype=np.int64))
ok_rewards: np.ndarray = rewards
wrong_rewards: str = rewards  # error
"""


def test_reset_and_step_are_typed_for_a_users_type_checker(tmp_path):
    snippet = tmp_path / "snippet.py"
    snippet.write_text(SNIPPET)
    # mypy finds an installed package (py.typed) in site-packages, an editable one (maturin
    # develop) only on MYPYPATH.
    root = pathlib.Path(herd.__file__).resolve().parent.parent
    env = dict(os.environ)
    if root.name not in ("site-packages", "dist-packages"):
        env["MYPYPATH"] = str(root)
    cmd = [sys.executable, "-m", "mypy", "--strict", "--no-incremental", "--config-file", os.devnull, str(snippet)]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env)
    errors = {int(m.group(1)) for m in re.finditer(r"snippet\.py:(\d+): error", out.stdout)}
    wanted = {i for i, line in enumerate(SNIPPET.splitlines(), 1) if line.endswith("# error")}
    assert errors == wanted, out.stdout
