"""``python -m herd.bench``: steps per second of herd's envs from Python, each beside the
Rust-only rate of the same work measured in the same run (one thread).

Rows: ``gymnasium.make`` single env (with Gymnasium's checker and order wrappers), the raw
single env, the vector env with N worlds (256 by default), all with uniformly random actions
of the paper's 9-action set, the vector env in other scenarios (``--scenarios``; HEIGHT's
world by default, with its 9 TurtleBot actions; its anchor is HEIGHT's own simulator), and
``Policy.act`` batched over N worlds (decisions per second;
its Rust-only reference is the same decisions made by ``herd_learn`` without Python). Anchors:
CrowdNav's Python env does 5,200–9,300 steps/s on this project's machine, and its SARL
decides in 7.2 ms.

A second table sets PySocialForce's extended social force model side by side in the same run:
``herd.crowd.rollout("extended_sfm", …)`` against ``pysocialforce.Simulator.step`` (1.1.2,
from PyPI, numba-compiled; its first step, the JIT compile, is not timed) on one scene of 20
agents, two groups and four walls, 100 steps from the same start (``--sfm-only`` runs just that table).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import pathlib
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from . import CrowdNavEnv, CrowdNavVectorEnv, Policy, _herd, crowd

#: CrowdNav's Python env with 5 ORCA humans (``shared/anchors/crowdnav-speed.md``).
CROWDNAV_STEPS_PER_S = (5200.0, 9300.0)
#: What the scenarios' own simulators log in training (``shared/spec/PROTOCOLS.md``,
#: "Training time"): HEIGHT's PyBullet world 925–1,700 steps/s, DS-RNN's about 1,000,
#: CrowdNav++'s 175–204. The ``× CrowdNav`` column of a scenario's row is against these.
SCENARIO_ANCHORS = {"height": (925.0, 1700.0), "dsrnn": (1000.0, 1000.0), "crowdnav_pp": (175.0, 204.0)}
#: CrowdNav's SARL decision over 9 actions, 7.2 ms (the same file), as decisions per second.
CROWDNAV_SARL_DECISIONS_PER_S = (1 / 7.2e-3, 1 / 7.2e-3)


def _single(env: gym.Env[Any, Any], steps: int, seed: int = 0) -> tuple[int, float]:
    actions = np.random.default_rng(seed).integers(0, 9, steps)
    env.reset(seed=seed)
    t = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    return steps, time.perf_counter() - t


def _vector(envs: CrowdNavVectorEnv, steps: int, seed: int = 0) -> tuple[int, float]:
    n_actions = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    actions = np.random.default_rng(seed).integers(0, n_actions, (steps, envs.num_envs))
    envs.reset(seed=seed)
    t = time.perf_counter()
    for a in actions:
        envs.step(a)
    return steps * envs.num_envs, time.perf_counter() - t


def _policy(policy: Policy, envs: CrowdNavVectorEnv, steps: int) -> tuple[int, float]:
    envs.reset(seed=0)
    t = time.perf_counter()
    for _ in range(steps):
        envs.step(policy.act(envs))
    return steps * envs.num_envs, time.perf_counter() - t


def import_pysocialforce(where: pathlib.Path) -> Any:
    """``import pysocialforce``, undoing what its import does to the process: it opens a
    ``file.log`` in the current directory (so the import runs in ``where``) and sets the root
    logger to DEBUG with its own handlers (numba then logs every compile step)."""
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    cwd = os.getcwd()
    os.chdir(where)
    try:
        import pysocialforce
    finally:
        os.chdir(cwd)
        for h in [h for h in root.handlers if h not in handlers]:
            root.removeHandler(h)
            h.close()
        root.setLevel(level)
    return pysocialforce


def sfm_scene(
    n: int = 20,
) -> tuple[npt.NDArray[np.float64], list[list[int]], list[tuple[float, float, float, float]]]:
    """The bench's crowd: ``n`` agents crossing a 4.5 m circle (toward the point 3.44 rad
    round) at 0.8 + 0.02·i m/s in a 12 m box of four walls, two groups: the scene of
    ``cargo bench -p herd-sim``'s ``extended_sfm_20_agents_100_steps``."""
    a = 2 * np.pi * np.arange(n) / n
    pos = 4.5 * np.column_stack([np.cos(a), np.sin(a)])
    goal = 4.5 * np.column_stack([np.cos(a + 3.44), np.sin(a + 3.44)])
    d = goal - pos
    vel = d * ((0.8 + 0.02 * np.arange(n)) / np.hypot(d[:, 0], d[:, 1]))[:, None]
    state: npt.NDArray[np.float64] = np.column_stack([pos, vel, goal, np.full(n, 0.5)])
    walls = [(-6.0, 6.0, -6.0, -6.0), (-6.0, 6.0, 6.0, 6.0), (-6.0, -6.0, -6.0, 6.0), (6.0, 6.0, -6.0, 6.0)]
    return state, [[0, 1, 2], [3, 4]], walls


