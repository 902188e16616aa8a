"""herd: human-aware robot navigation in crowds, from Python.

- ``gymnasium.make("herd/CrowdNav-v0", **options)`` — CrowdNav's world (exact RVO2 ORCA
  humans) as a Gymnasium env (:class:`herd.CrowdNavEnv`); ``gymnasium.make_vec(...,
  num_envs=N)`` steps N worlds in one native call (:class:`herd.CrowdNavVectorEnv`);
  ``scenario=`` names another world (:func:`herd.scenarios` lists the built-ins) or a
  scenario file, with every other option on top.
- :class:`herd.Policy` — a trained run (SARL, CADRL, LSTM-RL, OM-SARL) acting on those envs;
  :class:`herd.OrcaPolicy` — CrowdNav's ORCA robot.
- :func:`herd.train`, :func:`herd.test`, :func:`herd.metrics` — ``herd train`` / ``herd test``.
- :func:`herd.crowd.rollout` — a crowd stepped alone by PySocialForce's extended social force
  model, in PySocialForce's conventions.
- :func:`herd.viz.to_rerun` — an episode record (``herd simulate --record``) as a Rerun
  recording (``pip install 'herd[rerun]'``; Rerun is imported only there).
"""

from __future__ import annotations

import gymnasium as _gym

from . import _herd, crowd, viz
from .env import EVENTS, CrowdNavEnv
from .policy import OrcaPolicy, Policy
from .run import metrics, test, train
from .vector import CrowdNavVectorEnv

__version__: str = _herd.__version__
ENV_ID = "herd/CrowdNav-v0"


def scenarios() -> list[tuple[str, str]]:
    """The built-in scenarios as ``(name, description)``: the names ``scenario=`` takes
    besides a scenario file's path (``herd scenarios`` lists the same)."""
    return _herd.scenarios()


if ENV_ID not in _gym.registry:
    _gym.register(
        id=ENV_ID,
        entry_point="herd.env:CrowdNavEnv",
        vector_entry_point="herd.vector:CrowdNavVectorEnv",
        max_episode_steps=None,
    )

__all__ = [
    "ENV_ID",
    "EVENTS",
    "CrowdNavEnv",
    "CrowdNavVectorEnv",
    "OrcaPolicy",
    "Policy",
    "__version__",
    "crowd",
    "metrics",
    "scenarios",
    "test",
    "train",
    "viz",
]
