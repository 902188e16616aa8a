"""The single env: Gymnasium's checker, CrowdNav's cases, episode ends, seeds, rendering."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import FIXTURES
from gymnasium.utils.env_checker import check_env

import herd

MODES = [
    {},
    {"obs": "rows"},
    {"obs": "dict"},
    {"continuous": True},
    {"obs": "dict", "continuous": True},
    {"action_space": "crowdnav"},
    {"kinematics": "unicycle"},
    {"kinematics": "unicycle", "continuous": True, "obs": "rows"},
    {"humans": 2, "scenario": "square", "robot_visible": True, "randomize_attributes": True, "reward_shaping": True},
]


@pytest.mark.parametrize("options", MODES, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "default")
def test_check_env_passes_without_a_warning(options):
    # pytest runs with warnings as errors (pyproject.toml), so any checker warning fails.
    check_env(gym.make("herd/CrowdNav-v0", **options).unwrapped)
    check_env(gym.make("herd/CrowdNav-v0", render_mode="rgb_array", **options).unwrapped)


def test_spaces_have_the_documented_shapes():
    assert gym.make("herd/CrowdNav-v0").observation_space.shape == (65,)
    assert gym.make("herd/CrowdNav-v0", obs="rows").observation_space.shape == (5, 13)
    d = gym.make("herd/CrowdNav-v0", obs="dict").observation_space
    assert d["robot"].shape == (9,) and d["humans"].shape == (5, 5) and d["humans"].dtype == np.float64
    assert gym.make("herd/CrowdNav-v0").action_space == gym.spaces.Discrete(9)
    assert gym.make("herd/CrowdNav-v0", action_space="crowdnav").action_space == gym.spaces.Discrete(81)
    box = gym.make("herd/CrowdNav-v0", continuous=True).action_space
    assert box.shape == (2,) and box.low.min() == -1 and box.high.max() == 1
    assert np.all(np.isfinite(gym.make("herd/CrowdNav-v0").observation_space.high))


def test_reset_to_a_test_case_gives_crowdnavs_humans():
    cases = json.loads((FIXTURES / "test_cases.json").read_text())["test_cases"]
    env = gym.make("herd/CrowdNav-v0", obs="dict")
    for k in (0, 1, 250, 499):
        obs, info = env.reset(options={"phase": "test", "case": k})
        assert (info["phase"], info["case"]) == ("test", k)
        want = np.array([h[:2] for h in cases[k]["humans"]])
        np.testing.assert_array_equal(obs["humans"][:, :2], want)
        np.testing.assert_array_equal(obs["robot"][:2], [0.0, -4.0])


def test_the_orca_robot_from_python_gives_crowdnavs_213_284_3():
    env = gym.make("herd/CrowdNav-v0", continuous=True)
    orca = herd.OrcaPolicy()
    outcomes = {"ReachGoal": 0, "Collision": 0, "Timeout": 0}
    for k in range(500):
        env.reset(options={"phase": "test", "case": k})
        while True:
            _, _, terminated, truncated, info = env.step(orca.act(env))
            if terminated or truncated:
                outcomes[info["herd"]["outcome"]] += 1
                assert terminated == (info["event"] in ("ReachGoal", "Collision"))
                assert truncated == (info["event"] == "Timeout")
                break
    assert outcomes == {"ReachGoal": 213, "Collision": 284, "Timeout": 3}


def test_standing_still_is_truncated_at_the_time_limit_with_the_summary():
    env = gym.make("herd/CrowdNav-v0")
    env.reset(options={"phase": "test", "case": 3})
    for t in range(1, 98):
        _, reward, terminated, truncated, info = env.step(0)
        assert isinstance(info["min_dist"], float)
        if terminated or truncated:
            break
    assert (t, truncated, terminated, info["event"]) == (97, True, False, "Timeout")
    ep = info["herd"]
    assert ep["outcome"] == "Timeout" and ep["steps"] == 97 and ep["case"] == 3 and ep["seed"] == 1003


def _rollout(env, seed, steps=150):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        out.append(obs)
        if term or trunc:
            out.append(env.reset()[0])
    return np.array(out)


def test_same_seed_gives_the_same_observations():
    a = _rollout(gym.make("herd/CrowdNav-v0"), 42)
    b = _rollout(gym.make("herd/CrowdNav-v0"), 42)
    c = _rollout(gym.make("herd/CrowdNav-v0"), 43)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_observations_stay_within_the_bounds_under_random_play():
    for options in ({}, {"obs": "dict", "kinematics": "unicycle"}, {"continuous": True, "randomize_attributes": True}):
        env = gym.make("herd/CrowdNav-v0", **options)
        env.reset(seed=0)
        env.action_space.seed(0)
        for _ in range(2000):
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            if term or trunc:
                env.reset()


def test_render_draws_the_world_with_herds_renderer():
    env = gym.make("herd/CrowdNav-v0", render_mode="rgb_array", render_size=320)
    env.reset(options={"phase": "test", "case": 0})
    first = env.render()
    for _ in range(8):
        env.step(0)
    later = env.render()
    assert first.shape == (320, 320, 3) and first.dtype == np.uint8
    assert first.std() > 10 and not np.array_equal(first, later)


@pytest.mark.parametrize(
    "options, error, words",
    [
        ({"humanz": 5}, ValueError, "humanz"),
        ({"humans": -1}, ValueError, "humans"),
        ({"humans": "five"}, ValueError, "humans"),
        ({"time_step": float("nan")}, ValueError, "finite"),
        ({"time_step": 0.0}, ValueError, "env.time_step"),
        ({"obs": "pixels"}, ValueError, "obs"),
        ({"action_space": "crowdnav_unicycle"}, ValueError, "unicycle"),
        ({"kinematics": "tank"}, ValueError, "tank"),
        ({"continuous": 1}, TypeError, "continuous"),
        ({"humans": 0}, ValueError, "dict"),
    ],
)
def test_bad_options_raise_with_the_field_named(options, error, words):
    with pytest.raises(error, match=words):
        gym.make("herd/CrowdNav-v0", **options)


def test_an_unknown_render_mode_is_refused():
    with pytest.raises(ValueError, match="render_mode"):
        herd.CrowdNavEnv(render_mode="human")


def test_bad_actions_and_reset_options_raise_with_the_fix():
    env = gym.make("herd/CrowdNav-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"0\.\.9"):
        env.step(9)
    with pytest.raises(TypeError, match="integer"):
        env.step(1.5)
    with pytest.raises(ValueError, match="case"):
        env.reset(options={"phase": "test", "case": 1000})
    with pytest.raises(ValueError, match="unknown option 'level'"):
        env.reset(options={"level": 3})
    with pytest.raises(ValueError, match="needs a 'case'"):
        env.reset(options={"phase": "val"})
    cont = gym.make("herd/CrowdNav-v0", continuous=True).unwrapped
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        cont.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="2 expected"):
        cont.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError, match="2 floats"):
        cont.step("fast")


def test_an_ended_episode_must_be_reset():
    env = gym.make("herd/CrowdNav-v0").unwrapped
    env.reset(options={"phase": "test", "case": 0})
    while True:
        _, _, term, trunc, _ = env.step(0)
        if term or trunc:
            break
    with pytest.raises(ValueError, match="reset"):
        env.step(0)


@pytest.mark.parametrize("kinematics", ["holonomic", "unicycle"])
def test_continuous_actions_outside_the_box_are_clipped_to_it_as_documented(kinematics):
    outside = gym.make("herd/CrowdNav-v0", continuous=True, kinematics=kinematics).unwrapped
    inside = gym.make("herd/CrowdNav-v0", continuous=True, kinematics=kinematics).unwrapped
    outside.reset(options={"phase": "test", "case": 5})
    inside.reset(options={"phase": "test", "case": 5})
    pairs = [([5, 5], [1, 1]), ([-3, 0.2], [-1, 0.2]), ([0.3, -9], [0.3, -1]), ([0.5, 0.5], [0.5, 0.5])]
    for out, ins in pairs:
        a = outside.step(np.array(out, dtype=np.float32))
        b = inside.step(np.array(ins, dtype=np.float32))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
    for doc in (herd.CrowdNavEnv.__doc__, herd.CrowdNavVectorEnv.__doc__):
        assert "clipped" in doc
    with pytest.raises(TypeError, match="clipped"):
        outside.step("fast")
    with pytest.raises(TypeError, match="clipped"):
        herd.CrowdNavVectorEnv(num_envs=2, continuous=True).step("fast")


def test_an_env_does_not_pickle_and_says_to_make_one_per_process():
    import copy
    import pickle

    envs = [gym.make("herd/CrowdNav-v0"), herd.CrowdNavEnv(obs="dict"), herd.CrowdNavVectorEnv(num_envs=2)]
    for env in envs:
        for ship in (pickle.dumps, copy.deepcopy):
            with pytest.raises(TypeError, match="one env per process") as e:
                ship(env)
            assert "gymnasium.make" in str(e.value)


def test_social_force_humans_take_the_crowdnav_formula_from_python():
    # Humans at rest on the circle, goals at the antipodes, the robot invisible: after one
    # step each human's velocity is dt·(e + Σ_j 2·exp(0.6 − d_ij)·(p_i − p_j)/d_ij), capped at 1.
    env = gym.make("herd/CrowdNav-v0", obs="dict", human_model="social_force")
    obs, _ = env.reset(options={"phase": "test", "case": 0})
    p = obs["humans"][:, :2]
    expected = []
    for i, pi in enumerate(p):
        e = -pi / np.linalg.norm(pi)
        force = e.copy()
        for j, pj in enumerate(p):
            if j != i:
                d = np.linalg.norm(pi - pj)
                force += 2.0 * np.exp(0.6 - d) * (pi - pj) / d
        v = 0.25 * force
        expected.append(v / max(1.0, np.linalg.norm(v)))
    obs, *_ = env.step(0)
    np.testing.assert_allclose(obs["humans"][:, 2:4], np.array(expected), rtol=1e-12, atol=1e-15)
    for _ in range(40):
        obs, _, term, trunc, _ = env.step(0)
        assert np.isfinite(obs["humans"]).all()
        if term or trunc:
            break
    for model in ("extended_sfm", {"orca": 0.5, "social_force": 0.25, "extended_sfm": 0.25}):
        other = gym.make("herd/CrowdNav-v0", obs="dict", human_model=model)
        other.reset(options={"phase": "test", "case": 0})
        obs, *_ = other.step(0)
        assert np.isfinite(obs["humans"]).all() and np.abs(obs["humans"][:, 2:4]).sum() > 0
    with pytest.raises(ValueError, match="helbing"):
        gym.make("herd/CrowdNav-v0", human_model="helbing")
