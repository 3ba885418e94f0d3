"""The Gymnasium env: registration, check_env, seeding, reward terms, rendering."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

import onearm.env  # noqa: E402,F401  (registers onearm/Crawler-v0)
from onearm.env import OnearmCrawlerEnv  # noqa: E402


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = OnearmCrawlerEnv()
    check_env(env, skip_render_check=True)
    env.close()


def test_make_registered_with_time_limit():
    env = gym.make("onearm/Crawler-v0")
    assert env.spec.max_episode_steps == 50
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_same_seed_same_trajectory():
    def run(seed):
        env = OnearmCrawlerEnv()
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [env.step(env.action_space.sample())[:2] for _ in range(3)]
        env.close()
        return [(o.tolist(), r) for o, r in out]

    assert run(5) == run(5)


def test_reward_is_measured_forward_motion_with_terms_in_info():
    env = OnearmCrawlerEnv()
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.array([150 / 180, 165 / 180], dtype=np.float32))
    assert r == pytest.approx(info["reward_forward"] + info["reward_heading"])
    assert info["true_dx_cm"] > 3.0 and info["reward_forward"] > 2.0
    assert not term and not trunc


def test_matplotlib_fallback_render():
    env = OnearmCrawlerEnv(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env._render_backend = "matplotlib"  # as when no OpenGL context exists
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    env.close()
