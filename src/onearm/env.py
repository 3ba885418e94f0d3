"""Gymnasium environments of the simulated robot: one step = one stroke.

Usage::

    import gymnasium, onearm               # importing onearm registers the ids
    env = gymnasium.make("onearm/CrawlerGoal-v1")          # crawl a requested stroke
    obs, info = env.reset(seed=0)                          # obs["desired_goal"]: the request
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Two environments share the robot, the action and the rendering:

``onearm/CrawlerGoal-v1`` (:class:`OnearmCrawlerGoalEnv`, 10 strokes an episode): the
goal-conditioned task. Each episode requests a stroke, ``desired_goal`` = (dx_cm,
dheading_deg), one the robot can make: by default the true motion of a stroke made at
reset on the robot just reset (then put back home), an action the robot's envelope
(:class:`Reachable`: a 15 deg grid of strokes, measured once per process, 169 strokes on
the nominal robot) puts at a point drawn from its reachable set, dx uniform over
``goal_dx_cm`` (default 1..8 cm) and the heading uniform over what the robot reaches at
that dx; drawn again while the stroke's dx falls outside ``goal_dx_cm`` (1.25 strokes a
reset on the nominal robot). So the requests follow the build: the default build, its
arm's plane turned 15 deg to the right, turns clockwise as it crawls, and its requests
with it (1..2 cm: -0.4..-2.3 deg, 7..8 cm: -4..-5.5 deg); the straight build
(``robot_config="straight"``) asks for nearly straight strokes. ``info["goal_action"]``
is the action that made the request (an open-loop reference: made again in the episode it
scores within 0.5 cm, the IMU's estimate against the truth). ``goal_dheading_deg=(low,
high)`` draws requests uniformly from ``goal_dx_cm`` x ``goal_dheading_deg`` instead, made
or not (v0's default was (0, 0): straight requests, about 7 % of which the default build
makes within 0.5 cm on a 15 deg grid); ``reset(options={"goal": [dx, dh]})`` sets it. The
reward is the measured error, negative: ``-hypot(dx - goal_dx, heading_weight * (dheading
- goal_dheading))`` in cm (``heading_weight``: cm per degree, default 1), so the best
action is the stroke that makes the request, inside the action box. The nominal robot's
longest stroke is about 10 cm (the shoulder near 165 deg, the elbow at 180 deg).
The observation is a Dict as Gymnasium-Robotics' goal environments have it (``observation``,
``achieved_goal``: the last stroke's measured (dx_cm, dheading_deg), ``desired_goal``), with
:meth:`~OnearmCrawlerGoalEnv.compute_reward` for hindsight relabelling; flatten it with
``gymnasium.wrappers.FlattenObservation`` for a Box. ``info["is_success"]``: the stroke
within ``tolerance_cm`` and ``tolerance_deg`` of the request (the episode goes on).

``onearm/Crawler-v2`` (:class:`OnearmCrawlerEnv`, 50 strokes an episode): the distance
objective. Reward: measured dx_cm minus ``heading_cost`` * |dheading_deg| (cm). Its best
action lies on the edge of the box, the elbow at its limit (about (0.83, 1), 10.3 cm and
-6.1 deg on the nominal robot of the default build; the corner (1, 1) itself makes
5.6 cm, the tip planted and thrown back): a check that an agent finds a single best stroke, not a control problem. Every
stroke starts from the home pose, so its reset observation is always the same and the
task is a bandit; the goal-conditioned env is the one with something to learn.

Action (both): Box(-1, 1, (2,), float32), the shoulder and elbow servo angles mapped
linearly onto each servo's range (``limits_deg`` from the model's ``ctrlrange``; -1 -> the
lowest angle, +1 -> the highest). A finite action outside the box is clipped to it; a
non-finite one (NaN, inf) raises :class:`~onearm.errors.BadInput` (a ``ValueError``)
naming it, and the robot does not move.

Observation ``observation`` part (both; the whole observation of Crawler-v2), float32, 5:
the last stroke's measured dx_cm, dy_cm, dheading_deg (the IMU estimate, clipped to +-50
cm and +-180 deg) and the last action (in [-1, 1]). A stroke the IMU cannot measure (the
robot still rocking when the stroke must end: the estimate is NaN) observes 0, 0, 0 for
the motion and says so in ``info["measured"] = False``; Crawler-v2 gives it reward 0, the
goal env scores it as no motion. No observation holds a NaN.

Constructor arguments (both): ``xml_path`` (the MuJoCo model file; default the packaged
``assets/onearm.xml``), ``robot_config`` (a sim robot config TOML, as ``onearm train
--robot-config``) and ``variant`` (0 = nominal, as ``--variant``), ``imu``
(:class:`~onearm.sensing.mpu6050_spec.MPU6050Config` or a dict of its fields), ``stroke``
(:class:`~onearm.robots.stroke.StrokeTiming` or a dict of its timing fields, seconds),
``render_mode``, ``render_fps`` (frames per simulated second), ``width`` and ``height``
(pixels).

Rendering: ``rgb_array``: :meth:`render` returns the robot now (after a stroke: home).
``rgb_array_list``: every frame of the strokes since the last ``render()``/``reset()``, at
``render_fps`` frames per simulated second while the simulator steps (the reset pose
first), so a video shows the arm move at its real speed. Gymnasium's ``RecordVideo`` keeps
one frame per step whatever the mode (its ``_capture_frame`` keeps the last of a list):
:class:`RecordStrokeVideo` is that wrapper keeping every frame; or pass
``env.render()`` to ``gymnasium.utils.save_video.save_video``. Frames come from
Gymnasium's ``MujocoRenderer`` (an offscreen MuJoCo camera) when OpenGL can work
(``MUJOCO_GL=egl`` or ``osmesa`` set before Python starts, or a display), otherwise from
a matplotlib top + side view of the robot's state (GLFW, MuJoCo's default, aborts the
process without a display). Videos need moviepy: ``pip install -e '.[gym]'``.

Pickling (``pickle``, ``copy.deepcopy``, sending an env to another process): the robot is
rebuilt from its saved state (physics, IMU biases, noise generator), so an unpickled env
makes the same next strokes as the original; an open renderer is not carried (made anew
on demand).

Registration: ``import onearm`` registers both ids with Gymnasium by their entry-point
strings (this module, and MuJoCo, are imported only by ``gymnasium.make``).

Version history:
    CrawlerGoal-v1: default requests the robot can make (above); v0 drew them from
        ``goal_dx_cm`` x ``goal_dheading_deg`` = (0, 0), straight requests the default
        build (from 2026-12-17) mostly cannot make. ``onearm/CrawlerGoal-v0`` is no longer
        registered: ``gymnasium.make`` of it says it is deprecated and names v1 (v0's
        requests: ``goal_dheading_deg=(0, 0)``). ``info["goal_action"]``.
    Crawler-v2, CrawlerGoal-v0: actions in [-1, 1] (v1: [0, 1]); the goal-conditioned
        env; ``rgb_array_list`` frames during each stroke; pickling; a non-finite action
        refused (v1 put NaN into the observation); ``robot_config`` and ``variant``.
        ``onearm/Crawler-v1`` is no longer registered: ``gymnasium.make`` of it says it
        is deprecated and names v2 (scale an old [0, 1] action ``a`` to ``2 a - 1``).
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

from onearm import register_gymnasium
from onearm.errors import BadInput, require
from onearm.robots.stroke import StrokeTiming
from onearm.sensing.mpu6050_spec import MPU6050Config

MOTION_LIMITS = (50.0, 50.0, 180.0)  # observed |dx_cm|, |dy_cm|, |dheading_deg| at most


def register() -> None:
    """Register both ids with Gymnasium (idempotent; ``import onearm`` does it already
    when Gymnasium is imported)."""
    register_gymnasium(require("gymnasium", "gym"))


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


def _number(value, what: str, low: float = 0.0) -> float:
    """``value`` as a finite float >= ``low``, or BadInput naming it."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v >= low):
        raise BadInput(f"{what} {value!r} is invalid: give a finite number >= {low:g}")
    return v


