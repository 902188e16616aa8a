"""The native vector env: agreement with single envs, autoreset modes, batched policies."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import herd


def test_make_vec_takes_the_native_vector_env_and_declares_its_autoreset_mode():
    envs = gym.make_vec("herd/CrowdNav-v0", num_envs=4)
    assert isinstance(envs, herd.CrowdNavVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    same = gym.make_vec("herd/CrowdNav-v0", num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert envs.observation_space.shape == (4, 65) and envs.action_space.shape == (4,)


@pytest.mark.parametrize("options", [{}, {"obs": "dict", "continuous": True}, {"kinematics": "unicycle"}])
def test_the_vector_env_agrees_step_for_step_with_single_envs(options):
    n, steps = 3, 250
    envs = herd.CrowdNavVectorEnv(num_envs=n, **options)
    singles = [herd.CrowdNavEnv(**options) for _ in range(n)]
    obs, _ = envs.reset(seed=10)
    single_obs = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    for i, o in enumerate(single_obs):
        if isinstance(o, dict):
            for k in o:
                np.testing.assert_array_equal(obs[k][i], o[k])
        else:
            np.testing.assert_array_equal(obs[i], o)
    envs.action_space.seed(5)
    pending_reset = [False] * n
    ends = 0
    for _ in range(steps):
        actions = envs.action_space.sample()
        obs, rewards, terms, truncs, info = envs.step(actions)
        for i, e in enumerate(singles):
            if pending_reset[i]:
                o, r, te, tr = e.reset()[0], 0.0, False, False
                pending_reset[i] = False
            else:
                o, r, te, tr, inf = e.step(actions[i])
                assert info["event"][i] == inf["event"] and info["min_dist"][i] == inf["min_dist"]
                pending_reset[i] = te or tr
                ends += te or tr
            got = {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]
            if isinstance(o, dict):
                for k in o:
                    np.testing.assert_array_equal(got[k], o[k])
            else:
                np.testing.assert_array_equal(got, o)
            assert (rewards[i], terms[i], truncs[i]) == (r, te, tr)
    assert ends >= n, "every world should have ended at least one episode"


def _run_until_an_end(envs, action=0):
    for t in range(1, 200):
        obs, rew, term, trunc, info = envs.step(np.full(envs.num_envs, action))
        if (term | trunc).any():
            return t, obs, rew, term, trunc, info
    raise AssertionError("no episode ended")


def test_next_step_resets_on_the_step_after_the_end():
    envs = herd.CrowdNavVectorEnv(num_envs=2)
    envs.reset(options={"phase": "test", "case": 0})
    _, last, _, term, trunc, info = _run_until_an_end(envs)
    assert info["_herd"].tolist() == (term | trunc).tolist()
    assert info["herd"]["outcome"][0] == "Timeout" and info["herd"]["steps"][0] == 97
    obs, rew, term2, trunc2, info2 = envs.step(np.zeros(2, dtype=np.int64))
    assert rew.tolist() == [0.0, 0.0] and not term2.any() and not trunc2.any()
    assert info2["event"].tolist() == ["Reset", "Reset"]
    first = herd.CrowdNavEnv()
    first.reset(seed=0)
    assert not np.array_equal(obs, last)


def test_same_step_resets_at_once_and_keeps_the_final_observation():
    envs = herd.CrowdNavVectorEnv(num_envs=2, autoreset_mode="same_step")
    envs.reset(options={"phase": "test", "case": 0})
    single = herd.CrowdNavEnv()
    single.reset(options={"phase": "test", "case": 0})
    for _ in range(96):
        last_single = single.step(0)[0]
    t, obs, _, term, trunc, info = _run_until_an_end(envs)
    assert t == 97 and trunc.all() and info["_final_obs"].all()
    final = single.step(0)[0]
    np.testing.assert_array_equal(info["final_obs"][0], final)
    assert not np.array_equal(obs[0], final) and not np.array_equal(obs[0], last_single)
    # The new episode is under way: the next step is its second observation, not a reset.
    _, _, _, _, info = envs.step(np.zeros(2, dtype=np.int64))
    assert "Reset" not in info["event"].tolist()


def test_disabled_needs_a_masked_reset():
    envs = herd.CrowdNavVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    envs.reset(options={"phase": "test", "case": 0})
    _run_until_an_end(envs)
    with pytest.raises(ValueError, match="reset"):
        envs.step(np.zeros(2, dtype=np.int64))
    obs, info = envs.reset(options={"reset_mask": np.array([True, False]), "phase": "val", "case": 7})
    assert info["phase"].tolist() == ["val", "test"] and info["case"].tolist() == [7, 1]
    with pytest.raises(ValueError, match="reset"):
        envs.step(np.zeros(2, dtype=np.int64))
    envs.reset(options={"reset_mask": np.array([False, True])})
    envs.step(np.zeros(2, dtype=np.int64))


def test_bad_vector_inputs_raise():
    with pytest.raises(ValueError, match="num_envs"):
        herd.CrowdNavVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        herd.CrowdNavVectorEnv(num_envs=2, autoreset_mode="sometimes")
    envs = herd.CrowdNavVectorEnv(num_envs=2)
    envs.reset(seed=1)
    with pytest.raises(TypeError, match="integer"):
        envs.step(np.zeros(2))
    with pytest.raises(ValueError, match="2 expected"):
        envs.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="seeds"):
        envs.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": [1, 0]})


def _check_masks(info: dict, n: int) -> None:
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        assert mask is not None, f"info[{key!r}] has no mask info['_{key}']"
        assert mask.dtype == np.bool_ and mask.shape == (n,), key
        if isinstance(value, dict):
            _check_masks(value, n)


def test_every_info_key_has_gymnasiums_mask():
    for mode in ("next_step", "same_step"):
        envs = herd.CrowdNavVectorEnv(num_envs=3, autoreset_mode=mode)
        _, info = envs.reset(options={"phase": "test", "case": 0})
        _check_masks(info, 3)
        assert info["_phase"].all() and info["_case"].all()
        _, _, _, _, info = envs.step(np.zeros(3, dtype=np.int64))
        _check_masks(info, 3)
        assert info["_event"].all() and info["_min_dist"].all()
        t, _, _, term, trunc, info = _run_until_an_end(envs)
        _check_masks(info, 3)
        assert info["_herd"].tolist() == (term | trunc).tolist()
        assert info["herd"]["_steps"].tolist() == (term | trunc).tolist()
