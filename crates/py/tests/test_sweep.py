"""Sweeps on Ray Tune, with a local Ray (``ray.init(num_cpus=2)``): tables, killed workers,
restored experiments, racing trainers, and a two-node cluster losing a node."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest
import ray
import ray.cloudpickle
from conftest import ROOT

from herd import _herd
from herd import sweep as sw

# The trainables below are pickled by value: Ray's workers cannot import this test module.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

RECIPES = ["rl", "rl-il-demo"]
QUICK = {"train": {"init_episodes": 8, "batches_per_episode": 4, "il_epochs": 1, "val_episodes": 3, "test_episodes": 6}}
QUICK_SETS = ["train.init_episodes=8", "train.batches_per_episode=4", "train.il_epochs=1", "train.val_episodes=3", "train.test_episodes=6"]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_a_2x2_grid_tables_as_herd_reproduce_does(local_ray, tmp_path):
    md = sw.sweep("table1", seeds=2, storage=tmp_path, name="grid", recipes=RECIPES, episodes=3, overrides=QUICK)
    runs = tmp_path / "grid" / "runs"
    assert md == (runs / "table1.md").read_text()
    assert {r["recipe"] for r in json.loads((runs / "table1.json").read_text())} == set(RECIPES)
    assert (runs / "figures" / "curves-with-demo.png").exists()
    # herd reproduce over a copy of the same runs: all skipped (same configs), the same table.
    herd_bin = ROOT / "target" / "release" / "herd"
    assert herd_bin.exists(), "build the CLI first: cargo build --release (scripts/test does)"
    copy = tmp_path / "copy"
    shutil.copytree(runs, copy, ignore=shutil.ignore_patterns("table1.*", "figures"))
    sets = [a for s in QUICK_SETS for a in ("--set", s)]
    cmd = [herd_bin, "reproduce", "--seeds", "2", "--episodes", "3", "--only", ",".join(RECIPES), "--out", copy, *sets]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("finished, skipped") == 4
    assert (copy / "table1.md").read_text() == (runs / "table1.md").read_text()
    # The JSON names each row's run folders: the same but for where they are.
    assert (copy / "table1.json").read_text().replace(str(copy), str(runs)) == (runs / "table1.json").read_text()


def _kill_once(config):
    """A trial whose worker is killed (SIGKILL) at its 6th episode, once."""
    marker = os.path.join(config["out"], f"killed-{config['recipe']}-{config['seed']}")

    def kill(p):
        if p["event"] == "episode" and p["episode"] == 5 and not os.path.exists(marker):
            open(marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)

    sw.train_trial(config, on_progress=kill)


def test_a_killed_worker_restarts_resumes_and_ends_byte_identical(local_ray, tmp_path):
    over = {"train": {**QUICK["train"], "checkpoint_every": 4, "val_every": 4}}
    sw.sweep("table1", seeds=1, storage=tmp_path, name="kill", recipes=["rl"], episodes=12, overrides=over, trainable=_kill_once)
    runs = tmp_path / "kill" / "runs"
    assert (runs / "killed-rl-0").exists(), "the worker was not killed"
    text = _herd.reproduce_config("table1", "rl", 0, 12, [f"train.{k}={v}" for k, v in over["train"].items()])
    _herd.train(None, [], str(tmp_path / "whole"), False, False, None, text)
    for f in ("model.safetensors", "train.csv", "val.csv", "config.toml"):
        assert (runs / "rl-seed0" / f).read_bytes() == (tmp_path / "whole" / f).read_bytes(), f


def _fail_seed1_once(config):
    marker = os.path.join(config["out"], "failed-once")
    if config["seed"] == 1 and not os.path.exists(marker):
        os.makedirs(config["out"], exist_ok=True)
        open(marker, "w").close()
        raise RuntimeError("the experiment is interrupted here")
    sw.train_trial(config)


def test_an_interrupted_experiment_is_restored_and_finishes(local_ray, tmp_path):
    kw = dict(storage=tmp_path, name="restore", recipes=["rl"], episodes=3, overrides=QUICK, trainable=_fail_seed1_once)
    with pytest.raises(RuntimeError, match="1 trial"):
        sw.sweep("table1", seeds=2, max_failures=0, **kw)
    runs = tmp_path / "restore" / "runs"
    assert (runs / "rl-seed0" / "test.json").exists() and not (runs / "rl-seed1" / "test.json").exists()
    md = sw.sweep("table1", seeds=2, resume=True, **kw)
    assert "| not use | RL |" in md and (runs / "rl-seed1" / "test.json").exists()
    assert json.loads((runs / "table1.json").read_text())[0]["seeds"] == 2


def test_a_search_samples_config_fields_into_their_own_run_folders(local_ray, tmp_path):
    from ray import tune

    space = {"train.rl_learning_rate": tune.loguniform(1e-4, 1e-2), "train.her": tune.choice([True, False])}
    over = {"train": {**QUICK["train"], "episodes": 20, "val_every": 5}}
    results = sw.search(ROOT / "configs" / "rl.toml", space, num_samples=3, storage=tmp_path, overrides=over, grace_period=1)
    assert len(results) == 3 and not results.errors
    for r in results:
        folder = tmp_path / "search" / "runs" / r.metrics["trial_id"]
        config = (folder / "config.toml").read_text()
        assert f"rl_learning_rate = {r.config['search']['train.rl_learning_rate']!r}" in config
        assert "val_success" in r.metrics
    assert 0.0 <= results.get_best_result().metrics["val_success"] <= 1.0


RACER = """
import sys, herd
try:
    herd.train({"train": {"episodes": 200, "init_episodes": 8, "il_epochs": 1, "test_episodes": 2}}, out=sys.argv[1])
    print("trained")
