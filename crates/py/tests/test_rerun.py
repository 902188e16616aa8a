"""herd.viz.to_rerun: an episode record as a Rerun recording, read back with Rerun's own reader
(``rerun.chunk.RrdReader``) and checked against the record's numbers (stored as float32)."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

import herd
from herd import viz

FIXTURES = pathlib.Path(__file__).with_name("fixtures")
CIRCLE = FIXTURES / "record_circle.json"
HEIGHT = FIXTURES / "record_small_height.json"


def _record(path: pathlib.Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def _read_rrd(path: pathlib.Path) -> dict[str, pa.Table]:
    """Every entity's rows (static ones without timelines), temporal rows in step order."""
    batches: dict[str, list[pa.RecordBatch]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batches.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    tables = {}
    for entity, parts in batches.items():
        table = pa.concat_tables([pa.Table.from_batches([b]) for b in parts], promote_options="default")
        tables[entity] = table.sort_by("step") if "step" in table.column_names else table
    return tables


def _column(table: pa.Table, name: str) -> list[Any]:
    return table.column(name).to_pylist()


def _at(table: pa.Table, name: str, step: int) -> np.ndarray:
    steps = _column(table, "step")
    return np.array(_column(table, name)[steps.index(step)], dtype=np.float32)


@pytest.fixture(scope="module")
def circle(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, pa.Table]]:
    out = viz.to_rerun(CIRCLE, tmp_path_factory.mktemp("circle") / "episode.rrd")
    return _record(CIRCLE), _read_rrd(out)


@pytest.fixture(scope="module")
def height(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, pa.Table]]:
    out = viz.to_rerun(str(HEIGHT), tmp_path_factory.mktemp("height") / "episode.rrd")
    return _record(HEIGHT), _read_rrd(out)


def _entities(humans: int, obstacles: bool, lidar: bool) -> set[str]:
    robot = {"/world/robot", *(f"/world/robot/{p}" for p in ("velocity", "heading", "trail", "goal"))}
    people = {f"/world/humans/{i}{p}" for i in range(humans) for p in ("", "/velocity", "/trail", "/goal")}
    extra = {"/world/obstacles"} if obstacles else set()
    extra |= {"/world/robot/lidar"} if lidar else set()
    return robot | people | extra | {"/episode/event", "/episode/reward", "/episode/info", "/__properties"}


def test_circle_record_has_its_entities_and_a_time_point_per_frame(circle):
    rec, rrd = circle
    frames = rec["frames"]
    assert set(rrd) == _entities(len(rec["human_radii"]), obstacles=False, lidar=False)
    for entity in ["/world/robot", "/world/robot/trail", "/world/humans/2", "/world/humans/0/velocity"]:
        assert _column(rrd[entity], "step") == list(range(len(frames))), entity
        nanos = [t.value if hasattr(t, "value") else round(t.total_seconds() * 1e9) for t in _column(rrd[entity], "t")]
        assert nanos == [round(f["t"] * 1e9) for f in frames], entity
    # A step's event and reward are at the frame it led to.
    assert _column(rrd["/episode/event"], "step") == list(range(1, len(frames)))
    assert "log_time" not in rrd["/world/robot"].column_names


