"""Episode records (``herd simulate --record DIR``) for viewers.

- :func:`read_record` — a record (a JSON file's path, or the dict it holds) checked field by
  field and held as arrays (:class:`Episode`); every viewer reads through it.
- :func:`view` — ``herd view``'s page: records, folders of records and run folders as one
  self-contained HTML file (episodes side by side with the policy's annotations, learning
  curves), opening from disk in any browser;
- :func:`to_rerun` — an episode as a Rerun recording (``.rrd``) over time, for Rerun's viewer
  (``rerun episode.rrd``); needs ``pip install 'herd[rerun]'`` (rerun-sdk, pinned: the
  ``.rrd`` format follows the SDK).

A record's ``frames[k]`` is the world at time ``frames[k].t`` (s); ``steps[k]`` is the action
taken in frame k, its sparse reward and its event, which lead to ``frames[k + 1]``. Lengths
are metres, velocities m/s, angles radians, in the world frame.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import rerun

__all__ = ["RECORD_VERSION", "Episode", "RecordLike", "read_record", "to_rerun", "view"]

#: The newest record format this module reads (the record's ``version``; a record without
#: the field is from before versions, and reads as 1).
RECORD_VERSION = 1

#: A record: the path of a JSON file written by ``herd simulate --record``, or its dict.
RecordLike = str | os.PathLike[str] | Mapping[str, Any]

F64 = npt.NDArray[np.float64]

_FIX = "write it with `herd simulate --record DIR` (or pass the dict such a file holds)"


# ---------------------------------------------------------------------------------------------
# Reading a record
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Episode:
    """An episode record, checked, as arrays (F frames, H humans, F - 1 steps)."""

    #: Where the record came from (its path, or ``"the record dict"``), for messages.
    source: str
    #: Each frame's time (s), shape (F,).
    t: F64
    #: The robot in each frame, ``[px, py, vx, vy]`` (m, m/s), shape (F, 4).
    robot: F64
    #: The robot's heading in each frame (rad), shape (F,); 0 in records from before headings.
    robot_theta: F64
    #: The humans in each frame, ``[px, py, vx, vy]`` (m, m/s), shape (F, H, 4).
    humans: F64
    #: The robot's radius (m).
    robot_radius: float
    #: The robot's goal (m), shape (2,).
    robot_goal: F64
    #: The distance to the goal at which the robot has arrived (m): ``env.goal_radius``, else
    #: the robot's radius.
    goal_radius: float
    #: Each human's radius (m), shape (H,).
    human_radii: F64
    #: Each human's goal as the record gives it (m), shape (H, 2).
    human_goals: F64
    #: Static obstacles and walls, each a vertex list (m), shape (V, 2): 2 vertices a
    #: segment, more a closed polygon.
    obstacles: list[F64]
    #: Each step's event kind (``"Nothing"``, ``"Danger"``, ``"ReachGoal"``, …), F - 1 of them.
    events: list[str]
    #: Each step's closest distance to a human for a ``Danger`` event (m), else NaN, shape (F - 1,).
    dmin: F64
    #: Each step's sparse reward, shape (F - 1,).
    rewards: F64
    #: The lidar's ranges in each frame (m), ray j at ``robot_theta + j·2π/R``, shape (F, R);
    #: ``None`` for a robot without a lidar.
    lidar: F64 | None
    #: Which humans the robot detects in each frame, shape (F, H); ``None`` when it sees all.
    detected: npt.NDArray[np.bool_] | None
    #: The record's ``version``, ``policy``, ``phase``, ``case``, ``seed`` and ``outcome``.
    info: dict[str, Any]


class _Reader:
    """Checks one record's fields, with messages naming the source, the field and the fix."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, field: str, problem: str, fix: str = _FIX) -> ValueError:
        return ValueError(f"{self.source}: {field}: {problem}; {fix}")

    def get(self, obj: Mapping[str, Any], key: str, field: str) -> Any:
        if not isinstance(obj, Mapping):
            raise self.error(field.rsplit(".", 1)[0], f"expected an object, found {type(obj).__name__}")
        if key not in obj:
            raise self.error(field, "missing (an episode record has it)")
        return obj[key]

    def array(self, value: Any, shape: tuple[int | None, ...], field: str) -> F64:
        """``value`` as float64 of ``shape`` (``None``: any length), finite."""
        want = "×".join("n" if n is None else str(n) for n in shape)
        wrong = self.error(field, f"expected numbers of shape {want}, found {_short(value)}")
        if isinstance(value, (str, bytes, Mapping)):
            raise wrong
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise wrong from None
        if arr.shape == (0,) and len(shape) == 2 and shape[0] in (None, 0):
            arr = arr.reshape(0, shape[1] or 0)  # no humans: `[]`
        if arr.ndim != len(shape) or any(n not in (None, m) for n, m in zip(shape, arr.shape, strict=True)):
            raise wrong
        if not np.isfinite(arr).all():
            raise self.error(field, "not every number is finite")
        return arr

    def number(self, value: Any, field: str) -> float:
        return float(self.array(value, (), field))