except ValueError as e:
    print("refused:", e)
"""


def test_two_processes_racing_for_one_run_folder_one_trains_one_is_refused(tmp_path):
    out = tmp_path / "race"
    first = subprocess.Popen([sys.executable, "-c", RACER, out], stdout=subprocess.PIPE, text=True)
    lock = out / "checkpoint" / "lock"
    deadline = time.time() + 60
    while not (lock.exists() and lock.read_text()):
        assert time.time() < deadline and first.poll() is None, "the first trainer never started"
        time.sleep(0.05)
    second = subprocess.run([sys.executable, "-c", RACER, out], capture_output=True, text=True)
    assert "refused:" in second.stdout and "being trained by another process" in second.stdout, second.stdout
    assert f"pid {first.pid}" in second.stdout
    assert first.communicate(timeout=300)[0].strip() == "trained"


def _note_node(config):
    """A trial that first writes down which node runs it."""
    os.makedirs(config["out"], exist_ok=True)
    node = ray.get_runtime_context().get_node_id()
    with open(os.path.join(config["out"], f"node-{config['seed']}-{time.time_ns()}"), "w") as f:
        f.write(node)
    sw.train_trial(config)


def test_a_two_node_cluster_finishes_a_sweep_after_losing_a_node(tmp_path):
    from ray.cluster_utils import Cluster

    ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    worker = cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    runs = tmp_path / "two-nodes" / "runs"
    on_worker: list[int] = []

    def remove_the_worker_while_it_trains():
        while not on_worker:
            for f in runs.glob("node-*") if runs.exists() else []:
                if f.read_text() == worker.node_id:
                    on_worker.append(int(f.name.split("-")[1]))
            time.sleep(0.05)
        lock = runs / f"rl-seed{on_worker[0]}" / "checkpoint" / "latest.json"
        while not lock.exists():  # past its first checkpoint, so that it resumes from one
            time.sleep(0.05)
        cluster.remove_node(worker)

    remover = threading.Thread(target=remove_the_worker_while_it_trains, daemon=True)
    remover.start()
    try:
        over = {"train": {**QUICK["train"], "checkpoint_every": 10}}
        md = sw.sweep(
            "table1", seeds=2, storage=tmp_path, name="two-nodes", recipes=["rl"], episodes=60,
            overrides=over, address=cluster.address, trainable=_note_node,
        )
        remover.join(timeout=5)
        assert on_worker and sum(n["Alive"] for n in ray.nodes()) == 1
        assert json.loads((runs / "table1.json").read_text())[0]["seeds"] == 2
        assert "| not use | RL |" in md
        # The worker's trial failed with its node (Tune wrote its error), ran again on the head
        # node from its run folder and ended with the bytes of a run that never stopped.
        seed = on_worker[0]
        failed = list((tmp_path / "two-nodes").glob(f"*,seed={seed}_*/error.txt"))
        assert len(failed) == 1
        assert len(list(runs.glob(f"node-{seed}-*"))) == 2
        sets = [f"train.{k}={v}" for k, v in over["train"].items()]
        text = _herd.reproduce_config("table1", "rl", seed, 60, sets)
        _herd.train(None, [], str(tmp_path / "whole"), False, False, None, text)
        got = (runs / f"rl-seed{seed}" / "model.safetensors").read_bytes()
        assert got == (tmp_path / "whole" / "model.safetensors").read_bytes()
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_the_val_csv_the_sweep_reads_is_the_rust_schemas(tmp_path: pathlib.Path) -> None:
    """The columns Python reads are the ones the learners write (``herd_runlog``)."""
    cols = _herd.log_columns()
    assert sorted(cols) == ["ppo", "value"]
    assert cols["ppo"]["val.csv"][0] == "update"
    for files in cols.values():
        assert set(sw.VAL_COLUMNS) <= set(files["val.csv"])
    committed = os.path.join(ROOT, "results/beyond/rl-her-future-gated-seed0")
    for name, columns in cols["value"].items():
        with open(os.path.join(committed, name)) as f:
            assert f.readline().rstrip("\n") == ",".join(columns)
    assert sw._read_val(os.path.join(committed, "val.csv"))[-1]["stage"] == "2"
    bad = str(tmp_path / "val.csv")
    with open(bad, "w") as f:
        f.write("episode,success\n0,1\n")
    with pytest.raises(ValueError, match=r"val\.csv"):
        sw._read_val(bad)


def test_the_ppo_table_s_trials_are_its_committed_runs_configs():
    # A sweep trial of `herd.sweep("ppo", …)` trains exactly what `herd reproduce --table ppo`
    # would: the configuration of the committed seed-0 runs (nothing trains here).
    for recipe in ["paper", "sarl-dsrnn"]:
        text = _herd.reproduce_config("ppo", recipe, 0)
        assert text == (ROOT / "results" / "ppo" / f"{recipe}-seed0" / "config.toml").read_text()
    with pytest.raises(ValueError, match="--episodes"):
        _herd.reproduce_config("ppo", "dsrnn", 0, 300)