def _range(value, what: str, limit: float, unit: str) -> tuple[float, float]:
    """``(low, high)`` of finite floats within +-``limit``, low <= high, or BadInput."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        lo = hi = math.nan
    if not (math.isfinite(lo) and math.isfinite(hi) and -limit <= lo <= hi <= limit):
        raise BadInput(f"{what} {value!r} is invalid: give (low, high) in {unit}, "
                       f"low <= high, within +-{limit:g}")
    return lo, hi


ENVELOPE_STEP_DEG = 15.0  # the grid of strokes the default requests are drawn within, deg
_ENVELOPES: dict[tuple, "Reachable"] = {}  # per process: one robot's envelope, measured once


def _merge(intervals) -> list[tuple[float, float]]:
    """Closed intervals ``(low, high)`` merged where they overlap, sorted."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(lo, hi) for lo, hi in out]


def _uniform_over(rng, intervals) -> float:
    """One value drawn uniformly over the union of disjoint ``intervals`` (by length; if
    all are points, one of them), by one draw of ``rng``."""
    lengths = np.array([hi - lo for lo, hi in intervals])
    u = rng.uniform(0.0, 1.0)
    if lengths.sum() <= 0.0:
        return float(intervals[min(int(u * len(intervals)), len(intervals) - 1)][0])
    ends = np.cumsum(lengths)
    k = min(int(np.searchsorted(ends, u * ends[-1])), len(intervals) - 1)
    return float(min(intervals[k][1], intervals[k][0] + u * ends[-1] - (ends[k] - lengths[k])))


