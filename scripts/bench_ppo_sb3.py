"""Stable-Baselines3's PPO against herd's native PPO in the paper's world, steps per second
of training (rollouts, inference and updates together), one core, the same settings
(configs/ppo/paper.toml: 16 worlds x 256 steps, 10 epochs of 8 minibatches of 512, the MLP
64-64 tanh, the 9 actions, eq. 6's shaping), alternating the two `--repeats` times.

Run by scripts/bench-ppo-sb3 (which needs target/venv-torch with torch, stable-baselines3
and herd installed: scripts/bench-torch makes the venv; then
`target/venv-torch/bin/pip install stable-baselines3 ./crates/py`). Not part of CI.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time

import torch
from stable_baselines3 import PPO

from herd.sb3 import CrowdNavSB3VecEnv


def sb3_rate(steps: int, seed: int) -> float:
    venv = CrowdNavSB3VecEnv(num_envs=16, seed=seed, humans=5, reward_shaping=True)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=512, gamma=0.99, seed=seed, verbose=0)
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t)


def herd_rate(herd: str, steps: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "run")
        sets = [f"train.total_steps={steps}", "train.val_every=100000", "train.val_episodes=1",
                "train.test_episodes=1", "train.checkpoint_every=100000"]
        args = [herd, "train", "configs/ppo/paper.toml", "--out", out, "--progress-every", "1000"]
        for s in sets:
            args += ["--set", s]
        subprocess.run(args, check=True, capture_output=True)
        with open(os.path.join(out, "timing.csv")) as f:
            seconds = sum(float(line.split(",")[1]) for line in f.readlines()[1:])
        return (steps // 4096 * 4096) / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=204_800)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--herd", default="target/release/herd")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for r in range(args.repeats):
        rows.append((herd_rate(args.herd, args.steps), sb3_rate(args.steps, r)))
        print(f"repeat {r}: herd {rows[-1][0]:,.0f} steps/s, SB3 {rows[-1][1]:,.0f} steps/s")
    h = max(x for x, _ in rows)
    s = max(y for _, y in rows)
    print(f"best: herd {h:,.0f} steps/s, SB3 {s:,.0f} steps/s, herd / SB3 = {h / s:.2f}x")


if __name__ == "__main__":
    main()
