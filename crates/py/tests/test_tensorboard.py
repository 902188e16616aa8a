"""TensorBoard's view of a run folder (``events.out.tfevents.herd``, ``herd_runlog::tensorboard``),
read back with the ``tensorboard`` package as ``tensorboard --logdir runs/`` reads it: every
scalar's steps and values are the CSVs' (as float32), for a value run and a PPO run, and
after a SIGKILL and ``--resume`` each step is there once."""

from __future__ import annotations

import csv
import json
import math
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import herd

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

EVENTS = "events.out.tfevents.herd"

# A value run of seconds: two curriculum stages (1 human, then 2), IL, validations.
VALUE = {
    "env": {"humans": 2},
    "train": {
        "curriculum": [1],
        "episodes": 8,
        "init_episodes": 4,
        "il_epochs": 2,
        "batches_per_episode": 2,
        "val_every": 3,
        "val_episodes": 2,
        "test_episodes": 2,
        "checkpoint_every": 2,
        "memory_init": "demo",
    },
}

# An MLP PPO run of about a second: 6 updates of 4 worlds x 32 steps.
PPO = {
    "env": {"reward": {"shaping": True}},
    "train": {
        "algorithm": "ppo",
        "n_envs": 4,
        "n_steps": 32,
        "total_steps": 768,
        "epochs": 2,
        "minibatches": 2,
        "action_space": "paper",
        "val_every": 2,
        "val_episodes": 2,
        "test_episodes": 2,
        "checkpoint_every": 1,
        "net": {"kind": "mlp", "hidden": [16, 16]},
    },
}

OUTCOMES = {"success": "ReachGoal", "collision": "Collision", "timeout": "Timeout"}


