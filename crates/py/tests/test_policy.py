"""Trained policies from Python: the same episodes and metrics as ``herd test``."""

from __future__ import annotations

import json
import pathlib
import pickle
import re
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import RESULTS

import herd

RUN = RESULTS / "table1" / "rl-her-cl-seed0"
KINDS = {
    "sarl": RESULTS / "crowdnav" / "sarl-seed0",
    "cadrl": RESULTS / "crowdnav" / "cadrl-seed0",
    "lstm_rl": RESULTS / "crowdnav" / "lstm-rl-seed0",
    "om_sarl": RESULTS / "crowdnav" / "om-sarl-seed0",
    "sarl_unicycle": RESULTS / "crowdnav" / "sarl-unicycle-seed0",
}


def _without_wall_times(d):
    return {k: v for k, v in d.items() if "wall" not in k}


def test_rl_her_cl_driven_from_python_gives_herd_tests_metrics():
    policy = herd.Policy.load(RUN)
    env = gym.make("herd/CrowdNav-v0", **policy.env_options())
    episodes = []
    for k in range(500):
        env.reset(options={"phase": "test", "case": k})
        while True:
            _, _, term, trunc, info = env.step(policy.act(env))
            if term or trunc:
                episodes.append(info["herd"])
                break
    got = herd.metrics(episodes)
    cli = json.loads((RUN / "test.json").read_text())  # what `herd train`/`herd test --json` wrote
    assert got == _without_wall_times(cli)
    assert herd.test(RUN) == got


def test_a_vector_env_decides_in_one_call_what_single_envs_decide():
    for kind, run in KINDS.items():
        policy = herd.Policy.load(run)
        assert policy.kind == kind.removesuffix("_unicycle")
        opts = policy.env_options()
        envs = herd.CrowdNavVectorEnv(num_envs=4, **opts)
        envs.reset(options={"phase": "test", "case": 20})
        singles = [gym.make("herd/CrowdNav-v0", **opts) for _ in range(4)]
        for i, e in enumerate(singles):
            e.reset(options={"phase": "test", "case": 20 + i})
        for _ in range(6):
            batch = policy.act(envs, annotate=True)
            assert policy.action_values.shape == (4, envs.single_action_space.n)
            assert policy.attention.shape == (4, 5)
            one = [policy.act(e) for e in singles]
            assert batch.tolist() == one, kind
            envs.step(batch)
            for e, a in zip(singles, one):
                e.step(a)


def test_annotations_weights_and_dict_observations():
    policy = herd.Policy.load(RUN)
    env = gym.make("herd/CrowdNav-v0", obs="dict", **policy.env_options())
    obs, _ = env.reset(options={"phase": "test", "case": 7})
    a = policy.act(env, annotate=True)
    assert a == int(np.argmax(policy.action_values))
    assert policy.attention.shape == (5,) and abs(policy.attention.sum() - 1) < 1e-5
    assert policy.act(obs) == a
    weights = policy.weights()
    assert sum(w.size for w in weights.values()) == policy.num_params
    assert all(w.dtype == np.float32 for w in weights.values())


def test_policy_errors_name_the_fix(tmp_path):
    with pytest.raises(ValueError, match="config.toml"):
        herd.Policy.load(tmp_path)
    policy = herd.Policy.load(RUN)
    with pytest.raises(ValueError, match='action_space="paper"'):
        policy.act(herd.CrowdNavEnv(action_space="crowdnav"))
    with pytest.raises(TypeError, match="dict observation"):
        policy.act(np.zeros(65, dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        policy.act({"robot": np.full(9, np.nan), "humans": np.zeros((5, 5))})
    with pytest.raises(ValueError, match="9 values"):
        policy.act({"robot": np.zeros(4), "humans": np.zeros((5, 5))})
    with pytest.raises(ValueError, match="query_env"):
        herd.Policy.load(KINDS["cadrl"]).act({"robot": np.zeros(9), "humans": np.zeros((1, 5))})
    with pytest.raises(TypeError, match="herd env"):
        herd.OrcaPolicy().act("env")
    with pytest.raises(ValueError, match="continuous=True"):
        herd.OrcaPolicy().act(herd.CrowdNavEnv())
    with pytest.raises(ValueError, match="episodes"):
        herd.test(RUN, episodes=-1)
    with pytest.raises(ValueError, match="cases"):
        herd.test(RUN, episodes=10, first_case=995)


def _decisions(policy, opts, steps=8):
    envs = herd.CrowdNavVectorEnv(num_envs=4, **opts)
    envs.reset(options={"phase": "test", "case": 40})
    out = []
    for _ in range(steps):
        a = policy.act(envs, annotate=True)
        out.append((a.tolist(), policy.action_values.tolist()))
        envs.step(a)
    return out


def test_a_policy_pickles_by_its_run_and_weights_and_acts_the_same(tmp_path):
    for kind, run in KINDS.items():
        # Loaded from a copy that is gone by the time it is unpickled: the weights travel.
        copy = tmp_path / kind
        copy.mkdir()
        for name in ("config.toml", "model.safetensors"):
            shutil.copy(run / name, copy / name)
        policy = herd.Policy.load(copy)
        data = pickle.dumps(policy)
        shutil.rmtree(copy)
        back = pickle.loads(data)
        assert (back.kind, back.run_dir, back.config_toml) == (policy.kind, policy.run_dir, policy.config_toml)
        assert _decisions(back, policy.env_options()) == _decisions(policy, policy.env_options()), kind


UNPICKLE = """
import pickle, sys
import herd
policy = pickle.load(open(sys.argv[1], "rb"))
envs = herd.CrowdNavVectorEnv(num_envs=4, **policy.env_options())
envs.reset(options={"phase": "test", "case": 40})
print(policy.act(envs).tolist())
"""


def test_a_pickled_policy_acts_the_same_in_another_process(tmp_path):
    policy = herd.Policy.load(RUN)
    (tmp_path / "p.pkl").write_bytes(pickle.dumps(policy))
    out = subprocess.run([sys.executable, "-c", UNPICKLE, tmp_path / "p.pkl"], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == _decisions(policy, policy.env_options(), steps=1)[0][0]


def test_policy_load_resolves_paths_as_python_does_and_names_the_one_it_tried(tmp_path, monkeypatch):
    home = tmp_path / "home"
    (home / "run").mkdir(parents=True)
    for name in ("config.toml", "model.safetensors"):
        shutil.copy(RUN / name, home / "run" / name)
    monkeypatch.setenv("HOME", str(home))
    assert herd.Policy.load("~/run").run_dir == str(home / "run")
    monkeypatch.chdir(tmp_path)
    policy = herd.Policy.load(pathlib.Path("home") / "run")
    assert policy.run_dir == str(home / "run")
    monkeypatch.chdir(home)  # the run folder is remembered absolute: pickles still find it
    assert pickle.loads(pickle.dumps(policy)).run_dir == str(home / "run")
    with pytest.raises(ValueError, match=re.escape(str(home / "nowhere"))):
        herd.Policy.load("nowhere")
    with pytest.raises(ValueError, match=re.escape(str(home / "elsewhere"))):
        herd.Policy.load("~/elsewhere")
