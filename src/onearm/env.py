"""Gymnasium environment of the simulated robot: one step = one stroke.

Usage::

    import gymnasium, onearm.env          # importing onearm.env registers the id
    env = gymnasium.make("onearm/Crawler-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Action: the two servo angles of one stroke, normalized to [0, 1] over the model's servo
range (``limits_deg`` from ``ctrlrange``/``jnt_range``; 0 -> lowest angle, 1 -> highest).
Observation (float32, 5): last stroke's measured dx_cm, dy_cm, dheading_deg (IMU estimate)
and the last commanded angles normalized to [0, 1].
Reward: measured forward displacement dx_cm minus ``heading_cost`` * |dheading_deg|;
both terms and the ground truth are in ``info``. The episode never terminates; it is
truncated after ``max_episode_steps`` (registration: 50 strokes).
Rendering (``rgb_array``): MuJoCo's offscreen renderer when an OpenGL backend works
(set ``MUJOCO_GL=egl`` or ``osmesa`` before Python starts; egl works headless here,
osmesa needs PyOpenGL's OSMesa), otherwise a matplotlib top + side view drawn from
the robot's state.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from onearm.errors import require

ENV_ID = "onearm/Crawler-v0"


def register() -> None:
    """Register ``onearm/Crawler-v0`` with Gymnasium (idempotent)."""
    gym = require("gymnasium", "sim")
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="onearm.env:OnearmCrawlerEnv",
                     max_episode_steps=50)


def _env_base():
    return require("gymnasium", "sim").Env


class OnearmCrawlerEnv(_env_base()):
    """See module doc. ``heading_cost``: reward cm lost per degree of heading change."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, heading_cost: float = 0.1,
                 width: int = 320, height: int = 240):
        from gymnasium import spaces

        from onearm.robots.sim.robot import SimRobot

        self.render_mode = render_mode
        self.heading_cost = float(heading_cost)
        self.width, self.height = int(width), int(height)
        self._SimRobot = SimRobot
        self.robot = SimRobot(seed=0, trace=False)
        self.limits_deg = self.robot.limits_deg.copy()
        self.action_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        hi = np.array([50.0, 50.0, 180.0, 1.0, 1.0], dtype=np.float32)
        lo = np.array([-50.0, -50.0, -180.0, 0.0, 0.0], dtype=np.float32)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self._last = np.zeros(5, dtype=np.float32)
        self._renderer = None
        self._render_backend: str | None = None

    def _angles(self, action) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=float).reshape(2), 0.0, 1.0)
        lo, hi = self.limits_deg[:, 0], self.limits_deg[:, 1]
        return lo + (hi - lo) * a

    def _obs(self, o, action01) -> np.ndarray:
        v = np.array([o.dx_cm, o.dy_cm, o.dheading_deg, *action01], dtype=np.float64)
        return np.clip(v, self.observation_space.low, self.observation_space.high).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # the robot's sensor noise comes from the env's seeded generator
        self.robot = self._SimRobot(rng=self.np_random, trace=False)
        home01 = (self.robot.physics.home_deg - self.limits_deg[:, 0]) / np.ptp(self.limits_deg, axis=1)
        self._last = np.array([0.0, 0.0, 0.0, *home01], dtype=np.float32)
        return self._last.copy(), {}

    def step(self, action):
        a01 = np.clip(np.asarray(action, dtype=float).reshape(2), 0.0, 1.0)
        o = self.robot.perform(self._angles(a01))
        forward = float(o.dx_cm)
        turn = -self.heading_cost * abs(float(o.dheading_deg))
        reward = forward + turn
        self._last = self._obs(o, a01)
        info = {"reward_forward": forward, "reward_heading": turn,
                "angles_deg": o.angles_deg.tolist(),
                "dx_cm": o.dx_cm, "dy_cm": o.dy_cm, "dheading_deg": o.dheading_deg,
                "true_dx_cm": o.true_dx_cm, "true_dy_cm": o.true_dy_cm,
                "true_dheading_deg": o.true_dheading_deg, "duration_s": o.duration_s}
        return self._last.copy(), float(reward), False, False, info

    # -- rendering ----------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._render_backend is None:
            self._render_backend = "matplotlib"
            # GLFW (MuJoCo's default) aborts the process without a display, so the
            # offscreen renderer is used only when a headless backend was chosen.
            if os.environ.get("MUJOCO_GL", "").lower() not in ("egl", "osmesa"):
                return self._render_matplotlib()
            try:
                import mujoco

                self._renderer = mujoco.Renderer(self.robot.physics.model, self.height, self.width)
                self._render_backend = "mujoco"
            except Exception:  # no OpenGL context here: fall back to a 2D drawing
                self._renderer = None
        if self._render_backend == "mujoco":
            return self._render_mujoco()
        return self._render_matplotlib()

    def _render_mujoco(self) -> np.ndarray:
        import mujoco

        ph = self.robot.physics
        cam = mujoco.MjvCamera()
        cam.lookat[:] = [ph.data.qpos[0] + 0.05, ph.data.qpos[1], 0.05]
        cam.distance, cam.azimuth, cam.elevation = 0.6, 120.0, -25.0
        self._renderer.update_scene(ph.data, camera=cam)
        return self._renderer.render().copy()

    def _render_matplotlib(self) -> np.ndarray:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        ph = self.robot.physics
        x, y, yaw = ph.chassis_pose()
        p = ph.points()
        fig = Figure(figsize=(self.width / 80, self.height / 80), dpi=80)
        FigureCanvasAgg(fig)
        top, side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        c, s = np.cos(yaw), np.sin(yaw)
        box = np.array([[-0.08, -0.05], [0.08, -0.05], [0.08, 0.05], [-0.08, 0.05], [-0.08, -0.05]])
        top.plot(x + c * box[:, 0] - s * box[:, 1], y + s * box[:, 0] + c * box[:, 1], "k-")
        for ax, i in ((top, 1), (side, 2)):
            pts = np.array([p["shoulder"], p["elbow"], p["tip"]])
            ax.plot(pts[:, 0], pts[:, i], "o-", color="tab:red")
            ax.set_aspect("equal")
            ax.set_xlim(x - 0.15, x + 0.3)
        top.set_ylim(y - 0.2, y + 0.2)
        side.plot([x - 0.15, x + 0.3], [0, 0], "k-")
        side.plot([x - 0.08, x + 0.08], [ph.data.qpos[2]] * 2, "k-", lw=4)
        side.set_ylim(-0.02, 0.25)
        top.set_title("top"); side.set_title("side")
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        return img

    def close(self):
        if self._renderer is not None:
            try:
                self._renderer.close()
            except Exception:
                pass
            self._renderer = None
        self.robot.close()


register()
