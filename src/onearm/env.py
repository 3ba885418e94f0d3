"""Gymnasium environment of the simulated robot: one step = one stroke.

Usage::

    import gymnasium, onearm               # importing onearm registers the id
    env = gymnasium.make("onearm/Crawler-v1", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Action: the two servo angles of one stroke, normalized to [0, 1] over the model's servo
range (``limits_deg`` from ``ctrlrange``/``jnt_range``; 0 -> lowest angle, 1 -> highest).

Observation (float32, 5): last stroke's measured dx_cm, dy_cm, dheading_deg (the IMU
estimate, clipped to +-50 cm and +-180 deg) and the last commanded angles normalized to
[0, 1]. A stroke the IMU cannot measure (the robot still rocking when the stroke must
end: the estimate is NaN) observes 0, 0, 0 for the motion, earns reward 0, and says so
in ``info["measured"] = False``; the observation always lies in the observation space.

Reward: measured forward displacement dx_cm minus ``heading_cost`` * |dheading_deg|;
both terms and the ground truth are in ``info``. The episode never terminates; it is
truncated after ``max_episode_steps`` (registration: 50 strokes).

Constructor arguments: ``xml_path`` (the MuJoCo model file; default the packaged
``assets/onearm.xml``), ``imu`` (:class:`~onearm.sensing.mpu6050_spec.MPU6050Config` or a
dict of its fields: range, rate, noise), ``stroke`` (:class:`~onearm.robots.stroke.Stroke`
or a dict of its timing fields, seconds), ``heading_cost``, ``render_mode``, ``width`` and
``height`` (pixels).

Rendering (``rgb_array``): Gymnasium's ``MujocoRenderer`` (an offscreen MuJoCo camera)
when OpenGL can work: ``MUJOCO_GL=egl`` or ``osmesa`` set before Python starts, or a
display; otherwise a matplotlib top + side view drawn from the robot's state (GLFW, MuJoCo's
default, aborts the process without a display).

Registration: ``import onearm`` registers ``onearm/Crawler-v1`` with Gymnasium by its
entry-point string (this module, and MuJoCo, are imported only by ``gymnasium.make``).

Version history:
    v1: constructor arguments for the model file, the IMU and the stroke; ``reset``
        returns an info dict (``limits_deg``, ``home_deg``); an unmeasurable stroke
        observes zero motion with ``info["measured"] = False`` (v0 returned NaN, outside
        the observation space); rendering through Gymnasium's ``MujocoRenderer``.
    v0: the first version (registered by ``import onearm.env``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np

from onearm import GYM_ENV_ID, register_gymnasium
from onearm.errors import BadInput, require
from onearm.robots.stroke import Stroke
from onearm.sensing.mpu6050_spec import MPU6050Config

ENV_ID = GYM_ENV_ID


def register() -> None:
    """Register ``onearm/Crawler-v1`` with Gymnasium (idempotent; ``import onearm`` does
    it already when Gymnasium is imported)."""
    register_gymnasium(require("gymnasium", "sim"))


def _typed(value, cls, what: str):
    if value is None or isinstance(value, cls):
        return value
    if isinstance(value, dict):
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise BadInput(f"{what}: unknown field {unknown[0]!r}: use {', '.join(sorted(names))}")
        return cls(**value)
    raise BadInput(f"{what} {value!r} is invalid: give a {cls.__name__} or a dict of its fields")


class OnearmCrawlerEnv(require("gymnasium", "sim").Env):
    """See the module docstring. ``heading_cost``: reward cm lost per degree of heading
    change."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, heading_cost: float = 0.1,
                 width: int = 320, height: int = 240, xml_path: str | None = None,
                 imu: MPU6050Config | dict[str, Any] | None = None,
                 stroke: Stroke | dict[str, Any] | None = None):
        from gymnasium import spaces

        from onearm.robots.sim.robot import SimRobot

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BadInput(f"render_mode {render_mode!r} is unknown: use rgb_array or None")
        self.render_mode = render_mode
        self.heading_cost = float(heading_cost)
        self.width, self.height = int(width), int(height)
        self.xml_path = xml_path
        self.imu_config = _typed(imu, MPU6050Config, "imu")
        self.stroke = _typed(stroke, Stroke, "stroke")
        self._SimRobot = SimRobot
        self.robot = self._make_robot(np.random.default_rng(0))
        self.limits_deg = self.robot.limits_deg.copy()
        self.action_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        hi = np.array([50.0, 50.0, 180.0, 1.0, 1.0], dtype=np.float32)
        lo = np.array([-50.0, -50.0, -180.0, 0.0, 0.0], dtype=np.float32)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self._last = np.zeros(5, dtype=np.float32)
        self._renderer = None

    def _make_robot(self, rng):
        return self._SimRobot(rng=rng, imu=self.imu_config, gait=self.stroke, trace=False,
                              xml_path=self.xml_path)

    def _angles(self, a01: np.ndarray) -> np.ndarray:
        lo, hi = self.limits_deg[:, 0], self.limits_deg[:, 1]
        return lo + (hi - lo) * a01

    def _obs(self, motion, action01) -> np.ndarray:
        v = np.array([*motion, *action01], dtype=np.float64)
        return np.clip(v, self.observation_space.low, self.observation_space.high).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.robot.close()
        # the robot's sensor noise comes from the env's seeded generator
        self.robot = self._make_robot(self.np_random)
        home_deg = self.robot.physics.home_deg
        home01 = (home_deg - self.limits_deg[:, 0]) / np.ptp(self.limits_deg, axis=1)
        self._last = self._obs((0.0, 0.0, 0.0), home01)
        info = {"limits_deg": self.limits_deg.tolist(), "home_deg": home_deg.tolist()}
        return self._last.copy(), info

    def step(self, action):
        a01 = np.clip(np.asarray(action, dtype=float).reshape(2), 0.0, 1.0)
        o = self.robot.perform(self._angles(a01))
        measured = all(math.isfinite(v) for v in (o.dx_cm, o.dy_cm, o.dheading_deg))
        forward = float(o.dx_cm) if measured else 0.0
        turn = -self.heading_cost * abs(float(o.dheading_deg)) if measured else 0.0
        motion = (o.dx_cm, o.dy_cm, o.dheading_deg) if measured else (0.0, 0.0, 0.0)
        self._last = self._obs(motion, a01)
        info = {"measured": measured, "reward_forward": forward, "reward_heading": turn,
                "angles_deg": o.angles_deg.tolist(),
                "dx_cm": o.dx_cm, "dy_cm": o.dy_cm, "dheading_deg": o.dheading_deg,
                "true_dx_cm": o.true_dx_cm, "true_dy_cm": o.true_dy_cm,
                "true_dheading_deg": o.true_dheading_deg, "duration_s": o.duration_s}
        return self._last.copy(), forward + turn, False, False, info

    # -- rendering ----------------------------------------------------------------
    @staticmethod
    def opengl_available() -> bool:
        """Whether MuJoCo can render here: a headless GL backend chosen, or a display."""
        gl = os.environ.get("MUJOCO_GL", "").lower()
        return gl in ("egl", "osmesa") or (gl in ("", "glfw") and bool(os.environ.get("DISPLAY")))

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if not self.opengl_available():
            return self._render_matplotlib()
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            ph = self.robot.physics
            self._renderer = MujocoRenderer(
                ph.model, ph.data, default_cam_config={"distance": 0.6, "azimuth": 120.0,
                                                       "elevation": -25.0},
                width=self.width, height=self.height)
        ph = self.robot.physics
        lookat = [float(ph.data.qpos[0]) + 0.05, float(ph.data.qpos[1]), 0.05]  # the chassis
        self._renderer.default_cam_config["lookat"] = lookat  # the camera when first made
        if getattr(self._renderer, "viewer", None) is not None:
            self._renderer.viewer.cam.lookat[:] = lookat  # then following the robot
        return self._renderer.render(self.render_mode)

    def _render_matplotlib(self) -> np.ndarray:
        require("matplotlib", "plots")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from onearm.robots.pose import compose

        ph = self.robot.physics
        x, y, yaw = ph.chassis_pose()
        p = ph.points()
        fig = Figure(figsize=(self.width / 80, self.height / 80), dpi=80)
        FigureCanvasAgg(fig)
        top, side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        box = [(-0.08, -0.05), (0.08, -0.05), (0.08, 0.05), (-0.08, 0.05), (-0.08, -0.05)]
        corners = np.array([compose((x, y, yaw), (bx, by, 0.0))[:2] for bx, by in box])
        top.plot(corners[:, 0], corners[:, 1], "k-")
        for ax, i in ((top, 1), (side, 2)):
            pts = np.array([p["shoulder"], p["elbow"], p["tip"]])
            ax.plot(pts[:, 0], pts[:, i], "o-", color="tab:red")
            ax.set_aspect("equal")
            ax.set_xlim(x - 0.15, x + 0.3)
        top.set_ylim(y - 0.2, y + 0.2)
        side.plot([x - 0.15, x + 0.3], [0, 0], "k-")
        side.plot([x - 0.08, x + 0.08], [ph.data.qpos[2]] * 2, "k-", lw=4)
        side.set_ylim(-0.02, 0.25)
        top.set_title("top")
        side.set_title("side")
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.robot.close()
