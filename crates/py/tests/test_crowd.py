"""herd.crowd.rollout against pysocialforce 1.1.2 itself (from PyPI, the test extra), on scenes
of herd's own, and its refusals of bad scenarios."""

from __future__ import annotations

import threading
import time
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from herd import crowd
from herd.bench import import_pysocialforce

STEPS = 100
#: Relative tolerance of the comparison (WORLDS.md §2); the agreement seen is 2e-15 to 5e-8.
RTOL = 1e-6


@pytest.fixture(scope="module")
def psf(tmp_path_factory: pytest.TempPathFactory) -> ModuleType:
    return import_pysocialforce(tmp_path_factory.mktemp("pysocialforce"))


def reference(psf: ModuleType, state: np.ndarray, groups: Any, obstacles: Any, steps: int = STEPS) -> np.ndarray:
    """pysocialforce's ``Simulator(state, groups, obstacles).step()`` ``steps`` times (default
    config), ``[x, y, vx, vy]`` after each step."""
    sim = psf.Simulator(state.copy(), groups=groups, obstacles=obstacles)
    out = []
    # An agent whose new velocity is exactly zero divides 0 by 0 inside pysocialforce before it
    # is zeroed (capped_velocity); the NaN is overwritten, the warning would fail -W error.
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(steps):
            sim.step()
            out.append(sim.peds.state[:, :4].copy())
    return np.stack(out)


def crossing(n: int = 10) -> np.ndarray:
    """Two lines of walkers crossing at right angles, at varied speeds."""
    rows = []
    for k in range(n // 2):
        rows.append([-6.0, -2.0 + k * 0.9, 1.0 + 0.05 * k, 0.0, 6.0, -2.0 + k * 0.9 + 0.3, 0.5])
        rows.append([-2.2 + k * 0.95, -6.0, 0.0, 0.9 + 0.04 * k, -2.0 + k * 0.95, 6.0, 0.5])
    return np.array(rows)


def corridor() -> tuple[np.ndarray, list[tuple[float, float, float, float]]]:
    """Two opposing flows in a 4 m corridor with a pillar."""
    rng = np.random.default_rng(7)
    rows = []
    for k in range(12):
        left = k % 2 == 0
        x = rng.uniform(-9, -5) if left else rng.uniform(5, 9)
        y = rng.uniform(-1.5, 1.5)
        v = rng.uniform(0.8, 1.3) * (1 if left else -1)
        rows.append([x, y, v, rng.uniform(-0.1, 0.1), -x, rng.uniform(-1.5, 1.5), 0.5])
    walls = [(-10.0, 10.0, 2.0, 2.0), (-10.0, 10.0, -2.0, -2.0), (-0.3, 0.3, 0.2, -0.2), (-0.25, 0.35, -0.2, 0.3)]
    return np.array(rows), walls


def groups_scene() -> tuple[np.ndarray, list[list[int]], list[tuple[float, float, float, float]]]:
    """Three groups and three singles, two of them crossing the groups, near a wall."""
    rows = [
        [0.0, 0.0, 0.9, 0.1, 10.0, 1.0, 0.5],
        [0.3, 0.6, 1.0, 0.0, 10.0, 1.5, 0.5],
        [-0.2, 1.1, 0.8, 0.05, 10.0, 2.0, 0.5],
        [10.0, 0.5, -1.0, 0.0, 0.0, 0.8, 0.5],
        [10.4, 1.0, -0.9, 0.1, 0.0, 1.4, 0.5],
        [5.0, -4.0, 0.0, 1.1, 5.5, 6.0, 0.5],
        [4.2, 6.0, 0.1, -1.0, 4.0, -4.0, 0.5],
        [6.0, 6.0, -0.1, -1.2, 6.0, -4.0, 0.5],
        [2.0, -2.0, 0.7, 0.7, 8.0, 4.0, 0.5],
    ]
    groups = [[0, 1, 2], [3, 4], [6, 7]]
    walls = [(-2.0, 12.0, -3.0, -3.0), (3.0, 3.0, 3.0, 5.0)]
    return np.array(rows), groups, walls


def random_scene(seed: int, n: int = 20) -> tuple[np.ndarray, list[list[int]], list[tuple[float, float, float, float]]]:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-6, 6, (n, 2))
    goal = rng.uniform(-6, 6, (n, 2))
    vel = rng.uniform(-1, 1, (n, 2))
    state = np.column_stack([pos, vel, goal, np.full(n, 0.5)])
    groups = [[0, 1], [2, 3, 4], [5, 6, 7, 8]]
    walls = [(-7.0, 7.0, -7.0, -7.0), (-7.0, 7.0, 7.0, 7.0), (-7.0, -7.0, -7.0, 7.0), (1.0, 2.5, 0.0, 1.0)]
    return state, groups, walls


