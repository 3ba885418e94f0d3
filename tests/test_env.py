"""The Gymnasium env: registration on import onearm, check_env, seeding, reward terms,
constructor arguments, an unmeasurable stroke, rendering."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.needs("gymnasium", "sim"), pytest.mark.needs("mujoco", "sim")]


def make_env(**kw):
    from onearm.env import OnearmCrawlerEnv

    return OnearmCrawlerEnv(**kw)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = make_env()
    check_env(env, skip_render_check=True)
    env.close()
    env = make_env(render_mode="rgb_array", width=160, height=120)
    check_env(env)  # with the render check (matplotlib here unless MUJOCO_GL is set)
    env.close()


def test_import_onearm_registers_cheaply():
    code = ("import importlib.util, sys, onearm\n"
            "assert importlib.util.find_spec('gymnasium')  # a lookup imports nothing\n"
            "assert 'gymnasium' not in sys.modules\n"
            "import gymnasium\n"
            "spec = gymnasium.spec('onearm/Crawler-v1')\n"
            "assert spec.entry_point == 'onearm.env:OnearmCrawlerEnv'\n"
            "assert 'mujoco' not in sys.modules and 'onearm.env' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # gymnasium first, onearm second: registered at once
    code = "import gymnasium, onearm; gymnasium.spec('onearm/Crawler-v1')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_make_registered_with_time_limit():
    import gymnasium as gym

    import onearm  # noqa: F401  (registers onearm/Crawler-v1)

    env = gym.make("onearm/Crawler-v1")
    assert env.spec.max_episode_steps == 50
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["limits_deg"] == [[0.0, 180.0], [0.0, 180.0]] and len(info["home_deg"]) == 2
    env.close()


def test_same_seed_same_trajectory():
    def run(seed):
        env = make_env()
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [env.step(env.action_space.sample())[:2] for _ in range(3)]
        env.close()
        return [(o.tolist(), r) for o, r in out]

    assert run(5) == run(5)


def test_reward_is_measured_forward_motion_with_terms_in_info():
    env = make_env()
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.array([150 / 180, 165 / 180], dtype=np.float32))
    assert r == pytest.approx(info["reward_forward"] + info["reward_heading"])
    assert info["true_dx_cm"] > 3.0 and info["reward_forward"] > 2.0 and info["measured"]
    assert not term and not trunc


def test_constructor_arguments_reach_the_robot():
    from onearm.robots.sim.physics import model_path

    env = make_env(xml_path=model_path(), imu={"sample_hz": 250.0, "gyro_range_dps": 1000},
                   stroke={"rest_start_s": 0.2})
    env.reset(seed=0)
    assert env.robot.imu.config.sample_hz == 250.0 and env.robot.imu.config.gyro_range_dps == 1000
    assert env.robot.gait.rest_start_s == 0.2
    env.close()
    from onearm.errors import BadInput

    with pytest.raises(BadInput, match="unknown field 'rate'"):
        make_env(imu={"rate": 250})


def test_unmeasurable_stroke_stays_in_the_observation_space():
    # judged right after the arm's return move, while the arm still swings back
    env = make_env(stroke={"settle_s": 0.0, "settle_end_s": 0.0, "rest_end_s": 0.05,
                           "max_settle_s": 0.05})
    env.reset(seed=0)
    obs, r, _, _, info = env.step(np.array([170 / 180, 60 / 180], dtype=np.float32))
    assert not info["measured"] and np.isnan(info["dx_cm"]) and np.isfinite(info["true_dx_cm"])
    assert env.observation_space.contains(obs) and obs[:3].tolist() == [0.0, 0.0, 0.0]
    assert r == 0.0
    env.close()


def test_matplotlib_fallback_render(monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)  # as when no OpenGL context exists
    env = make_env(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    env.close()


def test_mujoco_renderer_headless():
    """Gymnasium's MujocoRenderer through EGL (skipped where EGL cannot make a context)."""
    code = ("from onearm.env import OnearmCrawlerEnv\n"
            "env = OnearmCrawlerEnv(render_mode='rgb_array', width=160, height=120)\n"
            "env.reset(seed=0)\n"
            "a = env.render()\n"
            "env.step([0.8, 0.9])\n"
            "b = env.render()\n"
            "assert type(env._renderer).__name__ == 'MujocoRenderer'\n"
            "assert a.shape == (120, 160, 3) and a.dtype.name == 'uint8' and (a != b).any()\n"
            "env.close()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "MUJOCO_GL": "egl"}, timeout=300)
    if r.returncode != 0 and ("EGL" in r.stderr or "OpenGL" in r.stderr):
        pytest.skip(f"no EGL context here: {r.stderr.strip().splitlines()[-1]}")
    assert r.returncode == 0, r.stderr