def _short(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (list, dict, str, int, float, type(None))) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _load(record: RecordLike) -> tuple[Mapping[str, Any], _Reader]:
    if isinstance(record, Mapping):
        return record, _Reader("the record dict")
    path = pathlib.Path(os.fspath(record))
    reader = _Reader(str(path))
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise reader.error("(file)", f"not JSON ({e})") from None
    if not isinstance(data, Mapping):
        raise reader.error("(file)", f"expected a JSON object, found {type(data).__name__}")
    return data, reader


def _check_version(rec: Mapping[str, Any], r: _Reader) -> int:
    version = rec.get("version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise r.error("version", f"expected a whole number ≥ 1, found {_short(version)}")
    if version > RECORD_VERSION:
        raise r.error(
            "version",
            f"record format {version}, and this herd reads up to {RECORD_VERSION}",
            "update herd, or write the record again with this one",
        )
    return version


def _frames(rec: Mapping[str, Any], r: _Reader, humans: int) -> dict[str, Any]:
    frames = r.get(rec, "frames", "frames")
    if not isinstance(frames, Sequence) or isinstance(frames, str) or not frames:
        raise r.error("frames", f"expected a non-empty list of frames, found {_short(frames)}")
    t, robot, theta, people, lidar, detected = [], [], [], [], [], []
    for k, frame in enumerate(frames):
        at = f"frames[{k}]"
        t.append(r.number(r.get(frame, "t", f"{at}.t"), f"{at}.t"))
        robot.append(r.array(r.get(frame, "robot", f"{at}.robot"), (4,), f"{at}.robot"))
        theta.append(r.number(frame.get("robot_theta", 0.0), f"{at}.robot_theta"))
        people.append(r.array(r.get(frame, "humans", f"{at}.humans"), (humans, 4), f"{at}.humans"))
        lidar.append(frame.get("lidar"))
        detected.append(frame.get("detected"))
    return {
        "t": np.array(t),
        "robot": np.stack(robot),
        "robot_theta": np.array(theta),
        "humans": np.stack(people),
        "lidar": _per_frame(r, lidar, "lidar", None),
        "detected": _per_frame(r, detected, "detected", humans),
    }


def _per_frame(r: _Reader, values: list[Any], name: str, width: int | None) -> Any:
    """An optional per-frame list (``lidar``, ``detected``): in every frame or in none."""
    present = [v is not None for v in values]
    if not any(present):
        return None
    if not all(present):
        k = present.index(False)
        raise r.error(f"frames[{k}].{name}", f"missing, and other frames have {name}")
    if width is None:
        width = len(values[0]) if isinstance(values[0], Sequence) else -1
    arr = r.array(values, (len(values), width), f"frames[].{name}")
    if name == "detected":
        if np.asarray(values).dtype != np.bool_:
            raise r.error("frames[].detected", "expected true/false for each human")
        return arr.astype(np.bool_)
    return arr


def _steps(rec: Mapping[str, Any], r: _Reader, frames: int) -> tuple[list[str], F64, F64]:
    steps = r.get(rec, "steps", "steps")
    if not isinstance(steps, Sequence) or isinstance(steps, str):
        raise r.error("steps", f"expected a list of steps, found {_short(steps)}")
    if len(steps) != frames - 1:
        raise r.error("frames", f"{frames} frames for {len(steps)} steps (expected one more frame than steps)")
    events, dmin, rewards = [], [], []
    for k, step in enumerate(steps):
        at = f"steps[{k}]"
        rewards.append(r.number(r.get(step, "reward", f"{at}.reward"), f"{at}.reward"))
        event = r.get(step, "event", f"{at}.event")
        kind = r.get(event, "kind", f"{at}.event.kind")
        if not isinstance(kind, str):
            raise r.error(f"{at}.event.kind", f"expected a name, found {_short(kind)}")
        events.append(kind)
        dmin.append(r.number(event["dmin"], f"{at}.event.dmin") if "dmin" in event else math.nan)
    return events, np.array(dmin, dtype=np.float64), np.array(rewards, dtype=np.float64)


def _obstacles(rec: Mapping[str, Any], r: _Reader) -> list[F64]:
    obstacles = rec.get("obstacles", [])
    if not isinstance(obstacles, Sequence) or isinstance(obstacles, str):
        raise r.error("obstacles", f"expected a list of vertex lists, found {_short(obstacles)}")
    out = [r.array(o, (None, 2), f"obstacles[{i}]") for i, o in enumerate(obstacles)]
    for i, o in enumerate(out):
        if len(o) < 2:
            raise r.error(f"obstacles[{i}]", f"{len(o)} vertices (a segment has 2, a polygon more)")
    return out


def read_record(record: RecordLike) -> Episode:
    """An episode record (the path of a JSON file ``herd simulate --record DIR`` wrote, or the
    dict it holds) checked and as arrays. Raises ``ValueError`` naming the file, the field
    and the fix for a record that is not one (a field missing or malformed, a ``version``
    newer than :data:`RECORD_VERSION`), and ``OSError`` for a file that cannot be read."""
    rec, r = _load(record)
    version = _check_version(rec, r)
    radii = r.array(r.get(rec, "human_radii", "human_radii"), (None,), "human_radii")
    h = len(radii)
    frames = _frames(rec, r, h)
    events, dmin, rewards = _steps(rec, r, len(frames["t"]))
    robot_radius = r.number(r.get(rec, "robot_radius", "robot_radius"), "robot_radius")
    env = rec.get("env")
    goal_radius = env.get("goal_radius") if isinstance(env, Mapping) else None
    return Episode(
        source=r.source,
        robot_radius=robot_radius,
        robot_goal=r.array(r.get(rec, "robot_goal", "robot_goal"), (2,), "robot_goal"),
        goal_radius=robot_radius if goal_radius is None else r.number(goal_radius, "env.goal_radius"),
        human_radii=radii,
        human_goals=r.array(r.get(rec, "human_goals", "human_goals"), (h, 2), "human_goals"),
        obstacles=_obstacles(rec, r),
        events=events,
        dmin=dmin,
        rewards=rewards,
        info={"version": version, **{k: rec.get(k) for k in ("policy", "phase", "case", "seed", "outcome")}},
        **frames,
    )


# ---------------------------------------------------------------------------------------------
# Rerun
# ---------------------------------------------------------------------------------------------

#: Colours (RGB): the robot, its goal, undetected humans, obstacles; humans by index.
ROBOT_COLOR = (230, 170, 0)
GOAL_COLOR = (220, 40, 40)
UNDETECTED_COLOR = (160, 160, 160)
OBSTACLE_COLOR = (60, 60, 60)
HUMAN_COLORS = [(31, 119, 180), (44, 160, 44), (148, 103, 189), (23, 190, 207), (140, 86, 75), (227, 119, 194)]

#: The TextLog level of each event (``Nothing`` and unknown kinds: DEBUG).
EVENT_LEVELS = {
    "Danger": "WARN",
    "Timeout": "WARN",
    "ReachGoal": "INFO",
    "Collision": "ERROR",
    "CollisionObstacle": "ERROR",
    "CollisionWall": "ERROR",
}


def _import_rerun(what: str) -> None:
    """Imports the Rerun SDK (an optional extra), or says how to install it."""
    try:
        import rerun  # noqa: F401
    except ImportError as e:
        raise ImportError(f"{what} needs the Rerun SDK ({e}); install it with: pip install 'herd[rerun]'") from e


def to_rerun(record: RecordLike, path: str | os.PathLike[str]) -> pathlib.Path:
    """Writes an episode record as a Rerun recording at ``path`` (an ``.rrd`` file, replaced
    whole: written beside it, then renamed), for Rerun's viewer (``rerun episode.rrd``); no
    viewer is started and nothing is sent over the network. Returns the path.

    Two timelines: ``t``, each frame's time (a duration, s), and ``step``, the frame's index.
    The entities (positions m, velocities m/s, world frame; Rerun's 2D view draws y down):

    - ``world/robot`` — a disc of the robot's radius (``Points2D``, label ``robot``), with
      ``velocity`` and ``heading`` (``Arrows2D``: the velocity over 1 s, the heading as long as
      the radius), ``trail`` (``LineStrips2D``, the path up to the frame), ``goal`` (static,
      a disc of the goal radius) and, for a robot with a lidar, ``lidar`` (the rays' hits);
    - ``world/humans/{i}`` — human i as a disc of its radius (label ``human i``; grey while
      the robot does not detect it), with ``velocity``, ``trail`` and ``goal`` (static);
    - ``world/obstacles`` — the static obstacles and walls (``LineStrips2D``, polygons closed);
    - ``episode/event`` (``TextLog``) and ``episode/reward`` (``Scalars``) — step k's event and
      sparse reward, at frame k + 1 (the frame the step led to);
    - ``episode/info`` — the policy, phase, case, seed, outcome (static ``TextDocument``).

    ``record`` is the path of a record JSON (``herd simulate --record DIR``) or its dict; a
    malformed record raises ``ValueError`` naming the field (see :func:`read_record`).
    """
    ep = read_record(record)
    _import_rerun("herd.viz.to_rerun")
    import rerun as rr

    out = pathlib.Path(os.fspath(path))
    if not out.parent.is_dir():
        raise FileNotFoundError(f"{out}: the folder {out.parent} does not exist; create it first")
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        rec = rr.RecordingStream("herd", recording_id=_recording_id(ep))
        rec.set_log_time_enabled(False)
        rec.save(tmp)
        _log_episode(rec, ep)
        rec.flush()
        rec.disconnect()
        if not tmp.is_file():
            raise RuntimeError(f"{out}: Rerun wrote nothing (is logging disabled, e.g. RERUN=off?)")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def _recording_id(ep: Episode) -> str:
    i = ep.info
    return f"{i['policy']}-{i['phase']}-{i['case']}-seed{i['seed']}"


def _log_episode(rec: rerun.RecordingStream, ep: Episode) -> None:
    import rerun as rr

    _log_static(rec, ep)
    for k in range(len(ep.t)):
        rec.set_time("step", sequence=k)
        rec.set_time("t", duration=np.timedelta64(round(float(ep.t[k]) * 1e9), "ns"))
        _log_robot(rec, ep, k)
        for i in range(len(ep.human_radii)):
            _log_human(rec, ep, k, i)
        if k > 0:
            event = ep.events[k - 1]
            text = event if math.isnan(ep.dmin[k - 1]) else f"{event} (dmin {ep.dmin[k - 1]:.3f} m)"
            rec.log("episode/event", rr.TextLog(text, level=EVENT_LEVELS.get(event, "DEBUG")), strict=True)
            rec.log("episode/reward", rr.Scalars([ep.rewards[k - 1]]), strict=True)


def _log_static(rec: rerun.RecordingStream, ep: Episode) -> None:
    import rerun as rr

    info = "\n".join(f"- **{key}**: {value}" for key, value in ep.info.items())
    rec.log("episode/info", rr.TextDocument(f"# {ep.source}\n\n{info}\n", media_type="text/markdown"), static=True)
    goal = rr.Points2D([ep.robot_goal], radii=[ep.goal_radius], colors=[GOAL_COLOR], labels=["robot goal"])
    rec.log("world/robot/goal", goal, static=True, strict=True)
    for i, g in enumerate(ep.human_goals):
        label = f"goal of human {i}"
        human_goal = rr.Points2D([g], radii=[0.05], colors=[_human_color(i)], labels=[label])
        rec.log(f"world/humans/{i}/goal", human_goal, static=True, strict=True)
    if ep.obstacles:
        strips = [np.vstack([o, o[:1]]) if len(o) > 2 else o for o in ep.obstacles]
        rec.log("world/obstacles", rr.LineStrips2D(strips, colors=[OBSTACLE_COLOR]), static=True, strict=True)


def _log_robot(rec: rerun.RecordingStream, ep: Episode, k: int) -> None:
    import rerun as rr

    pos, vel, theta = ep.robot[k, :2], ep.robot[k, 2:], ep.robot_theta[k]
    disc = rr.Points2D([pos], radii=[ep.robot_radius], colors=[ROBOT_COLOR], labels=["robot"])
    rec.log("world/robot", disc, strict=True)
    rec.log("world/robot/velocity", rr.Arrows2D(origins=[pos], vectors=[vel], colors=[ROBOT_COLOR]), strict=True)
    heading = ep.robot_radius * np.array([math.cos(theta), math.sin(theta)])
    rec.log("world/robot/heading", rr.Arrows2D(origins=[pos], vectors=[heading], colors=[(0, 0, 0)]), strict=True)
    rec.log("world/robot/trail", rr.LineStrips2D([ep.robot[: k + 1, :2]], colors=[ROBOT_COLOR]), strict=True)
    if ep.lidar is not None and ep.lidar.shape[1] > 0:
        ranges = ep.lidar[k]
        angles = theta + np.arange(len(ranges)) * (2 * math.pi / len(ranges))
        hits = pos + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        rec.log("world/robot/lidar", rr.Points2D(hits, radii=[0.03], colors=[GOAL_COLOR]), strict=True)


def _log_human(rec: rerun.RecordingStream, ep: Episode, k: int, i: int) -> None:
    import rerun as rr

    pos, vel = ep.humans[k, i, :2], ep.humans[k, i, 2:]
    seen = ep.detected is None or bool(ep.detected[k, i])
    color = _human_color(i) if seen else UNDETECTED_COLOR
    disc = rr.Points2D([pos], radii=[ep.human_radii[i]], colors=[color], labels=[f"human {i}"])
    rec.log(f"world/humans/{i}", disc, strict=True)
    rec.log(f"world/humans/{i}/velocity", rr.Arrows2D(origins=[pos], vectors=[vel], colors=[color]), strict=True)
    rec.log(f"world/humans/{i}/trail", rr.LineStrips2D([ep.humans[: k + 1, i, :2]], colors=[color]), strict=True)


def _human_color(i: int) -> tuple[int, int, int]:
    return HUMAN_COLORS[i % len(HUMAN_COLORS)]


def view(
    *paths: str | os.PathLike[str],
    out: str | os.PathLike[str] = "view.html",
    case: int | None = None,
) -> pathlib.Path:
    """Writes ``herd view``'s page of ``paths`` at ``out`` and returns its path.

    Each path is an episode record (``.json``), a folder of records (``herd simulate --record``
    or ``--failures``), or a run folder: its learning curves and, with ``case``, its policy
    played on that test case, annotated (action values and attention, or a PPO policy's
    distribution and value). The same case of several paths plays side by side. A record that
    cannot be read is shown on the page as its error; a path that does not exist raises
    ``ValueError``. The page is replaced whole (written beside it, then renamed).
    """
    from . import _herd

    if not paths:
        raise ValueError("herd.viz.view: name at least one record, folder of records or run folder")
    if case is not None and (not isinstance(case, int) or isinstance(case, bool) or case < 0):
        raise ValueError(f"case: {case!r} is not a test case number (an int ≥ 0)")
    html = _herd.view_page([os.fspath(p) for p in paths], case)
    target = pathlib.Path(os.fspath(out))
    if not target.parent.is_dir():
        raise FileNotFoundError(f"{target}: the folder {target.parent} does not exist; create it first")
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(html, encoding="utf-8")
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target