def wall_walk() -> tuple[np.ndarray, None, list[tuple[float, float, float, float]]]:
    """Walkers passing along and around two walls a metre or more away."""
    rows = [
        [-6.0, 1.0, 1.0, 0.0, 6.0, 1.2, 0.5],
        [-6.5, -1.2, 0.9, 0.1, 6.0, -1.0, 0.5],
        [6.0, 0.2, -1.1, 0.0, -6.0, 0.0, 0.5],
        [0.0, 5.0, 0.0, -1.0, 0.5, -5.0, 0.5],
    ]
    return np.array(rows), None, [(-8.0, 8.0, 2.3, 2.3), (-8.0, -2.0, -2.5, -3.0)]


#: Scenes whose trajectories are stable: a last-bit difference stays a last-bit difference,
#: so herd and pysocialforce can be compared free-running over 100 steps.
SCENES = {
    "crossing, no obstacles or groups": lambda: (crossing(), None, None),
    "walkers past two walls": wall_walk,
    "groups near walls": groups_scene,
    "20 random agents, groups, a box of walls (seed 1)": lambda: random_scene(1),
}

#: Scenes whose trajectories are chaotic (agents squeezed between walls and each other): a
#: last-bit difference (numba's BLAS nrm2 against herd's hypot, about 1 norm in 4,000; numpy's
#: SIMD tanh) grows about tenfold every 3 steps, so no two implementations agree free-running
#: over 100 steps. They are compared step by step instead: pysocialforce, put into each
#: state of herd's trajectory, must take herd's next step.
CHAOTIC = {
    "corridor with walls and a pillar": lambda: (corridor()[0], None, corridor()[1]),
    "20 random agents, groups, a box of walls (seed 2)": lambda: random_scene(2),
}


def max_relative_error(got: np.ndarray, want: np.ndarray) -> float:
    """max |got − want| / max(|want|, 1): relative, with values under 1 (m, m/s) compared
    absolutely (velocities pass through exactly 0 at the goals)."""
    return float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)))


@pytest.mark.parametrize("name", list(SCENES))
def test_rollout_matches_pysocialforce_over_100_steps(psf: ModuleType, name: str) -> None:
    state, groups, obstacles = SCENES[name]()
    want = reference(psf, state, groups, obstacles)
    got = crowd.rollout("extended_sfm", state, STEPS, groups=groups, obstacles=obstacles)
    assert got.shape == (STEPS, len(state), 4) and got.dtype == np.float64
    # The scene must exercise the model: the agents move, and some arrive and stop.
    assert np.abs(want[-1, :, :2] - state[:, :2]).max() > 3.0
    err = max_relative_error(got, want)
    print(f"{name}: max relative error {err:.2e}")
    assert err <= RTOL, f"{name}: max relative error {err:.3g}"


@pytest.mark.parametrize("name", list(CHAOTIC))
def test_every_step_of_a_chaotic_scene_matches_pysocialforce(psf: ModuleType, name: str) -> None:
    state, groups, obstacles = CHAOTIC[name]()
    got = crowd.rollout("extended_sfm", state, STEPS, groups=groups, obstacles=obstacles)
    sim = psf.Simulator(state.copy(), groups=groups, obstacles=obstacles)  # max speeds from state
    worst = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(STEPS):
            if k > 0:
                sim.peds.update(np.column_stack([got[k - 1], state[:, 4:]]), groups)
            sim.step()
            worst = max(worst, max_relative_error(got[k], sim.peds.state[:, :4]))
    print(f"{name}: max one-step relative error {worst:.2e}")
    assert worst <= 1e-12, f"{name}: max one-step relative error {worst:.3g}"
    # The free-running trajectories do part (which is why the scene is compared this way).
    assert max_relative_error(got, reference(psf, state, groups, obstacles)) > RTOL


def test_groups_and_obstacles_change_the_motion(psf: ModuleType) -> None:
    """The comparison scenes' groups and walls matter (so matching them is not vacuous)."""
    state, groups, walls = random_scene(1)
    full = crowd.rollout("extended_sfm", state, 30, groups=groups, obstacles=walls)
    assert np.abs(full - crowd.rollout("extended_sfm", state, 30, obstacles=walls)).max() > 0.05
    assert np.abs(full - crowd.rollout("extended_sfm", state, 30, groups=groups)).max() > 0.05


