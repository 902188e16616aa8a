"""The package as a whole: optional dependencies stay optional, the GIL is released."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np

import herd


def test_import_herd_imports_neither_ray_nor_stable_baselines3():
    code = "import sys, herd, gymnasium; gymnasium.make('herd/CrowdNav-v0'); print('ray' in sys.modules, 'stable_baselines3' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def _runs_during(work) -> int:
    """How often this thread ran while ``work`` was inside its call in another thread (a
    call that kept the GIL would leave it none of that time)."""
    span: list[float] = []

    def timed():
        span.append(time.perf_counter())
        work()
        span.append(time.perf_counter())

    t = threading.Thread(target=timed)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
    t.join()
    # Past the first and last switch intervals (5 ms), when either thread may hold the GIL.
    start, end = span[0] + 0.02, span[1] - 0.02
    assert end > start, "the call was too short to tell"
    return sum(start < x < end for x in ticks)


def test_training_and_stepping_release_the_gil(tmp_path):
    tiny = {"train": {"episodes": 6, "init_episodes": 6, "il_epochs": 1, "test_episodes": 20}}
    assert _runs_during(lambda: herd.train(tiny, out=tmp_path / "run")) > 1000
    envs = herd.CrowdNavVectorEnv(num_envs=65536)
    envs.reset(seed=0)
    actions = np.zeros(65536, dtype=np.int64)
    envs.step(actions)
    assert _runs_during(lambda: envs.step(actions)) > 100


def test_one_env_used_from_two_threads_says_envs_are_not_thread_safe():
    # World steps release the GIL, so a second thread can call into the same env while a long
    # step (65,536 worlds) is under way; it must get an error that says what to do.
    n = 65536
    envs = herd.CrowdNavVectorEnv(num_envs=n)
    envs.reset(seed=0)
    actions = np.zeros(n, dtype=np.int64)
    errors: list[Exception] = []

    def step():
        try:
            envs.step(actions)
        except Exception as e:  # noqa: BLE001 - every failure is inspected below
            errors.append(e)

    t = threading.Thread(target=step)
    t.start()
    while t.is_alive():
        step()
    t.join()
    assert errors, "the two threads never overlapped"
    for e in errors:
        assert isinstance(e, RuntimeError) and "not thread-safe" in str(e), repr(e)
        assert "CrowdNavVectorEnv" in str(e) and "borrowed" not in str(e)
    envs.step(actions)  # the env is still usable


def test_one_policy_used_from_two_threads_says_it_is_not_thread_safe(root):
    policy = herd.Policy.load(root / "results" / "table1" / "rl-her-cl-seed0")
    n = 4096
    envs = herd.CrowdNavVectorEnv(num_envs=n, **policy.env_options())
    envs.reset(seed=0)
    other = herd.CrowdNavEnv(**policy.env_options())
    other.reset(seed=1)
    errors: list[Exception] = []
    t = threading.Thread(target=lambda: policy.act(envs))
    t.start()
    while t.is_alive():
        try:
            policy.act(other)
            assert policy.kind == "sarl"  # plain properties never wait on a decision
        except Exception as e:  # noqa: BLE001
            errors.append(e)
    t.join()
    assert errors, "the two threads never overlapped"
    for e in errors:
        assert isinstance(e, RuntimeError) and "not thread-safe" in str(e) and "borrowed" not in str(e), repr(e)


def test_the_gymnasium_bound_is_the_version_the_code_needs(root):
    import re

    import gymnasium

    text = (root / "crates" / "py" / "pyproject.toml").read_text()
    lowest = re.search(r'"gymnasium>=([0-9.]+)', text)
    assert lowest, "pyproject.toml must bound gymnasium from below"
    version = tuple(int(x) for x in lowest.group(1).split("."))
    # herd imports gymnasium.vector.AutoresetMode, which Gymnasium 1.1 introduced.
    assert version >= (1, 1), f"gymnasium>={lowest.group(1)}: the code needs 1.1 (AutoresetMode)"
    # scripts/test's lowest-version step sets this: it must really run the lowest version.
    wanted = os.environ.get("HERD_LOWEST_GYMNASIUM")
    if wanted is not None:
        installed = tuple(int(x) for x in gymnasium.__version__.split("."))
        pad = (0,) * (3 - len(version))
        assert wanted == lowest.group(1) and installed == version + pad, gymnasium.__version__
