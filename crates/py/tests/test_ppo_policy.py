"""PPO runs from Python: ``herd.train`` with ``train.algorithm = "ppo"`` (its progress
events), and ``herd.Policy`` of a PPO run folder acting in herd's envs exactly as ``herd test``
acts: a categorical MLP's action indices, DS-RNN's continuous commands with its recurrent
state started afresh at every episode."""

from __future__ import annotations

import math
import pathlib
import pickle

import gymnasium as gym
import numpy as np
import pytest

import herd
from conftest import ROOT

# An MLP PPO run of about a second in the paper's world: 2 updates of 4 worlds x 64 steps.
TINY_PPO = {
    "env": {"reward": {"shaping": True}},
    "train": {
        "algorithm": "ppo",
        "n_envs": 4,
        "n_steps": 64,
        "total_steps": 512,
        "epochs": 2,
        "minibatches": 2,
        "action_space": "paper",
        "val_every": 1,
        "val_episodes": 3,
        "test_episodes": 6,
        "net": {"kind": "mlp", "hidden": [16, 16]},
    },
}

# DS-RNN's run (its world, Gaussian head, recurrent network) made small: 2 updates.
TINY_DSRNN = {
    "train.total_steps": 720,
    "train.val_every": 1,
    "train.val_episodes": 2,
    "train.test_episodes": 4,
    "train.net.edge_hidden": 16,
    "train.net.head_hidden": 16,
    "train.net.node_hidden": 8,
}


def _without_wall_times(d):
    return {k: v for k, v in d.items() if "wall" not in k}


def _python_test(policy, episodes):
    """The test cases played in Python, one ``env.step(policy.act(env))`` at a time."""
    env = gym.make("herd/CrowdNav-v0", **policy.env_options())
    summaries = []
    for k in range(episodes):
        env.reset(options={"phase": "test", "case": k})
        while True:
            _, _, term, trunc, info = env.step(policy.act(env))
            if term or trunc:
                summaries.append(info["herd"])
                break
    return herd.metrics(summaries)


@pytest.fixture(scope="module")
def mlp_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo") / "mlp"
    events = []
    metrics = herd.train(TINY_PPO, out=out, on_progress=events.append)
    return out, metrics, events


def test_ppo_train_reports_updates_and_validations(mlp_run):
    out, metrics, events = mlp_run
    assert metrics["episodes"] == 6
    updates = [e for e in events if e["event"] == "update"]
    assert [e["update"] for e in updates] == [1, 2]
    assert all(e["updates"] == 2 for e in updates)
    assert [e["steps"] for e in updates] == [256, 512]
    for e in updates:
        assert isinstance(e["episodes"], int)
        assert math.isnan(e["success_rate"]) or 0 <= e["success_rate"] <= 1
    vals = [e for e in events if e["event"] == "validation"]
    assert [v["update"] for v in vals] == [0, 1, 2]
    assert all(v["metrics"]["episodes"] == 3 for v in vals)
    assert events[-1]["event"] == "testing"
    assert herd.test(out, episodes=6) == metrics
    assert (out / "updates.csv").exists()


def test_a_ppo_policy_acts_in_python_as_herd_test_does(mlp_run):
    out, metrics, _ = mlp_run
    policy = herd.Policy.load(out)
    assert (policy.algorithm, policy.kind, policy.action_space, policy.lookahead) == ("ppo", "mlp", "paper", None)
    assert sum(w.size for w in policy.weights().values()) == policy.num_params
    assert _python_test(policy, 6) == _without_wall_times(metrics)
    # A vector env decides in one call what single envs decide; a pickled copy the same.
    copy = pickle.loads(pickle.dumps(policy))
    opts = policy.env_options()
    envs = herd.CrowdNavVectorEnv(num_envs=3, **opts)
    envs.reset(options={"phase": "test", "case": 10})
    singles = [gym.make("herd/CrowdNav-v0", **opts) for _ in range(3)]
    for i, e in enumerate(singles):
        e.reset(options={"phase": "test", "case": 10 + i})
    for _ in range(5):
        batch = policy.act(envs)
        one = [copy.act(e) for e in singles]
        assert batch.tolist() == one
        envs.step(batch)
        for e, a in zip(singles, one, strict=True):
            e.step(a)


def test_a_recurrent_ppo_policy_restarts_its_state_at_every_episode(tmp_path):
    out = tmp_path / "dsrnn"
    metrics = herd.train(ROOT / "configs" / "ppo" / "dsrnn.toml", out=out, overrides=TINY_DSRNN)
    policy = herd.Policy.load(out)
    assert (policy.kind, policy.action_space) == ("dsrnn", None)
    assert policy.env_options()["continuous"] is True
    env = gym.make("herd/CrowdNav-v0", **policy.env_options())
    env.reset(options={"phase": "test", "case": 0})
    command = policy.act(env)
    assert command.shape == (2,) and command.dtype == np.float32
    # Four episodes one after another: each must start from a zero state, as in herd test.
    assert _python_test(policy, 4) == _without_wall_times(metrics)


def test_ppo_policy_errors_name_the_fix(mlp_run, tmp_path):
    out, _, _ = mlp_run
    policy = herd.Policy.load(out)
    with pytest.raises(ValueError, match='action_space="paper"'):
        policy.act(herd.CrowdNavEnv(action_space="crowdnav"))
    with pytest.raises(ValueError, match="5 human slots"):
        policy.act(herd.CrowdNavEnv(humans=8))
    with pytest.raises(ValueError, match="PPO policy"):
        policy.act({"robot": np.zeros(9), "humans": np.zeros((5, 5))})
    broken = pathlib.Path(tmp_path)
    (broken / "config.toml").write_text((out / "config.toml").read_text())
    (broken / "model.safetensors").write_bytes((out / "model.safetensors").read_bytes()[:100])
    with pytest.raises(ValueError, match=r"model\.safetensors"):
        herd.Policy.load(broken)