class Reachable:
    """The strokes a robot can make: the true (dx_cm, dheading_deg) of a grid of strokes over
    the action box, each from home, extended between neighbouring strokes linearly (each
    grid cell as two triangles of the action plane). :meth:`band` is the heading changes
    reachable at a forward displacement, :meth:`sample` draws a request from them and
    :meth:`action_for` is the action the interpolation says makes a request (an open-loop
    baseline).

    Args:
        actions: (n_shoulder, n_elbow, 2) the grid's actions in [-1, 1].
        motions: (n_shoulder, n_elbow, 2) their true (dx_cm, dheading_deg).
    """

    def __init__(self, actions, motions):
        self.actions = np.asarray(actions, dtype=float)
        self.motions = np.asarray(motions, dtype=float)
        n0, n1 = self.motions.shape[:2]
        i, j = np.meshgrid(np.arange(n0 - 1), np.arange(n1 - 1), indexing="ij")
        a, b, c, d = (k.ravel() for k in (i * n1 + j, (i + 1) * n1 + j, i * n1 + j + 1,
                                           (i + 1) * n1 + j + 1))
        self.triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, c, d], 1)])
        self._xy = self.motions.reshape(-1, 2)[self.triangles]  # (T, 3, 2) dx, dheading
        lo, hi = self._xy[..., 0].min(1), self._xy[..., 0].max(1)
        self.dx_cm = _merge(zip(lo.tolist(), hi.tolist()))  # the reachable dx, intervals

    @classmethod
    def measure(cls, robot, step_deg: float = ENVELOPE_STEP_DEG) -> "Reachable":
        """The grid of ``robot`` (a SimRobot, settled at home): strokes ``step_deg`` apart
        over each servo's range, ends included, each from the same start state."""
        lim = robot.limits_deg
        n = [max(2, int(round((hi - lo) / step_deg)) + 1) for lo, hi in lim]
        actions = np.stack(np.meshgrid(np.linspace(-1, 1, n[0]), np.linspace(-1, 1, n[1]),
                                       indexing="ij"), -1)
        start = robot.get_state()
        motions = np.empty_like(actions)
        for idx in np.ndindex(n[0], n[1]):
            robot.set_state(start)
            o = robot.perform(lim[:, 0] + np.ptp(lim, axis=1) * (actions[idx] + 1.0) / 2.0)
            motions[idx] = o.true_dx_cm, o.true_dheading_deg
        robot.set_state(start)
        return cls(actions, motions)

    def band(self, dx_cm: float) -> list[tuple[float, float]]:
        """The heading changes (deg) reachable with a forward stroke of ``dx_cm``: disjoint
        intervals (low, high), sorted; empty beyond the robot's reach."""
        x, y = self._xy[..., 0], self._xy[..., 1]
        x1, y1 = np.roll(x, -1, 1), np.roll(y, -1, 1)  # each triangle's 3 edges
        cross = (np.minimum(x, x1) <= dx_cm) & (dx_cm <= np.maximum(x, x1))
        with np.errstate(divide="ignore", invalid="ignore"):
            at = np.where(x1 != x, y + (y1 - y) * (dx_cm - x) / (x1 - x), y)
        lo = np.where(cross, np.minimum(at, np.where(x1 != x, at, y1)), np.inf).min(1)
        hi = np.where(cross, np.maximum(at, np.where(x1 != x, at, y1)), -np.inf).max(1)
        keep = lo <= hi
        return _merge(zip(lo[keep].tolist(), hi[keep].tolist()))

    def dx_within(self, low: float, high: float) -> list[tuple[float, float]]:
        """The reachable forward displacements within ``low..high`` cm, intervals."""
        return [(max(lo, low), min(hi, high)) for lo, hi in self.dx_cm
                if lo <= high and hi >= low]

    def sample(self, rng, dx_cm: tuple[float, float]) -> tuple[float, float]:
        """A request (dx_cm, dheading_deg): dx uniform over the reachable part of ``dx_cm``,
        then the heading uniform over :meth:`band` there (two draws of ``rng``)."""
        dx = _uniform_over(rng, self.dx_within(*dx_cm))
        return dx, _uniform_over(rng, self.band(dx))

    def action_for(self, goal) -> np.ndarray:
        """The action in [-1, 1] whose stroke the interpolation puts at ``goal`` (dx_cm,
        dheading_deg): in a triangle holding it, by its barycentric weights; outside the
        envelope, the grid's stroke nearest to it (cm and deg alike)."""
        g = np.asarray(goal, dtype=float)
        p0, e1, e2 = self._xy[:, 0], self._xy[:, 1] - self._xy[:, 0], self._xy[:, 2] - self._xy[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        r = g - p0
        ok = np.abs(det) > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(ok, (r[:, 0] * e2[:, 1] - r[:, 1] * e2[:, 0]) / det, -np.inf)
            v = np.where(ok, (e1[:, 0] * r[:, 1] - e1[:, 1] * r[:, 0]) / det, -np.inf)
        inside = np.minimum(np.minimum(u, v), 1.0 - u - v)
        acts = self.actions.reshape(-1, 2)
        t = int(np.argmax(inside))
        if inside[t] < -1e-9:
            flat = self.motions.reshape(-1, 2)
            return acts[int(np.argmin(np.hypot(*(flat - g).T)))].copy()
        a = acts[self.triangles[t]]
        return np.clip(a[0] + u[t] * (a[1] - a[0]) + v[t] * (a[2] - a[0]), -1.0, 1.0)


class _CrawlerBase(require("gymnasium", "gym").Env):
    """What both environments share: the robot, the action, rendering and pickling (see
    the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None, render_fps: float | None = None,
                 width: int = 320, height: int = 240, xml_path: str | None = None,
                 robot_config: str | None = None, variant: int = 0,
                 imu: MPU6050Config | dict[str, Any] | None = None,
                 stroke: StrokeTiming | dict[str, Any] | None = None):
        from gymnasium import spaces

        from onearm.robots.sim.params import load_robot_config

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BadInput(f"render_mode {render_mode!r} is unknown: use rgb_array, "
                           "rgb_array_list or None")
        self.render_mode = render_mode
        if render_fps is not None:
            fps = _number(render_fps, "render_fps")
            if fps <= 0:
                raise BadInput(f"render_fps {render_fps!r} is invalid: give frames per "
                               "simulated second > 0, e.g. 20")
            self.metadata = {**type(self).metadata, "render_fps": fps}
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 16:
                raise BadInput(f"{name} {v!r} is invalid: give whole pixels >= 16, e.g. 320")
        self.width, self.height = width, height
        self.xml_path = xml_path
        self.params = load_robot_config(robot_config, variant)
        self.imu_config = _typed(imu, MPU6050Config, "imu")
        self.stroke = _typed(stroke, StrokeTiming, "stroke")
        self.robot = self._make_robot(np.random.default_rng(0))
        self.limits_deg = self.robot.limits_deg.copy()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        hi = np.array([*MOTION_LIMITS, 1.0, 1.0], dtype=np.float32)
        self._motion_space = spaces.Box(-hi, hi, dtype=np.float32)
        self._last = np.zeros(5, dtype=np.float32)
        self._renderer = None
        self._mpl = None  # the matplotlib view's figure, when drawn
        self._frames: list[np.ndarray] = []
        self._since_frame = 0

    # -- the robot and the action -------------------------------------------------------
    def _make_robot(self, rng):
        from onearm.robots.sim.robot import SimRobot

        robot = SimRobot(rng=rng, imu=self.imu_config, gait=self.stroke, trace=False,
                         xml_path=self.xml_path, params=self.params)
        if self.render_mode == "rgb_array_list":
            robot.on_step = self._on_physics_step
        return robot

    def _angles(self, action) -> tuple[np.ndarray, np.ndarray]:
        """The action clipped to [-1, 1] and the servo angles it commands, degrees."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (2,):
            raise BadInput(f"action {a.tolist()} is invalid: give 2 values in [-1, 1] "
                           "(shoulder, elbow)")
        if not np.all(np.isfinite(a)):
            raise BadInput(f"action {a.tolist()} is not finite: give 2 finite values in "
                           "[-1, 1] (shoulder, elbow)")
        a = np.clip(a, -1.0, 1.0)
        lo, hi = self.limits_deg[:, 0], self.limits_deg[:, 1]
        return a, lo + (hi - lo) * (a + 1.0) / 2.0

    def _motion_obs(self, motion, action) -> np.ndarray:
        v = np.array([*motion, *action], dtype=np.float64)
        lo, hi = self._motion_space.low, self._motion_space.high
        return np.clip(v, lo, hi).astype(np.float32)

    def _reset_robot(self) -> dict[str, Any]:
        """Rebuild the robot at home (its sensor noise from the env's seeded generator),
        the home observation; the info dict every reset returns."""
        self.robot.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.robot = self._make_robot(self.np_random)
        home_deg = self.robot.physics.home_deg
        lo, span = self.limits_deg[:, 0], np.ptp(self.limits_deg, axis=1)
        self._last = self._motion_obs((0.0, 0.0, 0.0), 2.0 * (home_deg - lo) / span - 1.0)
        self._frames = []
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._frame())
        return {"limits_deg": self.limits_deg.tolist(), "home_deg": home_deg.tolist()}

    def _perform(self, action) -> tuple[Any, bool, dict[str, Any]]:
        """One stroke: the outcome, whether the IMU measured it, the info both envs give."""
        a, angles = self._angles(action)
        self._since_frame = 0
        o = self.robot.perform(angles)
        measured = all(math.isfinite(v) for v in (o.dx_cm, o.dy_cm, o.dheading_deg))
        motion = (o.dx_cm, o.dy_cm, o.dheading_deg) if measured else (0.0, 0.0, 0.0)
        self._last = self._motion_obs(motion, a)
        info = {"measured": measured, "command_deg": angles.tolist(),
                "angles_deg": o.angles_deg.tolist(),
                "dx_cm": o.dx_cm, "dy_cm": o.dy_cm, "dheading_deg": o.dheading_deg,
                "true_dx_cm": o.true_dx_cm, "true_dy_cm": o.true_dy_cm,
                "true_dheading_deg": o.true_dheading_deg, "duration_s": o.duration_s}
        return o, measured, info

    # -- rendering ----------------------------------------------------------------------
    @staticmethod
    def opengl_available() -> bool:
        """Whether MuJoCo can render here: a headless GL backend chosen, or a display."""
        gl = os.environ.get("MUJOCO_GL", "").lower()
        return gl in ("egl", "osmesa") or (gl in ("", "glfw") and bool(os.environ.get("DISPLAY")))

    def _on_physics_step(self) -> None:
        """Called by the robot after each physics step of a stroke: a frame every
        1 / render_fps simulated seconds."""
        self._since_frame += 1
        if self._since_frame * self.robot.physics.dt >= 1.0 / self.metadata["render_fps"] - 1e-9:
            self._since_frame = 0
            self._frames.append(self._frame())

    def render(self):
        """``rgb_array``: the robot now, (height, width, 3) uint8. ``rgb_array_list``: the
        frames since the last render or reset (then the list starts anew). None without
        a render mode."""
        if self.render_mode == "rgb_array":
            return self._frame()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return None

    def _frame(self) -> np.ndarray:
        if not self.opengl_available():
            return self._frame_matplotlib()
        ph = self.robot.physics
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(
                ph.model, ph.data, default_cam_config={"distance": 0.6, "azimuth": 120.0,
                                                       "elevation": -25.0},
                width=self.width, height=self.height)
        lookat = [float(ph.data.qpos[0]) + 0.05, float(ph.data.qpos[1]), 0.05]  # the chassis
        self._renderer.default_cam_config["lookat"] = lookat  # the camera when first made
        if getattr(self._renderer, "viewer", None) is not None:
            self._renderer.viewer.cam.lookat[:] = lookat  # then following the robot
        return self._renderer.render("rgb_array")

    def _frame_matplotlib(self) -> np.ndarray:
        """A top and a side view of the chassis and the arm, following the robot: one
        figure for the env's life, its lines moved each frame."""
        from onearm.robots.pose import compose

        if self._mpl is None:
            require("matplotlib", "plots")
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(self.width / 80, self.height / 80), dpi=80)
            FigureCanvasAgg(fig)
            top, side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
            for ax, title in ((top, "top"), (side, "side")):
                ax.set_aspect("equal")
                ax.set_title(title)
            self._mpl = {"fig": fig, "top": top, "side": side,
                         "chassis": top.plot([], [], "k-")[0],
                         "arm_top": top.plot([], [], "o-", color="tab:red")[0],
                         "arm_side": side.plot([], [], "o-", color="tab:red")[0],
                         "floor": side.plot([], [], "k-")[0],
                         "body": side.plot([], [], "k-", lw=4)[0]}
        m = self._mpl
        ph = self.robot.physics
        x, y, yaw = ph.chassis_pose()
        p = ph.points()
        box = [(-0.08, -0.05), (0.08, -0.05), (0.08, 0.05), (-0.08, 0.05), (-0.08, -0.05)]
        corners = np.array([compose((x, y, yaw), (bx, by, 0.0))[:2] for bx, by in box])
        pts = np.array([p["shoulder"], p["elbow"], p["tip"]])
        m["chassis"].set_data(corners[:, 0], corners[:, 1])
        m["arm_top"].set_data(pts[:, 0], pts[:, 1])
        m["arm_side"].set_data(pts[:, 0], pts[:, 2])
        m["floor"].set_data([x - 0.15, x + 0.3], [0, 0])
        m["body"].set_data([x - 0.08, x + 0.08], [ph.data.qpos[2]] * 2)
        for ax in (m["top"], m["side"]):
            ax.set_xlim(x - 0.15, x + 0.3)
        m["top"].set_ylim(y - 0.2, y + 0.2)
        m["side"].set_ylim(-0.02, 0.25)
        m["fig"].canvas.draw()
        img = np.asarray(m["fig"].canvas.buffer_rgba())[..., :3]
        return np.ascontiguousarray(img[:self.height, :self.width])

    # -- pickling and closing -----------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """Everything but the robot's MuJoCo objects and the renderer: the robot travels
        as its saved state (:meth:`~onearm.robots.sim.robot.SimRobot.get_state`) and is
        rebuilt on unpickling."""
        state = self.__dict__.copy()
        robot = state.pop("robot")
        state["_renderer"] = state["_mpl"] = None
        state["_robot"] = {"state": robot.get_state(), "closed": robot._closed,
                           "shares_env_rng": robot.rng is self._np_random}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        saved = state.pop("_robot")
        self.__dict__.update(state)
        rng = self._np_random if saved["shares_env_rng"] else np.random.default_rng()
        self.robot = self._make_robot(rng)
        self.robot.set_state(saved["state"])
        if saved["closed"]:
            self.robot.close()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._mpl = None
        self.robot.close()


class OnearmCrawlerEnv(_CrawlerBase):
    """``onearm/Crawler-v2``: reward the measured forward stroke (see the module
    docstring). ``heading_cost``: reward cm lost per degree of heading change."""

    def __init__(self, render_mode: str | None = None, heading_cost: float = 0.1, **kwargs):
        super().__init__(render_mode=render_mode, **kwargs)
        self.heading_cost = _number(heading_cost, "heading_cost")
        self.observation_space = self._motion_space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        info = self._reset_robot()
        return self._last.copy(), info

    def step(self, action):
        o, measured, info = self._perform(action)
        forward = float(o.dx_cm) if measured else 0.0
        turn = -self.heading_cost * abs(float(o.dheading_deg)) if measured else 0.0
        info.update(reward_forward=forward, reward_heading=turn)
        return self._last.copy(), forward + turn, False, False, info


class OnearmCrawlerGoalEnv(_CrawlerBase):
    """``onearm/CrawlerGoal-v1``: make the requested stroke (see the module docstring).

    Args:
        goal_dx_cm: (low, high) of the requested forward displacement, cm.
        goal_dheading_deg: None (default): requests the robot makes, their heading what it
            reaches at the drawn dx; or (low, high) of the requested heading change,
            degrees (CCW +), drawn uniformly whether made or not.
        heading_weight: cm of reward per degree of heading error.
        tolerance_cm, tolerance_deg: ``info["is_success"]`` when both errors are within.
        Other arguments: as :class:`OnearmCrawlerEnv` (module docstring).
    """

    def __init__(self, render_mode: str | None = None, goal_dx_cm=(1.0, 8.0),
                 goal_dheading_deg=None, heading_weight: float = 1.0,
                 tolerance_cm: float = 0.5, tolerance_deg: float = 0.5, **kwargs):
        from gymnasium import spaces

        super().__init__(render_mode=render_mode, **kwargs)
        self.goal_dx_cm = _range(goal_dx_cm, "goal_dx_cm", MOTION_LIMITS[0], "cm")
        #: the robot's envelope the requests are drawn within, or None (a heading range given)
        self.reachable: Reachable | None = None
        if goal_dheading_deg is None:
            self.goal_dheading_deg = None
            self.reachable = self._envelope()
            if not self.reachable.dx_within(*self.goal_dx_cm):
                lo, hi = self.reachable.dx_cm[0][0], self.reachable.dx_cm[-1][1]
                raise BadInput(f"goal_dx_cm {goal_dx_cm!r} is beyond this robot's strokes "
                               f"(dx {lo:.1f}..{hi:.1f} cm on its {ENVELOPE_STEP_DEG:g} deg "
                               "grid): give a range within it, or goal_dheading_deg too")
        else:
            self.goal_dheading_deg = _range(goal_dheading_deg, "goal_dheading_deg",
                                            MOTION_LIMITS[2], "degrees")
        self.heading_weight = _number(heading_weight, "heading_weight")
        self.tolerance_cm = _number(tolerance_cm, "tolerance_cm")
        self.tolerance_deg = _number(tolerance_deg, "tolerance_deg")
        g = np.array([MOTION_LIMITS[0], MOTION_LIMITS[2]], dtype=np.float32)
        self.observation_space = spaces.Dict({
            "observation": self._motion_space,
            "achieved_goal": spaces.Box(-g, g, dtype=np.float32),
            "desired_goal": spaces.Box(-g, g, dtype=np.float32)})
        self.goal = np.zeros(2, dtype=np.float32)

    def _envelope(self) -> Reachable:
        """This robot's :class:`Reachable`, measured once per process (a noise-seeded robot
        of the env's model, parameters, IMU and stroke: 169 strokes on the nominal one)."""
        key = (self.xml_path, self.params.to_toml(), repr(self.imu_config), repr(self.stroke))
        if key not in _ENVELOPES:
            from onearm.robots.sim.robot import SimRobot

            robot = SimRobot(seed=0, imu=self.imu_config, gait=self.stroke, trace=False,
                             xml_path=self.xml_path, params=self.params)
            _ENVELOPES[key] = Reachable.measure(robot)
            robot.close()
        return _ENVELOPES[key]

    def _obs(self) -> dict[str, np.ndarray]:
        return {"observation": self._last.copy(),
                "achieved_goal": self._last[[0, 2]].copy(),
                "desired_goal": self.goal.copy()}

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """``-hypot(dx error cm, heading_weight * heading error deg)``, cm; over the last
        axis, so batches of goals (hindsight relabelling) work. ``info`` is unused."""
        e = np.asarray(achieved_goal, dtype=float) - np.asarray(desired_goal, dtype=float)
        return -np.hypot(e[..., 0], self.heading_weight * e[..., 1])

    def compute_terminated(self, achieved_goal, desired_goal, info=None):
        """Never: the episode goes on after a success (it ends by the time limit)."""
        return False

    def compute_truncated(self, achieved_goal, desired_goal, info=None):
        """Never here: the registration's time limit truncates."""
        return False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        goal = (options or {}).get("goal")
        made_by = None
        if goal is None and self.reachable is None:
            goal = (self.np_random.uniform(*self.goal_dx_cm),
                    self.np_random.uniform(*self.goal_dheading_deg))
        elif goal is not None:
            dx = _range((goal[0], goal[0]), "goal dx_cm", MOTION_LIMITS[0], "cm")[0]
            dh = _range((goal[1], goal[1]), "goal dheading_deg", MOTION_LIMITS[2], "degrees")[0]
            goal = (dx, dh)
        info = self._reset_robot()
        if goal is None:
            goal, made_by = self._reachable_goal()
            info["goal_action"] = made_by.tolist()
        self.goal = np.array(goal, dtype=np.float32)
        info["goal"] = self.goal.tolist()
        return self._obs(), info

    def _reachable_goal(self) -> tuple[tuple[float, float], np.ndarray]:
        """A request this robot makes, and the action that made it: a point drawn from
        the envelope (:meth:`Reachable.sample`), the action the envelope puts there, and
        the true motion of that stroke from home made on the robot just reset (then put
        back: the episode starts from the same state); drawn again (at most 20 times)
        while that stroke's dx falls outside ``goal_dx_cm``."""
        robot, lo, hi = self.robot, *self.goal_dx_cm
        on_step, robot.on_step = robot.on_step, None  # no video frames of it
        try:
            for _ in range(20):
                action = self.reachable.action_for(self.reachable.sample(self.np_random,
                                                                         self.goal_dx_cm))
                start = robot.get_state()  # its noise generator too: the env's, drawn on
                o = robot.perform(self._angles(action)[1])
                robot.set_state(start)
                if lo - 1e-9 <= o.true_dx_cm <= hi + 1e-9:
                    break
            else:
                raise BadInput(f"goal_dx_cm {self.goal_dx_cm!r}: 20 strokes drawn for it "
                               "went elsewhere: give a wider range, or goal_dheading_deg too")
        finally:
            robot.on_step = on_step
        return (float(o.true_dx_cm), float(o.true_dheading_deg)), action

    def step(self, action):
        o, measured, info = self._perform(action)
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal))
        e_dx, e_dh = (obs["achieved_goal"] - self.goal).tolist()
        info.update(error_dx_cm=e_dx, error_dheading_deg=e_dh,
                    true_error_dx_cm=float(o.true_dx_cm) - float(self.goal[0]),
                    true_error_dheading_deg=float(o.true_dheading_deg) - float(self.goal[1]),
                    is_success=bool(measured and abs(e_dx) <= self.tolerance_cm
                                    and abs(e_dh) <= self.tolerance_deg))
        return obs, reward, False, False, info


class RecordStrokeVideo(require("gymnasium.wrappers", "gym").RecordVideo):
    """Gymnasium's ``RecordVideo`` keeping every frame of each stroke.

    The env must render ``rgb_array_list`` (``gymnasium.make(id,
    render_mode="rgb_array_list")``); the video plays at the env's ``render_fps``, so at
    the robot's real speed. Arguments: those of ``RecordVideo`` (``video_length`` counts
    frames). Needs moviepy (``pip install -e '.[gym]'``)."""

    def __init__(self, env, video_folder: str, **kwargs):
        if env.render_mode != "rgb_array_list":
            raise BadInput(f"RecordStrokeVideo needs render_mode='rgb_array_list', not "
                           f"{env.render_mode!r}: make the env with it")
        require("moviepy", "gym")
        super().__init__(env, video_folder, **kwargs)

    def _capture_frame(self):
        self.recorded_frames += self.env.render()  # the frames since the last capture
