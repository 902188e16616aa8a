"""Gymnasium's standard wrappers on herd's envs: episode statistics, normalisation, flattening,
time limits and action clipping, on the single env and the vector env in every observation
mode (issue 18: ``RecordEpisodeStatistics`` crashed on the first episode herd ended, because
herd's summary sat under ``info["episode"]``, the key the wrapper reserves)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as vw

import herd

MODES = [
    {},
    {"obs": "rows"},
    {"obs": "dict"},
    {"continuous": True},
    {"obs": "rows", "continuous": True},
    {"obs": "dict", "continuous": True},
    {"kinematics": "unicycle", "continuous": True},
]


def _version(v: str) -> tuple[int, ...]:
    return tuple(int(x) for x in v.split(".")[:2])


def _ids(o: dict[str, Any]) -> str:
    return ",".join(f"{k}={v}" for k, v in o.items()) or "default"


class _RawRewards(gym.Wrapper):
    """Keeps the rewards herd returned, before any wrapper above changes them."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.rewards: list[float] = []

    def step(self, action):
        out = self.env.step(action)
        self.rewards.append(float(out[1]))
        return out


class _RawVectorRewards(gym.vector.VectorWrapper):
    """The vector env's rewards as herd returned them."""

    def __init__(self, env: gym.vector.VectorEnv) -> None:
        super().__init__(env)
        self.last: np.ndarray | None = None

    def step(self, actions):
        out = self.env.step(actions)
        self.last = np.array(out[1], dtype=np.float64)
        return out


def _single_stack(options: dict[str, Any]) -> tuple[gym.Env, _RawRewards]:
    env = gym.make("herd/CrowdNav-v0", **options)
    env = gym.wrappers.TimeLimit(env, max_episode_steps=1000)  # longer than herd's own limit
    raw = _RawRewards(env)
    env = gym.wrappers.RecordEpisodeStatistics(raw)
    env = gym.wrappers.FlattenObservation(env)
    if options.get("continuous"):
        env = gym.wrappers.ClipAction(env)
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.NormalizeReward(env)
    return env, raw


@pytest.mark.parametrize("options", MODES, ids=_ids)
def test_standard_wrappers_record_herds_returns_and_lengths_on_the_single_env(options):
    env, raw = _single_stack(options)
    env.action_space.seed(3)
    episodes = 0
    obs, _ = env.reset(seed=3)
    while episodes < 4:
        raw.rewards.clear()
        for steps in range(1, 1001):
            obs, _, term, trunc, info = env.step(env.action_space.sample())
            assert obs.ndim == 1 and np.all(np.isfinite(obs))
            if term or trunc:
                break
        assert "episode" in info and "herd" in info, "herd ends its own episodes"
        assert info["herd"]["steps"] == steps == len(raw.rewards)
        assert info["episode"]["l"] == info["herd"]["steps"]
        assert info["episode"]["r"] == pytest.approx(sum(raw.rewards), abs=1e-9)
        assert info["herd"]["outcome"] == info["event"]
        episodes += 1
        env.reset()


def test_time_limit_can_cut_an_episode_before_herd_ends_it():
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("herd/CrowdNav-v0", max_episode_steps=20))
    env.reset(options={"phase": "test", "case": 3})
    for t in range(1, 21):
        _, _, term, trunc, info = env.step(0)
    assert (t, term, trunc) == (20, False, True)
    assert info["episode"]["l"] == 20 and "herd" not in info
    _, info = env.reset(options={"phase": "test", "case": 3})
    assert info["case"] == 3


def _vector_stack(
    options: dict[str, Any], n: int, mode: AutoresetMode
) -> tuple[gym.vector.VectorEnv, _RawVectorRewards]:
    envs = gym.make_vec(
        "herd/CrowdNav-v0", num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **options
    )
    assert isinstance(envs, herd.CrowdNavVectorEnv)
    raw = _RawVectorRewards(envs)
    wrapped: gym.vector.VectorEnv = vw.RecordEpisodeStatistics(raw)
    # Gymnasium's vector observation wrappers refuse SAME_STEP (its final observations).
    if mode != AutoresetMode.SAME_STEP:
        wrapped = vw.FlattenObservation(wrapped)
    if options.get("continuous"):
        wrapped = vw.ClipAction(wrapped)
    if mode != AutoresetMode.SAME_STEP:
        wrapped = vw.NormalizeObservation(wrapped)
    wrapped = vw.NormalizeReward(wrapped)
    return wrapped, raw


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=lambda m: m.name)
@pytest.mark.parametrize("options", MODES, ids=_ids)
def test_standard_wrappers_record_herds_returns_and_lengths_on_the_vector_env(options, mode):
    if mode == AutoresetMode.SAME_STEP and _version(gym.__version__) < (1, 4):
        pytest.skip("gymnasium < 1.4's vector RecordEpisodeStatistics counts SAME_STEP as NEXT_STEP")
    n = 3
    envs, raw = _vector_stack(options, n, mode)
    envs.action_space.seed(4)
    obs, _ = envs.reset(seed=4)
    returns, lengths = np.zeros(n), np.zeros(n, dtype=np.int64)
    restarting = np.zeros(n, dtype=bool)  # NEXT_STEP: the step after an end resets the world
    ended = np.zeros(n, dtype=np.int64)
    for _ in range(2000):
        obs, _, term, trunc, info = envs.step(envs.action_space.sample())
        for o in obs.values() if isinstance(obs, dict) else [obs]:
            assert o.shape[0] == n and np.all(np.isfinite(o))
        playing = ~restarting
        returns[playing] += raw.last[playing]
        lengths[playing] += 1
        done = term | trunc
        if done.any():
            assert info["_episode"].tolist() == done.tolist() == info["_herd"].tolist()
            for i in np.flatnonzero(done):
                assert info["episode"]["l"][i] == info["herd"]["steps"][i] == lengths[i]
                assert info["episode"]["r"][i] == pytest.approx(returns[i], abs=1e-9)
            returns[done], lengths[done] = 0.0, 0
            ended += done
        restarting = done if mode == AutoresetMode.NEXT_STEP else np.zeros(n, dtype=bool)
        if (ended >= 2).all():
            break
    assert (ended >= 2).all(), f"every world should end two episodes, ended {ended.tolist()}"