def test_dt_none_is_pysocialforce_effective_step_of_0_4(psf: ModuleType) -> None:
    state = crossing()
    quirk = crowd.rollout("extended_sfm", state, 20)
    np.testing.assert_array_equal(quirk, crowd.rollout("extended_sfm", state, 20, dt=crowd.PYSOCIALFORCE_DT))
    assert np.abs(quirk - crowd.rollout("extended_sfm", state, 20, dt=0.25)).max() > 0.1
    # pysocialforce's position update is p + v·0.4 (its step_width lookup misses [scene]).
    ref = reference(psf, state, None, None, steps=1)[0]
    np.testing.assert_allclose(ref[:, :2], state[:, :2] + 0.4 * ref[:, 2:], rtol=1e-12)


def test_quirks_at_rest_never_moves_and_tau_is_unused(psf: ModuleType) -> None:
    state = crossing(4)
    state[0, 2:4] = 0.0  # created at rest: max speed 1.3 × 0
    other_tau = state.copy()
    other_tau[:, 6] = 2.0
    got = crowd.rollout("extended_sfm", state, 10)
    np.testing.assert_array_equal(got[:, 0, :2], np.broadcast_to(state[0, :2], (10, 2)))
    np.testing.assert_array_equal(got, crowd.rollout("extended_sfm", other_tau, 10))
    np.testing.assert_array_equal(reference(psf, state, None, None, 10)[:, 0, :2], got[:, 0, :2])
    assert max_relative_error(got, reference(psf, other_tau, None, None, 10)) <= RTOL


def test_state_without_tau_and_inputs_left_alone() -> None:
    state = crossing()
    before = state.copy()
    seven = crowd.rollout("extended_sfm", state, 5, groups=[[0, 1]], obstacles=[(0.0, 1.0, 3.0, 3.0)])
    np.testing.assert_array_equal(state, before)
    np.testing.assert_array_equal(seven, crowd.rollout("extended_sfm", state[:, :6], 5, groups=[[0, 1]],
                                                       obstacles=np.array([[0.0, 1.0, 3.0, 3.0]])))
    assert crowd.rollout("extended_sfm", state, 0).shape == (0, len(state), 4)
    assert crowd.rollout("extended_sfm", np.zeros((0, 7)), 3).shape == (3, 0, 4)


def test_rollout_releases_the_gil() -> None:
    """Another Python thread runs while a long rollout steps: it counts during the rollout at a
    good part of the rate it counts at while this thread sleeps. (Holding the GIL, the rollout
    would let it run for at most one switch interval, 5 ms of the rollout's ~0.5 s.)"""
    state, groups, walls = random_scene(3, n=60)
    ticks = 0
    done = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        before, start = ticks, time.perf_counter()
        time.sleep(0.2)
        rate = (ticks - before) / (time.perf_counter() - start)
        before, start = ticks, time.perf_counter()
        crowd.rollout("extended_sfm", state, 600, groups=groups, obstacles=walls)
        seconds = time.perf_counter() - start
        during = ticks - before
    finally:
        done.set()
        t.join()
    assert seconds > 0.2, seconds
    assert during > 0.1 * rate * seconds, (during, rate, seconds)


BAD: list[tuple[dict[str, Any], str]] = [
    ({"model": "sfm"}, "model = \"sfm\": must be one of"),
    ({"model": 3}, "model = 3: must be a string"),
    ({"state": np.full((2, 7), np.nan)}, "state[0][0] (x) = NaN: must be finite"),
    ({"state_at": (1, 4, np.inf)}, "state[1][4] (gx) = inf"),
    ({"state_at": (0, 6, 0.0)}, "state[0][6] (tau) = 0: must be positive"),
    ({"state": np.zeros((3, 5))}, "state = an array of shape [3, 5]: must be (n, 7)"),
    ({"state": np.zeros(7)}, "state has shape (7,): must be (n, 7)"),
    ({"state": [["a"] * 7]}, "state: must be a numeric array"),
    ({"steps": -1}, "steps = -1: must be a whole number"),
    ({"steps": 2.5}, "steps = 2.5: must be a whole number"),
    ({"steps": 10**12}, "steps = 1000000000000"),
    ({"steps": 2**70}, "steps = 1180591620717411303424: far too many"),
    ({"dt": 0.0}, "dt = 0: must be in (0, 1) s"),
    ({"dt": -0.4}, "dt = -0.4: must be in (0, 1) s"),
    ({"dt": 1.0}, "dt = 1: must be in (0, 1) s"),
    ({"dt": float("nan")}, "dt = NaN: must be in (0, 1) s"),
    ({"dt": "0.4"}, "dt = '0.4': must be a number"),
    ({"model": "social_force", "dt": 2.0}, "dt = 2: must be in (0, 2) s"),
    ({"model": "social_force", "groups": [[0, 1]]}, "has no obstacle or group terms"),
    ({"model": "social_force", "state_at": (0, 0, np.nan)}, "state[0][0] (x) = NaN"),
    ({"groups": [[0, 9]]}, "groups[0][1] = 9: must be an agent index below 2"),
    ({"groups": [[0, -1]]}, "groups[0][1] = -1: must be an agent index ≥ 0"),
    ({"groups": [[0, 2**64]]}, "groups[0][1] = 18446744073709551616: must be an agent index below 2"),
    ({"groups": [[0, 0]]}, "groups[0][1] = 0: must be a member not already in the group"),
    ({"groups": [[]]}, "groups[0] = []"),
    ({"groups": [1, 2]}, "groups[0] = 1: must be a list of agent indices"),
    ({"obstacles": [(0.0, 1.0, np.nan, 0.0)]}, "obstacles[0][2] (y1) = NaN: must be finite"),
    ({"obstacles": [(0.0, 1.0, 0.0)]}, "obstacles = an array of shape [1, 3]: must be (m, 4)"),
]


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_scenarios_raise_one_clear_value_error(change: dict[str, Any], message: str) -> None:
    args: dict[str, Any] = {"model": "extended_sfm", "state": np.array([[0, 0, 1, 0, 5, 0, 0.5]] * 2, float),
                            "steps": 3}
    change = dict(change)
    if "state_at" in change:
        i, k, v = change.pop("state_at")
        args["state"][i, k] = v
    args.update(change)
    model, state, steps = args.pop("model"), args.pop("state"), args.pop("steps")
    with pytest.raises(ValueError) as e:
        crowd.rollout(model, state, steps, **args)
    assert message in str(e.value)


