"""Scenario worlds from Python: ``scenario=`` with options on top, Gymnasium's checker on every
built-in scenario, the humans mask and padding, the lidar, bounds, events and metrics."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import herd

BUILTIN = ["circle_crossing", "square_crossing", "dsrnn", "crowdnav_pp", "height", "hallway", "doorway", "lounge"]
MODES = [{}, {"obs": "dict"}, {"obs": "rows", "continuous": True}, {"obs": "dict", "continuous": True}]
KINEMATICS = ["holonomic", "unicycle", "dsrnn_unicycle", "crowdnav_pp_unicycle", "turtlebot"]


def _ids(o: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in o.items()) or "default"


def test_scenarios_lists_the_builtins_with_their_descriptions():
    listed = herd.scenarios()
    assert [name for name, _ in listed] == BUILTIN
    assert all(isinstance(d, str) and len(d) > 20 for _, d in listed)
    assert dict(listed)["height"].startswith("HEIGHT's world")


@pytest.mark.parametrize("mode", MODES, ids=_ids)
@pytest.mark.parametrize("scenario", BUILTIN)
def test_check_env_passes_for_every_scenario(scenario, mode):
    # pytest runs with warnings as errors (pyproject.toml), so any checker warning fails.
    check_env(gym.make("herd/CrowdNav-v0", scenario=scenario, **mode).unwrapped)
    if not mode:
        check_env(gym.make("herd/CrowdNav-v0", scenario=scenario, render_mode="rgb_array").unwrapped)


def _same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("mode", [{"obs": "dict"}, {"continuous": True}], ids=_ids)
@pytest.mark.parametrize("scenario", BUILTIN)
def test_the_vector_env_of_every_scenario_agrees_with_single_envs_within_its_spaces(scenario, mode):
    # Gymnasium has no vector-env checker: its spaces must hold every batch, and world i must
    # play what a single env seeded s + i plays (the same worlds, one call).
    n = 2
    envs = gym.make_vec("herd/CrowdNav-v0", num_envs=n, scenario=scenario, **mode)
    assert isinstance(envs, herd.CrowdNavVectorEnv)
    singles = [herd.CrowdNavEnv(scenario=scenario, **mode) for _ in range(n)]
    obs, _ = envs.reset(seed=3)
    assert envs.observation_space.contains(obs)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=3 + i)
        _same({k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i], o)
    envs.action_space.seed(1)
    pending = [False] * n
    for _ in range(60):
        actions = envs.action_space.sample()
        obs, rewards, terms, truncs, info = envs.step(actions)
        assert envs.observation_space.contains(obs)
        for i, e in enumerate(singles):
            if pending[i]:
                o, r, te, tr = e.reset()[0], 0.0, False, False
                pending[i] = False
            else:
                o, r, te, tr, inf = e.step(actions[i])
                assert info["event"][i] == inf["event"]
                pending[i] = te or tr
            _same({k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i], o)
            assert (rewards[i], terms[i], truncs[i]) == (r, te, tr)


def test_todays_worlds_keep_their_keys_bounds_and_observations():
    plain = gym.make("herd/CrowdNav-v0", obs="dict")
    named = gym.make("herd/CrowdNav-v0", obs="dict", scenario="circle_crossing")
    assert set(plain.observation_space.spaces) == {"robot", "humans"}
    assert plain.observation_space == named.observation_space
    # p = max(circle_radius 4, square_width 10) + 1 + 1.01 · v_pref 1 · time_limit 25, as before.
    np.testing.assert_array_equal(plain.observation_space["robot"].high[:2], [36.25, 36.25])
    np.testing.assert_array_equal(plain.observation_space["humans"].high[0], [36.25, 36.25, 1.01, 1.01, 0.3])
    for seed in (0, 7):
        a, _ = plain.reset(seed=seed)
        b, _ = named.reset(seed=seed)
        _same(a, b)
        for _ in range(20):
            (a, _, te, tr, _), (b, *_) = plain.step(3), named.step(3)
            _same(a, b)
            if te or tr:
                break


def _truth_and_sensed(seed: int, steps: int):
    """Observations of a crowdnav_pp world and of the same world seeing every human (the
    robot is invisible to its humans, so both worlds move alike under the same actions)."""
    sensed = herd.CrowdNavEnv(scenario="crowdnav_pp", obs="dict")
    seeing = herd.CrowdNavEnv(scenario="crowdnav_pp", obs="dict", sensor={"range": 1000.0})
    out = [(sensed.reset(seed=seed)[0], seeing.reset(seed=seed)[0])]
    for t in range(steps):
        a = (t // 10) % 9
        (o1, _, te, tr, _), (o2, *_) = sensed.step(a), seeing.step(a)
        out.append((o1, o2))
        if te or tr:
            break
    return out


def test_crowdnav_pp_masks_exactly_the_humans_beyond_its_5_m_range():
    masked_some = False
    for seed in (0, 1):
        for sensed, truth in _truth_and_sensed(seed, 60):
            assert sensed["humans"].shape == (20, 5) and sensed["humans_mask"].shape == (20,)
            assert truth["humans_mask"].all()
            np.testing.assert_array_equal(sensed["robot"], truth["robot"])
            r = truth["robot"]
            h = truth["humans"]
            gap = np.hypot(h[:, 0] - r[0], h[:, 1] - r[1]) - r[4] - h[:, 4]
            clear = np.abs(gap - 5.0) > 1e-9
            np.testing.assert_array_equal(sensed["humans_mask"][clear], (gap <= 5.0)[clear])
            seen = sensed["humans_mask"]
            np.testing.assert_array_equal(sensed["humans"][seen], h[seen])
            assert (sensed["humans"][~seen] == 0).all()
            masked_some |= bool((~seen).any() and seen.any())
    assert masked_some, "the test should meet both seen and unseen humans"


def test_height_has_a_180_ray_lidar_and_11_masked_rows_padded_with_zeros():
    env = herd.CrowdNavEnv(scenario="height", obs="dict")
    space = env.observation_space
    assert space["humans"].shape == (11, 5) and space["humans_mask"].n == 11 and space["lidar"].shape == (180,)
    counts = set()
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        for _ in range(15):
            lidar = obs["lidar"]
            assert lidar.shape == (180,) and np.isfinite(lidar).all()
            assert (lidar >= 0).all() and (lidar <= 25.0).all() and (lidar < 25.0).any()
            mask = obs["humans_mask"]
            assert mask.shape == (11,) and mask.dtype == np.bool_
            assert (obs["humans"][~mask] == 0).all() and (obs["humans"][mask, 4] == 0.25).all()
            counts.add(int(mask.sum()))
            obs, _, te, tr, _ = env.step(4)
            if te or tr:
                break
    assert len(counts) > 1 and max(counts) < 11


def test_height_rows_pad_with_the_placeholder_human_as_the_mask_counts():
    rows = herd.CrowdNavEnv(scenario="height", obs="rows")
    full = herd.CrowdNavEnv(scenario="height", obs="dict")
    for seed in range(4):
        r, _ = rows.reset(seed=seed)
        d, _ = full.reset(seed=seed)
        for t in range(10):
            assert r.shape == (11, 13)
            # The placeholder: at rest 10 m behind the robot (x' = -10 toward the goal), r 0.3.
            # Rounded in f32 (the rows' rotation), so compared to 1e-5 m.
            want = {6: -10.0, 7: 0.0, 8: 0.0, 9: 0.0, 10: 0.3, 11: 10.0}
            pad = np.all([np.abs(r[:, col] - v) < 1e-5 for col, v in want.items()], axis=0)
            n_seen = int(d["humans_mask"].sum())
            assert pad[n_seen:].all() and not pad[:n_seen].any()
            r, _, te, tr, _ = rows.step(t % 9)
            d, *_ = full.step(t % 9)
            if te or tr:
                break


@pytest.mark.parametrize("scenario", ["height", "crowdnav_pp", "hallway"])
def test_same_seed_gives_the_same_scenario_observations(scenario):
    def rollout(seed):
        env = herd.CrowdNavEnv(scenario=scenario, obs="dict", continuous=True)
        out = [env.reset(seed=seed)[0]]
        env.action_space.seed(seed)
        for _ in range(40):
            obs, _, te, tr, _ = env.step(env.action_space.sample())
            out.append(obs)
            if te or tr:
                out.append(env.reset()[0])
        return {k: np.array([o[k] for o in out]) for k in out[0]}

    a, b, c = rollout(5), rollout(5), rollout(6)
    _same(a, b)
    assert any(a[k].shape != c[k].shape or not np.array_equal(a[k], c[k]) for k in a)


def test_options_go_on_top_of_the_scenario():
    env = herd.CrowdNavEnv(scenario="hallway", humans=2, obs="dict")
    assert env.observation_space["humans"].shape == (2, 5)
    cfg = env.options.env
    assert cfg["name"] == "hallway" and cfg["humans"] == 2 and cfg["obstacles"]["walls"] == [-7.0, -1.5, 7.0, 1.5]
    lidar = herd.CrowdNavEnv(scenario="height", obs="dict", sensor={"lidar": {"rays": 90, "range": 10.0}})
    assert lidar.observation_space["lidar"].shape == (90,)
    assert lidar.options.env["sensor"]["occlusion"] == {"rays": 180, "range": 25.0}
    obs, _ = lidar.reset(seed=0)
    assert obs["lidar"].shape == (90,) and (obs["lidar"] <= 10.0).all()
    shaped = herd.CrowdNavEnv(scenario="dsrnn", reward_shaping=True)
    assert shaped.options.env["reward"]["shaping"] is True and shaped.options.env["time_limit"] == 50.0


def test_scenario_bounds_hold_the_scenarios_extents():
    # Positions lie within the scenario's farthest spawn, wall or box (+1 m and the fastest
    # path over the time limit), not within CrowdNav's 4 m circle.
    # HEIGHT's farthest: a random box's corner at 3.5 m with a 5 m side.
    for scenario, far in (("crowdnav_pp", 8.485281374238571 + 2.0), ("hallway", 7.0), ("height", 8.5)):
        env = herd.CrowdNavEnv(scenario=scenario, obs="dict")
        cfg = env.options.env
        v = max(cfg["robot_v_pref"], 1.5 if cfg["randomize_attributes"] else cfg["human_v_pref"]) * 1.01
        high = env.observation_space["robot"].high[0]
        assert high == pytest.approx(far + 1.0 + v * cfg["time_limit"], rel=1e-12)
        obs, _ = env.reset(seed=2)
        for _ in range(50):
            for key, dim in (("robot", 2), ("humans", 2)):
                box = env.observation_space[key]
                x = obs[key][..., :dim]
                assert (x > box.low[..., :dim]).all() and (x < box.high[..., :dim]).all()
            obs, _, te, tr, _ = env.step(0)
            if te or tr:
                break


def test_a_wall_collision_is_an_event_a_summary_and_a_metric():
    env = herd.CrowdNavEnv(scenario="hallway", continuous=True)
    env.reset(seed=0)
    up = np.array([0.0, 1.0], dtype=np.float32)
    for _ in range(40):
        _, reward, terminated, truncated, info = env.step(up)
        if terminated or truncated:
            break
    assert terminated and info["event"] == "CollisionWall" and reward < 0
    summary = info["herd"]
    assert summary["outcome"] == "Collision" and summary["collider"] == "wall" and summary["obstacle_world"]
    metrics = herd.metrics([summary])
    assert metrics["collision_wall_rate"] == 1.0 and metrics["collision_human_rate"] == 0.0
    envs = herd.CrowdNavVectorEnv(num_envs=2, scenario="hallway", continuous=True)
    envs.reset(seed=0)
    for _ in range(40):
        _, _, terms, _, info = envs.step(np.tile(up, (2, 1)))
        if terms.all():
            break
    assert info["event"].tolist() == ["CollisionWall"] * 2
    assert info["herd"]["collider"].tolist() == ["wall", "wall"] and info["herd"]["obstacle_world"].all()
    assert "CollisionObstacle" in herd.EVENTS and "CollisionWall" in herd.EVENTS


def test_an_obstacle_collision_is_named_apart_from_a_wall():
    env = herd.CrowdNavEnv(scenario="doorway", continuous=True)
    env.reset(options={"phase": "test", "case": 1})
    right = np.array([1.0, 0.0], dtype=np.float32)
    events = []
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(right)
        events.append(info["event"])
        if terminated or truncated:
            break
    assert info["event"] == "CollisionObstacle", events
    assert info["herd"]["collider"] == "obstacle"


def test_todays_summaries_keep_their_keys():
    env = herd.CrowdNavEnv()
    env.reset(options={"phase": "test", "case": 0})
    while True:
        _, _, te, tr, info = env.step(0)
        if te or tr:
            break
    assert "collider" not in info["herd"] and "obstacle_world" not in info["herd"]


@pytest.mark.parametrize("kinematics", KINEMATICS)
def test_continuous_commands_drive_every_kinematics(kinematics):
    env = gym.make("herd/CrowdNav-v0", kinematics=kinematics, continuous=True, obs="dict").unwrapped
    check_env(env)
    obs, _ = env.reset(options={"phase": "test", "case": 1})
    start = obs["robot"][:2].copy()
    for a in ([1.0, 0.0],) * 8 + ([1.0, 1.0],) * 4:
        obs, _, te, tr, _ = env.step(np.array(a, dtype=np.float32))
        assert env.observation_space.contains(obs)
        if te or tr:
            break
    assert np.hypot(*(obs["robot"][:2] - start)) > 0.1


def test_the_turtlebot_takes_its_discrete_set_by_default_and_every_action_steps():
    env = herd.CrowdNavEnv(scenario="height", obs="dict")
    assert env.options.action_space == "turtlebot" and env.action_space == gym.spaces.Discrete(9)
    env.reset(seed=0)
    for a in range(9):
        obs, *_ = env.step(a)
        assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="continuous=True"):
        herd.CrowdNavEnv(kinematics="dsrnn_unicycle")


def test_bad_scenarios_raise_naming_the_scenario_the_file_and_the_field(tmp_path):
    with pytest.raises(ValueError, match=r"nowhere.*built-in scenario.*height"):
        gym.make("herd/CrowdNav-v0", scenario="nowhere")
    missing = tmp_path / "missing.toml"
    with pytest.raises(ValueError, match=r"missing\.toml"):
        herd.CrowdNavEnv(scenario=str(missing))
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\ndescription = "a typo"\n[env]\nhumanz = 3\n')
    with pytest.raises(ValueError, match=r"bad\.toml.*humanz"):
        herd.CrowdNavEnv(scenario=bad)
    with pytest.raises(ValueError, match=r"height.*env\.humans"):
        herd.CrowdNavEnv(scenario="height", humans="many")
    with pytest.raises(ValueError, match=r"goal_radius = None"):
        herd.CrowdNavEnv(scenario="height", goal_radius=None)
    with pytest.raises(TypeError, match=r"herd\.scenarios\(\)"):
        herd.CrowdNavEnv(scenario=3)
    with pytest.raises(ValueError, match="humanz"):
        herd.CrowdNavVectorEnv(num_envs=2, scenario="hallway", humanz=1)
    good = tmp_path / "corridor.toml"
    good.write_text(
        'name = "corridor"\ndescription = "A corridor"\n[env]\nhumans = 2\n'
        "[env.obstacles]\nwalls = [-7.0, -1.5, 7.0, 1.5]\n"
    )
    env = herd.CrowdNavEnv(scenario=good, obs="dict")
    assert env.options.env["name"] == "corridor" and env.observation_space["humans_mask"].n == 2


def test_last_seen_humans_fill_every_row_and_never_seen_ones_stand_at_15_15():
    # DS-RNN's unseen = "last_seen": the sensor gives every human (last seen, extrapolated;
    # never seen: (15, 15) at rest), so every row is real and the bounds hold (15, 15).
    env = herd.CrowdNavEnv(scenario="dsrnn", obs="dict", sensor={"range": 0.5, "unseen": "last_seen"})
    saw_never_seen = False
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(10):
            assert obs["humans_mask"].all() and env.observation_space.contains(obs)
            never = (obs["humans"][:, 0] == 15.0) & (obs["humans"][:, 1] == 15.0)
            assert (obs["humans"][never, 2:4] == 0).all()
            saw_never_seen |= bool(never.any())
            obs, _, te, tr, _ = env.step(0)
            if te or tr:
                break
    assert saw_never_seen
    assert env.observation_space["humans"].high[0, 0] > 15.0
