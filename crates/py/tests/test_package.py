"""The package as a whole: optional dependencies stay optional, the GIL is released."""

from __future__ import annotations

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