def crowdnav_social_force(state: np.ndarray, steps: int, dt: float = 0.25) -> np.ndarray:
    """CrowdNav's ``social_force.py`` (DS-RNN, CrowdNav++, HEIGHT) in numpy, for agents of
    radius 0.3 and v_pref 1 seeing every other: A = 2, B = 1, KI = 1."""
    p, v, g = state[:, :2].copy(), state[:, 2:4].copy(), state[:, 4:6]
    out = []
    for _ in range(steps):
        e = (g - p) / np.linalg.norm(g - p, axis=1, keepdims=True)
        force = 1.0 * (e * 1.0 - v)
        for i in range(len(p)):
            for j in range(len(p)):
                if i != j:
                    d = np.linalg.norm(p[i] - p[j])
                    force[i] += 2.0 * np.exp((0.6 - d) / 1.0) * (p[i] - p[j]) / d
        nv = v + force * dt
        speed = np.linalg.norm(nv, axis=1, keepdims=True)
        v = np.where(speed > 1.0, nv / speed, nv)
        p = p + v * dt
        out.append(np.column_stack([p, v]))
    return np.stack(out)


def test_social_force_model_on_hand_worked_steps() -> None:
    # Alone at rest, goal along +x: driving (1, 0), v' = 0.25·(1, 0), p' = 0.25·v'.
    one = crowd.rollout("social_force", np.array([[0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.5]]), 1)
    np.testing.assert_allclose(one[0, 0], [0.0625, 0.0, 0.25, 0.0], rtol=1e-15)
    # A pair 1 m apart facing each other at rest: repulsion 2·exp(0.6 − 1) = 1.3406400920712787
    # each way, so v'_x = 0.25·(1 − 1.3406…) = −0.08516002301781966 for the first.
    pair = np.array([[0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0, -9.0, 0.0, 0.5]])
    got = crowd.rollout("social_force", pair, 1)[0]
    np.testing.assert_allclose(got[:, 2], [-0.08516002301781966, 0.08516002301781966], rtol=1e-14)
    np.testing.assert_allclose(got[:, 0], [-0.25 * 0.08516002301781966, 1 + 0.25 * 0.08516002301781966], rtol=1e-14)
    # Faster than v_pref: capped to 1 m/s.
    fast = crowd.rollout("social_force", np.array([[0.0, 0.0, 3.0, 0.0, 10.0, 0.0, 0.5]]), 1)
    np.testing.assert_allclose(fast[0, 0, 2:], [1.0, 0.0], rtol=1e-15)
    # dt is the model's own 0.25 s unless given.
    np.testing.assert_array_equal(crowd.rollout("social_force", pair, 3),
                                  crowd.rollout("social_force", pair, 3, dt=crowd.CROWDNAV_DT))


def test_social_force_model_matches_crowdnav_formula_over_50_steps() -> None:
    state = crossing()
    got = crowd.rollout("social_force", state, 50)
    assert max_relative_error(got, crowdnav_social_force(state, 50)) <= 1e-9
