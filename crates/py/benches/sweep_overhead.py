"""Tune's overhead per trial: N quick runs through ``herd.sweep`` on a local Ray with one CPU
(so trials run one at a time, like the sequential baseline) against ``herd reproduce`` running
the same N runs in one process, on the same machine, one after the other.

    python crates/py/benches/sweep_overhead.py [--runs 6] [--episodes 40]

Needs the ``ray`` extra and the CLI built (``cargo build --release``). Prints both wall times,
the overhead per trial, and whether the two tables are equal.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import subprocess
import tempfile
import time

import ray

from herd import sweep as sw

ROOT = pathlib.Path(__file__).resolve().parents[3]
SETS = {"init_episodes": 50, "batches_per_episode": 20, "il_epochs": 1, "val_episodes": 20, "test_episodes": 50}


def _without_wall_times(md: pathlib.Path) -> list[str]:
    """The table's rows without their last column (each run's own wall time)."""
    return [line.rsplit("|", 2)[0] for line in md.read_text().splitlines() if line.startswith("|")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=40)
    args = ap.parse_args()
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="herd-sweep-bench-"))
    sets = [a for k, v in SETS.items() for a in ("--set", f"train.{k}={v}")]
    t = time.perf_counter()
    subprocess.run(
        [ROOT / "target/release/herd", "reproduce", "--seeds", str(args.runs), "--only", "rl",
         "--episodes", str(args.episodes), "--out", tmp / "seq", *sets],
        check=True, capture_output=True,
    )
    sequential = time.perf_counter() - t
    t = time.perf_counter()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    started = time.perf_counter() - t
    t = time.perf_counter()
    sw.sweep("table1", seeds=args.runs, storage=tmp, name="ray", recipes=["rl"], episodes=args.episodes, overrides={"train": SETS})
    through_ray = time.perf_counter() - t
    ray.shutdown()
    same = _without_wall_times(tmp / "seq/table1.md") == _without_wall_times(tmp / "ray/runs/table1.md")
    print(f"{args.runs} runs of {args.episodes} episodes, one at a time")
    print(f"herd reproduce (one process):        {sequential:7.2f} s")
    print(f"herd.sweep on Ray, 1 CPU:             {through_ray:7.2f} s (+ {started:.2f} s to start Ray)")
    print(f"Tune's overhead per trial:           {(through_ray - sequential) / args.runs:7.2f} s")
    print(f"same table (but for the wall-time column): {same}")
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
