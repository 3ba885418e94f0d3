"""Pickling (the robot rebuilt from its state: the same next stroke) and vectorized envs
(SyncVectorEnv, AsyncVectorEnv's worker processes)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

pytestmark = [pytest.mark.needs("gymnasium", "gym"), pytest.mark.needs("mujoco", "gym")]

IDS = ("onearm/Crawler-v2", "onearm/CrawlerGoal-v1")


def _same(a, b) -> bool:
    """Observations, rewards and infos equal exactly (NaN equal to NaN)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_round_trip_makes_the_same_next_strokes(env_id):
    import gymnasium as gym

    import onearm  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=7)
    env.step(np.array([0.6, 0.9], dtype=np.float32))  # a robot that has moved and drawn noise
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    actions = [np.array(a, dtype=np.float32) for a in ([0.7, 0.95], [0.2, -0.4])]
    # then the generator goes on alike: the next episode's request and noise
    expected = [env.step(a) for a in actions] + [env.reset()]
    for other in copies:
        assert other.unwrapped.robot is not env.unwrapped.robot
        assert _same([other.step(a) for a in actions] + [other.reset()], expected)
        other.close()
    env.close()


def test_pickle_before_reset_and_with_frames_pending(monkeypatch):
    from onearm.env import OnearmCrawlerGoalEnv

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    pytest.importorskip("matplotlib")
    fresh = OnearmCrawlerGoalEnv()
    other = pickle.loads(pickle.dumps(fresh))
    assert _same(other.reset(seed=1), fresh.reset(seed=1))
    env = OnearmCrawlerGoalEnv(render_mode="rgb_array_list", width=64, height=48, render_fps=5)
    env.reset(seed=0)
    env.step(np.array([0.8, 0.9], dtype=np.float32))
    other = pickle.loads(pickle.dumps(env))
    assert len(other.render()) == len(env.render()) > 2
    other.step(np.array([0.8, 0.9], dtype=np.float32))
    assert len(other.render()) > 2  # the rebuilt robot still sends its frames
    env.close()
    other.close()


def test_sync_vector_env():
    import gymnasium as gym

    import onearm  # noqa: F401

    envs = gym.vector.SyncVectorEnv([lambda: gym.make("onearm/CrawlerGoal-v1")] * 3)
    obs, info = envs.reset(seed=0)
    assert obs["desired_goal"].shape == (3, 2) and len(set(obs["desired_goal"][:, 0])) == 3
    actions = np.array([[0.5, 0.8], [0.7, 0.9], [-1.0, -1.0]], dtype=np.float32)
    obs, reward, term, trunc, info = envs.step(actions)
    assert reward.shape == (3,) and np.all(reward <= 0) and not term.any() and not trunc.any()
    assert envs.observation_space.contains(obs)
    assert info["dx_cm"][1] > info["dx_cm"][0] > info["dx_cm"][2]  # the longer stroke
    envs.close()


def test_async_vector_env():
    import gymnasium as gym

    import onearm  # noqa: F401

    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("onearm/Crawler-v2")] * 2)
    try:
        envs.reset(seed=3)
        obs, reward, *_ = envs.step(np.array([[0.7, 0.9], [0.7, 0.9]], dtype=np.float32))
        assert obs.shape == (2, 5) and np.all(reward > 2.0)  # both made a 3+ cm stroke
    finally:
        envs.close()
