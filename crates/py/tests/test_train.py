"""Training from Python: the CLI's run folders, progress, Ctrl-C and resume."""

from __future__ import annotations

import pytest

import herd

# A run of seconds: 1-human curriculum-free world, a few episodes, every feature on.
TINY = {
    "env": {"humans": 2},
    "train": {
        "episodes": 12,
        "init_episodes": 6,
        "il_epochs": 2,
        "batches_per_episode": 4,
        "val_every": 6,
        "val_episodes": 3,
        "test_episodes": 5,
        "checkpoint_every": 100,
        "memory_init": "demo",
        "her": True,
    },
}


def test_train_returns_the_test_metrics_that_herd_test_gives(tmp_path):
    events = []
    metrics = herd.train(TINY, out=tmp_path / "run", on_progress=events.append)
    assert metrics["episodes"] == 5
    assert herd.test(tmp_path / "run", episodes=5) == metrics
    kinds = {e["event"] for e in events}
    assert {"init", "imitation", "episode", "validation", "testing"} <= kinds
    validations = [e for e in events if e["event"] == "validation"]
    assert validations
    for v in validations:
        assert isinstance(v["metrics"], dict) and v["metrics"]["episodes"] == 3
        assert 0 <= v["metrics"]["success_rate"] <= 1
    assert (tmp_path / "run" / "model.safetensors").exists()


def test_an_interrupt_checkpoints_and_resume_gives_the_same_bytes(tmp_path):
    herd.train(TINY, out=tmp_path / "whole")

    def interrupt_at_episode_5(p):
        if p["event"] == "episode" and p["episode"] == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        herd.train(TINY, out=tmp_path / "cut", on_progress=interrupt_at_episode_5)
    assert (tmp_path / "cut" / "checkpoint" / "latest.json").exists()
    assert not (tmp_path / "cut" / "model.safetensors").exists()
    herd.train(TINY, out=tmp_path / "cut", resume=True)
    for name in ("model.safetensors", "train.csv", "val.csv"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_bad_configs_raise_with_the_field_named(tmp_path):
    with pytest.raises(ValueError, match="episodez"):
        herd.train({"train": {"episodez": 3}}, out=tmp_path / "a")
    with pytest.raises(ValueError, match="nope.toml"):
        herd.train(tmp_path / "nope.toml", out=tmp_path / "b")
    with pytest.raises(TypeError, match="callable"):
        herd.train(TINY, out=tmp_path / "c", on_progress=3)
    with pytest.raises(ValueError, match="resume"):
        herd.train(TINY, out=tmp_path / "d", resume=True)


CTRL_C = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as an interactive Python has it
import herd
try:
    herd.train({cfg!r}, out=sys.argv[1])
    print("finished")
except KeyboardInterrupt:
    print("interrupted")
"""


def test_ctrl_c_stops_at_a_checkpoint_that_resume_continues_to_the_same_bytes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    cfg = {**TINY, "train": {**TINY["train"], "episodes": 400, "val_every": 1000}}
    out = tmp_path / "cut"
    child = subprocess.Popen([sys.executable, "-c", CTRL_C.format(cfg=cfg), out], stdout=subprocess.PIPE, text=True)
    log = out / "train.csv"
    deadline = time.time() + 120
    while not (log.exists() and len(log.read_text().splitlines()) > 3):
        assert time.time() < deadline and child.poll() is None, "the run never got going"
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    assert child.communicate(timeout=120)[0].strip() == "interrupted"
    assert (out / "checkpoint" / "latest.json").exists() and not (out / "model.safetensors").exists()
    herd.train(cfg, out=out, resume=True)
    herd.train(cfg, out=tmp_path / "whole")
    for name in ("model.safetensors", "train.csv"):
        assert (out / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name