def sfm_rates(n: int, steps: int, reps: int) -> tuple[float, float]:
    """Best steps/s of ``reps`` alternating runs of herd's rollout (20 rollouts of ``steps``
    steps) and pysocialforce's ``Simulator.step`` (``steps`` steps) on :func:`sfm_scene`."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        psf = import_pysocialforce(pathlib.Path(tmp))
    state, groups, walls = sfm_scene(n)
    herd_best = psf_best = 0.0
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(20):
            crowd.rollout("extended_sfm", state, steps, groups=groups, obstacles=walls)
        herd_best = max(herd_best, 20 * steps / (time.perf_counter() - t))
        sim = psf.Simulator(state.copy(), groups=groups, obstacles=walls)
        with np.errstate(divide="ignore", invalid="ignore"):
            sim.step()  # the JIT compile, on the first run
            sim = psf.Simulator(state.copy(), groups=groups, obstacles=walls)
            t = time.perf_counter()
            sim.step(steps)
        psf_best = max(psf_best, steps / (time.perf_counter() - t))
    return herd_best, psf_best


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(prog="python -m herd.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=200_000, help="single-env steps per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--policy", default="results/table1/rl-her-cl-seed0", help="run folder for the Policy.act row ('' to skip)"
    )
    ap.add_argument(
        "--scenarios",
        nargs="*",
        default=["height"],
        help="built-in scenarios with a vector-env row each (HEIGHT's world by default)",
    )
    ap.add_argument("--sfm-agents", type=int, default=20, help="agents of the extended SFM row")
    ap.add_argument("--sfm-steps", type=int, default=100, help="steps of the extended SFM row's rollouts")
    ap.add_argument("--sfm-only", action="store_true", help="run only the extended SFM table")
    ap.add_argument("--json", type=pathlib.Path, help="also write the figures to this file")
    args = ap.parse_args(argv)
    out: dict[str, Any] = {}
    if not args.sfm_only:
        out["rows"] = env_rows(args)
    herd_rate, psf_rate = sfm_rates(args.sfm_agents, args.sfm_steps, args.repeats)
    print()
    print("| extended social force | herd.crowd.rollout steps/s | pysocialforce steps/s | herd / pysocialforce |")
    print("|---|---|---|---|")
    ratio = herd_rate / psf_rate
    print(f"| {args.sfm_agents} agents, 2 groups, 4 walls | {herd_rate:,.0f} | {psf_rate:,.0f} | {ratio:,.0f}× |")
    out["extended_sfm"] = {
        "agents": args.sfm_agents,
        "herd_steps_per_s": herd_rate,
        "pysocialforce_steps_per_s": psf_rate,
    }
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return out


def _scenario_rates(
    scenario: str, n: int, steps: int
) -> tuple[Callable[[], tuple[int, float]], Callable[[], float]]:
    """The vector env of ``n`` worlds of ``scenario`` from Python, and the same steps in Rust."""
    envs = CrowdNavVectorEnv(num_envs=n, scenario=scenario)
    space = envs.options.action_space or "paper"
    env_json = envs.options.env_json
    return (lambda: _vector(envs, steps)), (lambda: _herd.rust_step_rate(env_json, n, steps, space))


def env_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The env table (printed) and its rows."""
    n, steps, reps = args.num_envs, args.steps, args.repeats
    env_json = _herd.default_env()
    vec_steps = max(1, steps // n)
    rows: list[tuple[str, float, float, tuple[float, float]]] = []

    def pair(python: Callable[[], tuple[int, float]], rust: Callable[[], float]) -> tuple[float, float]:
        """Best rates of ``reps`` alternating runs of each (the machine's speed drifts)."""
        py_best = rs_best = 0.0
        for _ in range(reps):
            rs_best = max(rs_best, rust())
            count, seconds = python()
            py_best = max(py_best, count / seconds)
        return py_best, rs_best

    def rust_steps(num_envs: int, batches: int) -> Callable[[], float]:
        return lambda: _herd.rust_step_rate(env_json, num_envs, batches)

    single = pair(lambda: _single(gym.make("herd/CrowdNav-v0"), steps), rust_steps(1, steps))
    rows.append(("gymnasium.make single env", *single, CROWDNAV_STEPS_PER_S))
    raw = pair(lambda: _single(CrowdNavEnv(), steps), rust_steps(1, steps))
    rows.append(("raw single env (herd.CrowdNavEnv)", *raw, CROWDNAV_STEPS_PER_S))
    vec = pair(lambda: _vector(CrowdNavVectorEnv(num_envs=n), vec_steps), rust_steps(n, vec_steps))
    rows.append((f"vector env, {n} worlds", *vec, CROWDNAV_STEPS_PER_S))
    for scenario in args.scenarios:
        world = pair(*_scenario_rates(scenario, n, vec_steps))
        anchor = SCENARIO_ANCHORS.get(scenario, CROWDNAV_STEPS_PER_S)
        rows.append((f"vector env, {n} worlds of {scenario}", *world, anchor))
    if args.policy:
        policy = Policy.load(args.policy)
        envs = CrowdNavVectorEnv(num_envs=n, **policy.env_options())
        policy_steps = max(1, 20_000 // n)
        acting = pair(
            lambda: _policy(policy, envs, policy_steps), lambda: _herd.rust_policy_rate(policy._p, n, policy_steps)
        )
        name = f"Policy.act + step, {n} worlds ({policy.kind}; decisions/s)"
        rows.append((name, *acting, CROWDNAV_SARL_DECISIONS_PER_S))
    print("| what | steps/s from Python | Rust-only steps/s | Python / Rust | × CrowdNav |")
    print("|---|---|---|---|---|")
    for name, py, rs, (slow, fast) in rows:
        lo, hi = py / fast, py / slow
        times = f"{lo:,.0f}×" if round(lo) == round(hi) else f"{lo:,.0f}–{hi:,.0f}×"
        print(f"| {name} | {py:,.0f} | {rs:,.0f} | {py / rs:.0%} | {times} |")
    return [{"what": a, "python_steps_per_s": b, "rust_steps_per_s": c} for a, b, c, _ in rows]


if __name__ == "__main__":
    main()
