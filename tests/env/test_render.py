"""Rendering: ``rgb_array`` (the robot now), ``rgb_array_list`` (the frames of each stroke
while the simulator steps), RecordStrokeVideo writing them to a video, the matplotlib
fallback and MuJoCo's renderer headless."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytestmark = [pytest.mark.needs("gymnasium", "gym"), pytest.mark.needs("mujoco", "gym")]

SMALL = {"width": 64, "height": 48, "render_fps": 10}


@pytest.fixture
def no_opengl(monkeypatch):
    """As where no OpenGL context can be made: the matplotlib view (the test is cheap and
    the same on every machine)."""
    pytest.importorskip("matplotlib")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)


def test_rgb_array_list_holds_the_frames_of_each_stroke(no_opengl):
    from onearm.env import OnearmCrawlerEnv

    env = OnearmCrawlerEnv(render_mode="rgb_array_list", **SMALL)
    env.reset(seed=0)
    frames = env.render()
    assert len(frames) == 1 and frames[0].shape == (48, 64, 3) and frames[0].dtype == np.uint8
    assert env.render() == []  # render empties the list
    info = env.step(np.array([0.8, 0.9], dtype=np.float32))[4]
    info2 = env.step(np.array([0.6, 0.9], dtype=np.float32))[4]
    frames = env.render()
    # one frame every 1 / render_fps simulated seconds of both strokes
    expected = int(info["duration_s"] * 10 + 1e-6) + int(info2["duration_s"] * 10 + 1e-6)
    assert abs(len(frames) - expected) <= 2 and len(frames) >= 10
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    # the arm moves within a stroke: the frames are not all the home pose
    assert len({f.tobytes() for f in frames}) >= len(frames) // 2
    env.reset(seed=1)
    assert len(env.render()) == 1  # reset starts the list anew
    env.close()


def test_rgb_array_renders_the_robot_now_and_collects_nothing(no_opengl):
    from onearm.env import OnearmCrawlerEnv

    env = OnearmCrawlerEnv(render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    a = env.render()
    env.step(np.array([0.8, 0.9], dtype=np.float32))
    b = env.render()
    assert a.shape == (48, 64, 3) and a.dtype == np.uint8 and (a != b).any()  # it moved
    assert env._frames == [] and env.robot.on_step is None
    env.close()
    assert OnearmCrawlerEnv().render() is None


@pytest.mark.needs("moviepy", "gym")
def test_record_stroke_video_writes_every_frame(no_opengl, tmp_path):
    import gymnasium as gym
    import imageio_ffmpeg
    from gymnasium.wrappers import RecordVideo

    import onearm  # noqa: F401
    from onearm.env import RecordStrokeVideo

    strokes = 2
    env = RecordStrokeVideo(gym.make("onearm/CrawlerGoal-v1", render_mode="rgb_array_list",
                                     **SMALL), str(tmp_path / "ours"),
                            episode_trigger=lambda e: True)
    assert env.frames_per_sec == 10
    env.reset(seed=0)
    for _ in range(strokes):
        env.step(np.array([0.8, 0.9], dtype=np.float32))
    env.close()
    (video,) = list((tmp_path / "ours").glob("*.mp4"))
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert n > 5 * strokes and secs > 1.0  # many frames a stroke, at the robot's speed

    # Gymnasium's own RecordVideo keeps one frame per step, whatever the mode
    env = RecordVideo(gym.make("onearm/CrawlerGoal-v1", render_mode="rgb_array_list", **SMALL),
                      str(tmp_path / "gym"), episode_trigger=lambda e: True)
    env.reset(seed=0)
    for _ in range(strokes):
        env.step(np.array([0.8, 0.9], dtype=np.float32))
    env.close()
    (video,) = list((tmp_path / "gym").glob("*.mp4"))
    assert imageio_ffmpeg.count_frames_and_secs(str(video))[0] == 1 + strokes

    from onearm.errors import BadInput

    with pytest.raises(BadInput, match="needs render_mode='rgb_array_list', not 'rgb_array'"):
        RecordStrokeVideo(gym.make("onearm/Crawler-v2", render_mode="rgb_array", **SMALL),
                          str(tmp_path / "no"))


def test_mujoco_renderer_headless():
    """Gymnasium's MujocoRenderer through EGL, frames during a stroke included (skipped
    where EGL cannot make a context)."""
    code = ("from onearm.env import OnearmCrawlerEnv\n"
            "env = OnearmCrawlerEnv(render_mode='rgb_array', width=160, height=120)\n"
            "env.reset(seed=0)\n"
            "a = env.render()\n"
            "env.step([0.8, 0.9])\n"
            "b = env.render()\n"
            "assert type(env._renderer).__name__ == 'MujocoRenderer'\n"
            "assert a.shape == (120, 160, 3) and a.dtype.name == 'uint8' and (a != b).any()\n"
            "env.close()\n"
            "env = OnearmCrawlerEnv(render_mode='rgb_array_list', width=64, height=48,\n"
            "                       render_fps=5)\n"
            "env.reset(seed=0)\n"
            "env.step([0.8, 0.9])\n"
            "frames = env.render()\n"
            "assert len(frames) > 3 and len({f.tobytes() for f in frames}) > 2\n"
            "env.close()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "MUJOCO_GL": "egl"}, timeout=300)
    if r.returncode != 0 and ("EGL" in r.stderr or "OpenGL" in r.stderr):
        pytest.skip(f"no EGL context here: {r.stderr.strip().splitlines()[-1]}")
    assert r.returncode == 0, r.stderr