def _rows(path: pathlib.Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _add(want: dict, tag: str, step: int, cell: str) -> None:
    if cell != "":  # an empty cell (no loss, no successful episode) is no scalar
        want.setdefault(tag, []).append((step, np.float32(float(cell))))


def _expected(run: pathlib.Path) -> dict[str, list[tuple[int, np.float32]]]:
    """Every scalar the CSVs of ``run`` stand for: ``prefix/column`` at the row's episode or
    update (``il.csv``: the row's index), in file order."""
    want: dict[str, list[tuple[int, np.float32]]] = {}
    ppo = (run / "updates.csv").exists()
    key = "update" if ppo else "episode"
    logs = (
        {"updates.csv": "ppo", "val.csv": "val", "timing.csv": "time"}
        if ppo
        else {
            "train.csv": "train",
            "val.csv": "val",
            "timing.csv": "time",
        }
    )
    for name, prefix in logs.items():
        for row in _rows(run / name):
            step = int(row[key])
            for col, cell in row.items():
                if col in (key, "stage_episode"):
                    continue
                if col == "outcome":
                    for tag, outcome in OUTCOMES.items():
                        _add(want, f"{prefix}/{tag}", step, str(float(cell == outcome)))
                else:
                    _add(want, f"{prefix}/{col}", step, cell)
    if not ppo:
        for k, row in enumerate(_rows(run / "il.csv")):
            _add(want, "il/stage", k, row["stage"])
            _add(want, "il/loss", k, row["loss"])
    return want


def _scalars(run: pathlib.Path) -> dict[str, list[tuple[int, np.float32]]]:
    """Every scalar TensorBoard reads from the folder ``run`` (as ``--logdir`` does)."""
    acc = event_accumulator.EventAccumulator(str(run), size_guidance={event_accumulator.SCALARS: 0})
    acc.Reload()
    return {tag: [(e.step, np.float32(e.value)) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def _same(a: np.float32, b: np.float32) -> bool:
    return bool(a == b or (math.isnan(a) and math.isnan(b)))


def _assert_events_are_the_csvs(run: pathlib.Path) -> dict[str, list[tuple[int, np.float32]]]:
    got, want = _scalars(run), _expected(run)
    assert sorted(got) == sorted(want)
    for tag, series in want.items():
        assert [s for s, _ in got[tag]] == [s for s, _ in series], tag
        bad = [(s, g, w) for (s, g), (_, w) in zip(got[tag], series, strict=True) if not _same(g, w)]
        assert not bad, (tag, bad[:5])
    return got


def test_a_value_runs_events_are_its_csvs(tmp_path):
    run = tmp_path / "value"
    herd.train(VALUE, out=run)
    got = _assert_events_are_the_csvs(run)
    # What the run logged: 16 episodes, validations at stage episodes 0, 3, 6 and each
    # stage's end (the first stage's end and the second's start both at episode 8).
    assert [s for s, _ in got["train/epsilon"]] == list(range(16))
    assert [s for s, _ in got["val/success_rate"]] == [0, 3, 6, 8, 8, 11, 14, 16]
    assert [s for s, _ in got["il/loss"]] == [0, 1, 2, 3]
    named = {
        "train/loss",
        "train/success",
        "train/collision",
        "train/timeout",
        "time/act_seconds",
        "val/danger_per_episode",
    }
    assert named <= set(got)


def test_a_ppo_runs_events_are_its_csvs(tmp_path):
    run = tmp_path / "ppo"
    herd.train(PPO, out=run)
    got = _assert_events_are_the_csvs(run)
    assert [s for s, _ in got["ppo/value_loss"]] == list(range(6))
    assert [s for s, _ in got["val/success_rate"]] == [0, 2, 4, 6]
    for tag in ("ppo/policy_loss", "ppo/entropy", "ppo/approx_kl", "ppo/clip_fraction", "time/seconds"):
        assert len(got[tag]) == 6, tag


TRAIN = """
import sys
import herd
herd.train({cfg!r}, out=sys.argv[1])
"""


def _checkpoint(out: pathlib.Path) -> int | None:
    """The episodes (value) or updates (PPO) done at the run's checkpoint, if it has one."""
    try:
        state = json.loads((out / "checkpoint" / "latest.json").read_text())["state"]
    except (OSError, ValueError, KeyError):
        return None
    return int(state.get("global_episode", state.get("update", 0)))


def _last_step(out: pathlib.Path, tag: str) -> int:
    got = _scalars(out).get(tag, [])
    return got[-1][0] if got else -1


def _killed(cfg: dict, out: pathlib.Path, tag: str) -> None:
    """Trains ``cfg`` into ``out`` in a child process and kills it (SIGKILL) once its event
    file has ``tag`` at a step after a checkpoint: events the resume must drop. Tries again in
    a fresh folder where a checkpoint came between that look and the kill."""
    for _ in range(3):
        shutil.rmtree(out, ignore_errors=True)
        child = subprocess.Popen([sys.executable, "-c", TRAIN.format(cfg=cfg), out])
        deadline = time.time() + 120
        while True:
            at = _checkpoint(out)
            if at is not None and at > 0 and _last_step(out, tag) >= at + 1:
                break
            assert time.time() < deadline and child.poll() is None, "the run never got going"
            time.sleep(0.01)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
        assert not (out / "test.json").exists(), "killed too late to test a resume"
        if _last_step(out, tag) >= _checkpoint(out):
            return
    pytest.fail("every kill came just after a checkpoint")


@pytest.mark.parametrize(
    ("cfg", "log", "key"),
    [
        ({**VALUE, "train": {**VALUE["train"], "episodes": 200, "checkpoint_every": 7}}, "train.csv", "train/epsilon"),
        (
            {**PPO, "train": {**PPO["train"], "total_steps": 128 * 100, "checkpoint_every": 3}},
            "updates.csv",
            "ppo/value_loss",
        ),
    ],
    ids=["value", "ppo"],
)
def test_after_a_sigkill_and_resume_the_events_hold_each_step_once(tmp_path, cfg, log, key):
    cut, whole = tmp_path / "cut", tmp_path / "whole"
    _killed(cfg, cut, key)
    herd.train(cfg, out=cut, resume=True)
    got = _assert_events_are_the_csvs(cut)
    herd.train(cfg, out=whole)
    assert (cut / log).read_bytes() == (whole / log).read_bytes()
    # Each step once, and the scalars of the run that never stopped (but the wall clock's).
    steps = [s for s, _ in got[key]]
    assert steps == sorted(set(steps)) and len(steps) == len(_rows(cut / log))
    ref = _scalars(whole)
    assert sorted(got) == sorted(ref)
    for tag in got:
        if not tag.startswith("time/"):
            assert all(_same(a, b) and s == t for (s, a), (t, b) in zip(got[tag], ref[tag], strict=True)), tag
