"""Trained policies from Python: the same episodes and metrics as ``herd test``."""

from __future__ import annotations

import json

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