def test_circle_positions_radii_and_velocities_are_the_records(circle):
    rec, rrd = circle
    frames = rec["frames"]
    for k in [0, len(frames) // 2, len(frames) - 1]:
        f = frames[k]
        assert np.array_equal(_at(rrd["/world/robot"], "Points2D:positions", k), np.float32([f["robot"][:2]]))
        assert np.array_equal(_at(rrd["/world/robot/velocity"], "Arrows2D:vectors", k), np.float32([f["robot"][2:]]))
        assert np.array_equal(_at(rrd["/world/robot"], "Points2D:radii", k), np.float32([rec["robot_radius"]]))
        for i, (h, r) in enumerate(zip(f["humans"], rec["human_radii"], strict=True)):
            disc = rrd[f"/world/humans/{i}"]
            assert np.array_equal(_at(disc, "Points2D:positions", k), np.float32([h[:2]]))
            assert np.array_equal(_at(disc, "Points2D:radii", k), np.float32([r]))
            assert np.array_equal(_at(rrd[f"/world/humans/{i}/velocity"], "Arrows2D:origins", k), np.float32([h[:2]]))
            assert np.array_equal(_at(rrd[f"/world/humans/{i}/velocity"], "Arrows2D:vectors", k), np.float32([h[2:]]))
        trail = _at(rrd["/world/humans/1/trail"], "LineStrips2D:strips", k)
        assert np.array_equal(trail, np.float32([[g["humans"][1][:2] for g in frames[: k + 1]]]))
        trail = _at(rrd["/world/robot/trail"], "LineStrips2D:strips", k)
        assert np.array_equal(trail, np.float32([[g["robot"][:2] for g in frames[: k + 1]]]))
    assert _column(rrd["/world/humans/0"], "Points2D:labels")[0] == ["human 0"]
    assert _column(rrd["/world/robot"], "Points2D:labels")[0] == ["robot"]
    goal = rrd["/world/robot/goal"]
    assert np.array_equal(np.float32(_column(goal, "Points2D:positions")[0]), np.float32([rec["robot_goal"]]))
    human_goal = np.float32(_column(rrd["/world/humans/2/goal"], "Points2D:positions")[0])
    assert np.array_equal(human_goal, np.float32([rec["human_goals"][2]]))


def test_circle_events_and_rewards_are_the_steps(circle):
    rec, rrd = circle
    texts = [t[0] for t in _column(rrd["/episode/event"], "TextLog:text")]
    kinds = [s["event"]["kind"] for s in rec["steps"]]
    assert "Danger" in kinds and kinds[-1] == "ReachGoal"
    for text, step in zip(texts, rec["steps"], strict=True):
        event = step["event"]
        assert text == (f"Danger (dmin {event['dmin']:.3f} m)" if event["kind"] == "Danger" else event["kind"])
    rewards = [r[0] for r in _column(rrd["/episode/reward"], "Scalars:scalars")]
    assert rewards == [s["reward"] for s in rec["steps"]]
    assert rewards[-1] == 1.0


def test_height_record_has_obstacles_lidar_and_detection(height):
    rec, rrd = height
    assert set(rrd) == _entities(len(rec["human_radii"]), obstacles=True, lidar=True)
    strips = [np.float32(s) for s in _column(rrd["/world/obstacles"], "LineStrips2D:strips")[0]]
    assert len(strips) == len(rec["obstacles"]) and all(len(o) == 4 for o in rec["obstacles"])
    for strip, vertices in zip(strips, rec["obstacles"], strict=True):
        assert np.array_equal(strip, np.float32([*vertices, vertices[0]]))  # polygons are closed
    # A frame where the robot detects some humans and not others.
    k = next(k for k, f in enumerate(rec["frames"]) if any(f["detected"]) and not all(f["detected"]))
    f = rec["frames"][k]
    n = len(f["lidar"])
    angles = [f["robot_theta"] + j * 2 * math.pi / n for j in range(n)]
    hits = [
        [f["robot"][0] + d * math.cos(a), f["robot"][1] + d * math.sin(a)]
        for d, a in zip(f["lidar"], angles, strict=True)
    ]
    assert np.allclose(_at(rrd["/world/robot/lidar"], "Points2D:positions", k), np.float32(hits), atol=1e-5)
    heading = [rec["robot_radius"] * math.cos(f["robot_theta"]), rec["robot_radius"] * math.sin(f["robot_theta"])]
    assert np.allclose(_at(rrd["/world/robot/heading"], "Arrows2D:vectors", k), np.float32([heading]), atol=1e-7)
    # Radii differ here (robot 0.2 m, humans 0.25 m), unlike CrowdNav's world.
    assert np.array_equal(_at(rrd["/world/robot"], "Points2D:radii", k), np.float32([rec["robot_radius"]]))
    for i, seen in enumerate(f["detected"]):
        assert np.array_equal(_at(rrd[f"/world/humans/{i}"], "Points2D:radii", k), np.float32([rec["human_radii"][i]]))
        color = _column(rrd[f"/world/humans/{i}"], "Points2D:colors")[k][0]
        grey = int.from_bytes(bytes([*viz.UNDETECTED_COLOR, 255]), "big")
        assert (color == grey) == (not seen), (i, seen)


def test_dict_and_version_1_give_the_same_frames_as_the_file(tmp_path, circle):
    _, from_file = circle
    rec = _record(CIRCLE)
    rec["version"] = 1
    rrd = _read_rrd(viz.to_rerun(rec, tmp_path / "dict.rrd"))
    for entity in ["/world/robot", "/world/humans/1", "/world/robot/trail"]:
        for name in from_file[entity].column_names:
            if name != "rerun.controls.RowId":
                assert _column(rrd[entity], name) == _column(from_file[entity], name), (entity, name)


def test_a_segment_obstacle_is_not_closed(tmp_path):
    rec = _record(CIRCLE)
    rec["obstacles"] = [[[0.0, 1.0], [2.0, 1.5]], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]]
    strips = _column(_read_rrd(viz.to_rerun(rec, tmp_path / "e.rrd"))["/world/obstacles"], "LineStrips2D:strips")[0]
    assert strips == [[[0.0, 1.0], [2.0, 1.5]], [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]]]


