"""The options of ``herd/CrowdNav-v0``: keyword arguments → the Rust world's configuration.

Every ``[env]`` field of a herd run config is an option with the same name and default
(``humans=5``, ``scenario="circle"``, ``robot_visible=False``, ``kinematics="holonomic"``, …;
``reward`` takes a dict of ``[env.reward]`` fields, ``reward_shaping=True`` is short for
``reward={"shaping": True}``; the tables of worlds beyond CrowdNav's, ``sensor``, ``spawn``,
``obstacles``, ``goals``, take dicts too). ``scenario`` is one of CrowdNav's placements
(``"circle"``, ``"square"``), a built-in scenario (``herd.scenarios()``: ``"height"``,
``"hallway"``, …) or the path of a scenario file; every other option is then put on top of the
scenario's fields, as a run's ``[env]`` is on top of its ``scenario`` (dicts merge key by key):
``gym.make("herd/CrowdNav-v0", scenario="height", humans=6)``. Besides them:

- ``obs``: ``"flat"`` (default: SARL's robot-centric rows, one float32 vector of
  ``humans × 13``), ``"rows"`` (the same as ``(humans, 13)``) or ``"dict"`` (the world-frame
  state as float64: ``robot`` ``(9,)``, ``humans`` ``(humans, 5)``). ``humans`` is the most
  an episode can have (``humans + static_humans``). In worlds beyond CrowdNav's (spawn rules,
  obstacles, crowd ranges, sensors: every scenario but circle and square crossing) ``dict``
  adds ``humans_mask`` ``(humans,)`` bool, true for a real human that the robot's sensor gives
  (row k is human k; absent or undetected humans' rows are zeros), and ``lidar`` ``(rays,)``
  (ranges, m) for a robot with one; CrowdNav's own worlds, whose every row is a real human,
  have no mask, so their observations keep their keys and bytes. The rows (``flat``,
  ``rows``) are those of the observed humans, then rows of the placeholder human the value
  networks score an empty world with (at rest, 10 m behind the robot, radius 0.3 m);
- ``action_space``: ``"paper"`` (9 actions, the default for a holonomic robot),
  ``"crowdnav"`` (81), ``"crowdnav_unicycle"`` (81, the default for a unicycle robot) or
  ``"turtlebot"`` (HEIGHT's 9 changes of speed and angular velocity, the default for
  ``kinematics="turtlebot"``); DS-RNN's and CrowdNav++'s unicycles
  (``kinematics="dsrnn_unicycle"``, ``"crowdnav_pp_unicycle"``) have no discrete set and
  need ``continuous=True``;
- ``continuous=True``: a ``Box(-1, 1, (2,))`` command scaled to v_pref instead of an index
  (for the robots that steer by changes: the change of speed and of heading or angular
  velocity, scaled to their limits).
  A command outside the box is clipped to it, value by value (what Gymnasium's ``ClipAction``
  does); a holonomic command longer than 1 is then scaled to length 1. NaN or ∞ is an error.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

from . import _herd

OBS_MODES = ("flat", "rows", "dict")
_DEFAULT_SPACES = {"unicycle": "crowdnav_unicycle", "turtlebot": "turtlebot"}
_CONTINUOUS_ONLY = ("dsrnn_unicycle", "crowdnav_pp_unicycle")
_DEFAULT_ENV: dict[str, Any] = json.loads(_herd.default_env())
#: The ``[env]`` fields that the default world leaves out of its config (scenario worlds'):
#: options too, checked by the Rust core like every other field.
_WORLD_FIELDS = frozenset(
    {
        "sensor",
        "min_humans",
        "static_humans",
        "min_static_humans",
        "robot_visible_p",
        "goal_radius",
        "spawn",
        "obstacles",
        "goals",
    }
)


@dataclass(frozen=True)
class WorldOptions:
    """Resolved options: the ``[env]`` JSON and how the agent sees and acts."""

    env_json: str
    env: dict[str, Any]
    obs: str
    action_space: str | None


def resolve(options: dict[str, Any]) -> WorldOptions:
    """Checks ``options`` and splits them into the world's config and the interface."""
    opts = dict(options)
    obs = opts.pop("obs", "flat")
    if obs not in OBS_MODES:
        raise ValueError(f"herd/CrowdNav-v0: obs={obs!r} is unknown (allowed: {', '.join(OBS_MODES)})")
    continuous = opts.pop("continuous", False)
    if not isinstance(continuous, bool):
        raise TypeError(f"herd/CrowdNav-v0: continuous must be True or False, not {continuous!r}")
    space = opts.pop("action_space", None)
    if space is not None and not isinstance(space, str):
        raise TypeError(f"herd/CrowdNav-v0: action_space must be a string, not {space!r}")
    if opts.pop("reward_shaping", False):
        reward = dict(opts.get("reward") or {})
        reward["shaping"] = True
        opts["reward"] = reward
    unknown = sorted(set(opts) - set(_DEFAULT_ENV) - _WORLD_FIELDS)
    if unknown:
        allowed = sorted(
            set(_DEFAULT_ENV) | _WORLD_FIELDS | {"obs", "continuous", "action_space", "reward_shaping"}
        )
        raise ValueError(
            f"herd/CrowdNav-v0: unknown option {unknown[0]!r} (allowed: {', '.join(allowed)})"
        )
    env_json, env = _world(opts)
    if continuous:
        if space is not None:
            raise ValueError("herd/CrowdNav-v0: continuous=True takes no action_space")
    elif space is None:
        kinematics = env.get("kinematics")
        if kinematics in _CONTINUOUS_ONLY:
            raise ValueError(
                f"herd/CrowdNav-v0: kinematics={kinematics!r} has no discrete action set: "
                "pass continuous=True"
            )
        space = _DEFAULT_SPACES.get(str(kinematics), "paper")
    return WorldOptions(env_json=env_json, env=env, obs=obs, action_space=None if continuous else space)


def _dumps(env: dict[str, Any]) -> str:
    try:
        return json.dumps(env, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"herd/CrowdNav-v0: an option is not a finite number, string or bool: {e}") from None


def _world(opts: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The world's ``[env]`` as JSON and as a dict: the options on top of SPEC's defaults, or,
    with ``scenario``, on top of that scenario's fields (resolved by the Rust core, whose
    errors name the scenario's file, the field and what is allowed)."""
    scenario = opts.pop("scenario", None)
    if scenario is None:
        env = {**_DEFAULT_ENV, **opts}
        if isinstance(env.get("reward"), dict):
            env["reward"] = {**_DEFAULT_ENV["reward"], **env["reward"]}
        return _dumps(env), env
    if not isinstance(scenario, (str, os.PathLike)):
        raise TypeError(
            f"herd/CrowdNav-v0: scenario must be a name or a path, not {scenario!r} (names: herd.scenarios())"
        )
    env_json = _herd.scenario_env(os.fspath(scenario), _dumps(opts))
    world: dict[str, Any] = json.loads(env_json)
    return env_json, world
