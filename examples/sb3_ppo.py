"""Stable-Baselines3's PPO on herd/CrowdNav-v0, through herd's native vector env, then tested
on CrowdNav's 500 test cases with herd's metrics. Not part of CI (torch is several GB):

    python -m venv .venv-sb3 && .venv-sb3/bin/pip install "./crates/py[sb3]"
    .venv-sb3/bin/python examples/sb3_ppo.py --timesteps 500000

PPO learns from SARL's robot-centric rows (a flat vector, no attention) with the shaped
reward of the paper's eq. 6; it is a baseline of what a generic RL library reaches, not the
paper's method (`herd train configs/rl-her-cl.toml`).
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

import herd
from herd.sb3 import CrowdNavSB3VecEnv


def evaluate(model: PPO, episodes: int, options: dict) -> dict:
    env = gym.make("herd/CrowdNav-v0", **options)
    summaries = []
    for k in range(episodes):
        obs, _ = env.reset(options={"phase": "test", "case": k})
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(int(action))
            if term or trunc:
                summaries.append(info["herd"])
                break
    return herd.metrics(summaries)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timesteps", type=int, default=500_000)
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--humans", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/sb3-ppo")
    args = ap.parse_args()
    torch.set_num_threads(1)
    options = {"humans": args.humans, "reward_shaping": True}
    venv = CrowdNavSB3VecEnv(num_envs=args.num_envs, seed=args.seed, **options)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=512, gamma=0.99, seed=args.seed, verbose=0)
    t = time.time()
    model.learn(total_timesteps=args.timesteps)
    train_s = time.time() - t
    model.save(args.out)
    m = evaluate(model, 500, {"humans": args.humans})
    report = {"timesteps": args.timesteps, "train_seconds": train_s, "test": m}
    print(json.dumps(report, indent=1))
    with open(args.out + ".json", "w") as f:
        json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