def test_a_newer_record_version_is_refused_naming_the_file_and_field(tmp_path):
    rec = _record(CIRCLE)
    rec["version"] = 99
    path = tmp_path / "future.json"
    path.write_text(json.dumps(rec))
    out = tmp_path / "episode.rrd"
    with pytest.raises(ValueError, match=r"future\.json: version: record format 99, and this herd reads up to 1"):
        viz.to_rerun(path, out)
    assert not out.exists() and list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda r: r.pop("frames"), r"the record dict: frames: missing .*herd simulate --record DIR"),
        (lambda r: r.pop("human_radii"), r"human_radii: missing"),
        (lambda r: r["frames"][3].pop("robot"), r"frames\[3\]\.robot: missing"),
        (lambda r: r["frames"].pop(), r"frames: 39 frames for 39 steps \(expected one more frame than steps\)"),
        (lambda r: r["frames"][2]["humans"].pop(), r"frames\[2\]\.humans: expected numbers of shape 3×4"),
        (lambda r: r["steps"][0].pop("event"), r"steps\[0\]\.event: missing"),
        (lambda r: r.update(version="2"), r"version: expected a whole number ≥ 1"),
        (lambda r: r.update(robot_goal=[0.0, "far"]), r"robot_goal: expected numbers of shape 2"),
    ],
)
def test_a_malformed_record_names_the_field(tmp_path, change, message):
    rec = _record(CIRCLE)
    change(rec)
    with pytest.raises(ValueError, match=message):
        viz.to_rerun(rec, tmp_path / "episode.rrd")
    assert list(tmp_path.iterdir()) == []


def test_a_file_that_is_not_json_names_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"frames": [')
    with pytest.raises(ValueError, match=r"broken\.json: \(file\): not JSON"):
        viz.to_rerun(path, tmp_path / "episode.rrd")


def test_a_missing_output_folder_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist; create it first"):
        viz.to_rerun(CIRCLE, tmp_path / "no" / "episode.rrd")


def test_without_rerun_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'herd\[rerun\]'"):
        viz.to_rerun(CIRCLE, tmp_path / "episode.rrd")
    assert list(tmp_path.iterdir()) == []


def test_import_herd_does_not_import_rerun():
    code = "import sys, herd; print(hasattr(herd, 'viz'), 'rerun' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "False"]
    assert herd.viz is viz
