"""The MuJoCo physics model of the robot (``assets/onearm.xml``) as a :class:`Robot`.

Two layers:

* :class:`SimPhysics` is the robot's body: servo targets in, physics, raw sensor values
  out, step by step. It is what an emulated Pi (fake PWM + fake MPU6050) drives::

      phys = SimPhysics()                      # deterministic; noise is the IMU model's
      phys.set_targets_deg([60, 120])          # servo angles, degrees, 0..180
      acc, gyr = phys.step_to([60, 120], duration_s=0.5, sample_hz=500)
      # acc: (n, 3) true specific force at the MPU6050 site, m/s^2 (gravity included)
      # gyr: (n, 3) true angular velocity at the site, rad/s
      phys.advance(0.1); phys.read_imu()       # lower level: one physics interval, one read

  Feed those values to :class:`onearm.sensing.mpu6050_model.MPU6050Model` to get register counts.
  Each servo's internal set-point slews towards its commanded angle at the model's
  ``servo_speed_dps`` (paper: 0.10 s/60 deg), then a torque-limited position actuator
  follows it. A NaN target keeps the previous target (the servo holds its pose).

* :class:`SimRobot` performs one stroke per generation (see :mod:`onearm.robots.stroke`), measures
  it with the MPU6050 model and :func:`onearm.sensing.estimate.estimate_stroke`, and returns an
  :class:`Outcome` with the estimate, the ground truth and a 50 Hz trace.

Servo convention: servo angle (deg) = joint angle (deg) + 90, so the model's joint range
-90..90 deg is the servo's 0..180 deg; ``limits_deg`` is read from the model.
"""

from __future__ import annotations

import math
from importlib import resources
from typing import Any

import numpy as np

from onearm.robots import stroke as gaits
from onearm.errors import BadInput, require
from onearm.sensing.estimate import Estimate, StillRule, estimate_stroke
from onearm.sensing.mpu6050_model import MPU6050Config, MPU6050Model
from onearm.robots.base import NAN, Outcome

SERVO_OFFSET_DEG = 90.0  # servo angle = joint angle + 90 (see module doc)
SERVOS = ("shoulder", "elbow")
TRACE_HZ = 50.0


def model_path() -> str:
    return str(resources.files("onearm") / "assets" / "onearm.xml")


def _rotate(q, v) -> tuple[float, float, float]:
    """Vector ``v`` rotated by unit quaternion ``q`` (w, x, y, z), plain floats."""
    w, x, y, z = q
    vx, vy, vz = v
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def _yaw(q) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class SimPhysics:
    """The MuJoCo robot driven by servo targets; raw IMU values out (see module doc).

    The physics is deterministic; sensor noise is added by the MPU6050 model, not here.

    Args:
        xml_path: MJCF file; default the packaged ``assets/onearm.xml``.
    """

    def __init__(self, xml_path: str | None = None):
        mujoco = require("mujoco", "sim")
        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_path(xml_path or model_path())
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in SERVOS])
        self._act = np.array([m.actuator(n).id for n in SERVOS])
        self.limits_deg = np.rad2deg(m.jnt_range[[m.joint(n).id for n in SERVOS]]) + SERVO_OFFSET_DEG
        self._ctrl_lo = m.actuator_ctrlrange[self._act, 0]
        self._ctrl_hi = m.actuator_ctrlrange[self._act, 1]
        self.servo_speed_dps = float(m.numeric("servo_speed_dps").data[0])
        self._chassis = m.body("chassis").id
        self._tip = m.site("tip").id
        self._shoulder_body = m.body("upper_arm").id
        self._elbow_body = m.body("forearm").id
        self._acc = m.sensor_adr[m.sensor("accel").id]
        self._gyr = m.sensor_adr[m.sensor("gyro").id]
        # the IMU as the integrated motion sees it (see read_imu): site offset and
        # orientation in the chassis frame, the chassis free joint's addresses
        site = m.site("imu").id
        if m.site_bodyid[site] != self._chassis or m.jnt_type[m.body_jntadr[self._chassis]] != 0:
            raise BadInput("model: the imu site must sit on the chassis, which needs a free joint")
        self._site_r = m.site_pos[site].copy()
        self._site_R = np.empty(9)
        mujoco.mju_quat2Mat(self._site_R, m.site_quat[site])
        self._site_R = self._site_R.reshape(3, 3)  # site axes in chassis axes
        self._site_rotated = not np.allclose(self._site_R, np.eye(3))
        jnt = m.body_jntadr[self._chassis]
        self._fq = int(m.jnt_qposadr[jnt])
        self._fv = int(m.jnt_dofadr[jnt])
        self._gravity_f = tuple(float(g) for g in m.opt.gravity)
        self._site_r_f = tuple(float(c) for c in self._site_r)
        self._steps, self._cache = 0, (-2, None)
        self.home_deg = np.zeros(2)
        self.reset()

    # -- state ------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the ``home`` keyframe at the origin, settled."""
        mj = self._mj
        mj.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        self.home_deg = self.servo_deg()
        self.targets_deg = self.home_deg.copy()
        self.setpoint_deg = self.home_deg.copy()
        mj.mj_forward(self.model, self.data)
        self._mark(reset=True)
        self.advance(0.3)  # let it sit on its contacts
        self.data.time = 0.0

    def _spec(self):
        return self._mj.mjtState.mjSTATE_INTEGRATION

    def get_state(self) -> dict[str, Any]:
        mj = self._mj
        spec = self._spec()
        s = np.empty(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self.model, self.data, s, spec)
        return {"mj_state": s.tolist(), "targets_deg": self.targets_deg.tolist(),
                "setpoint_deg": self.setpoint_deg.tolist(),
                "imu_prev": list(self._prev_quat) + list(self._prev_vel)}

    def set_state(self, state: dict[str, Any]) -> None:
        mj = self._mj
        s = np.asarray(state["mj_state"], dtype=float)
        mj.mj_setState(self.model, self.data, s, self._spec())
        self.targets_deg = np.asarray(state["targets_deg"], dtype=float)
        self.setpoint_deg = np.asarray(state["setpoint_deg"], dtype=float)
        mj.mj_forward(self.model, self.data)
        prev = state.get("imu_prev")
        self._mark(reset=True)
        if prev is not None:
            self._prev_quat = [float(c) for c in prev[:4]]
            self._prev_vel = [float(c) for c in prev[4:]]

    # -- servos -----------------------------------------------------------------------
    def clamp_deg(self, angles_deg) -> np.ndarray:
        """Clamp to the servo range; NaN entries keep the current target."""
        a = np.asarray(angles_deg, dtype=float).reshape(-1)
        if a.shape != (2,):
            raise BadInput(f"servo angles {list(a)}: give 2 angles (shoulder, elbow), degrees")
        a = np.where(np.isfinite(a), a, self.targets_deg)
        return np.clip(a, self.limits_deg[:, 0], self.limits_deg[:, 1])

    def set_targets_deg(self, angles_deg) -> np.ndarray:
        """Command the servos (degrees, 0..180); returns the targets after clamping."""
        self.targets_deg = self.clamp_deg(angles_deg)
        return self.targets_deg.copy()

    def servo_deg(self) -> np.ndarray:
        """Servo angles the joints are at now, degrees."""
        return np.rad2deg(self.data.qpos[self._qadr]) + SERVO_OFFSET_DEG

    # -- stepping ---------------------------------------------------------------------
    def advance(self, duration_s: float, record=None) -> int:
        """Simulate ``duration_s`` seconds (whole steps); ``record(k)`` after each step."""
        mj, m, d = self._mj, self.model, self.data
        n = max(0, int(round(duration_s / self.dt)))
        max_step = self.servo_speed_dps * self.dt
        for k in range(n):
            err = self.targets_deg - self.setpoint_deg
            self.setpoint_deg = self.setpoint_deg + np.clip(err, -max_step, max_step)
            ctrl = np.deg2rad(self.setpoint_deg - SERVO_OFFSET_DEG)
            d.ctrl[self._act] = np.clip(ctrl, self._ctrl_lo, self._ctrl_hi)
            self._mark()
            mj.mj_step(m, d)
            self._steps += 1
            if record is not None:
                record(k)
        return n

    def _mark(self, reset: bool = False) -> None:
        """Remember the chassis orientation and velocity before a step (for read_imu)."""
        if reset:
            self._steps, self._cache = 0, (-2, None)
        d = self.data
        self._prev_quat = d.qpos[self._fq + 3:self._fq + 7].tolist()
        self._prev_vel = d.qvel[self._fv:self._fv + 6].tolist()

    def _site_velocity(self, quat, vel) -> tuple[float, float, float]:
        """World velocity of the IMU site for a free-joint state (quat wxyz; vel = world
        linear velocity of the chassis origin, then angular velocity in the chassis
        frame, MuJoCo's free-joint convention). Plain floats: it runs every step."""
        rx, ry, rz = self._site_r_f
        wx, wy, wz = vel[3:6]
        u = (wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx)  # w x r, chassis frame
        ux, uy, uz = _rotate(quat, u)
        return vel[0] + ux, vel[1] + uy, vel[2] + uz

    def read_imu(self) -> tuple[np.ndarray, np.ndarray]:
        """True specific force (m/s^2) and angular velocity (rad/s) at the IMU site.

        Both are those of the motion the integrator actually produced over the last
        physics step: specific force = (site velocity now - site velocity before the
        step) / dt - gravity, in the site frame; rate = the chassis angular velocity
        now. MuJoCo's own ``accelerometer``/``gyro`` sensors report the explicit
        acceleration ``qacc`` at the start of the step, which the ``implicitfast``
        integrator does not follow (its implicit actuator/joint damping couples into
        the chassis): at the off-centre site their double integral misses the chassis
        motion by ~0.7 cm per good stroke (docs/simulator.md). A real accelerometer
        measures the motion that happens, so this one does too.
        """
        d = self.data
        quat = d.qpos[self._fq + 3:self._fq + 7].tolist()
        vel = d.qvel[self._fv:self._fv + 6].tolist()
        v1 = self._site_velocity(quat, vel)
        if self._cache[0] == self._steps - 1:  # read right after the previous step
            v0 = self._cache[1]
        else:
            v0 = self._site_velocity(self._prev_quat, self._prev_vel)
        self._cache = (self._steps, v1)
        gx, gy, gz = self._gravity_f
        f = ((v1[0] - v0[0]) / self.dt - gx, (v1[1] - v0[1]) / self.dt - gy,
             (v1[2] - v0[2]) / self.dt - gz)
        w0, x0, y0, z0 = quat
        f_body = np.array(_rotate((w0, -x0, -y0, -z0), f))  # world -> chassis axes
        w_body = np.array(vel[3:6])
        if self._site_rotated:
            return self._site_R.T @ f_body, self._site_R.T @ w_body
        return f_body, w_body

    def read_mujoco_sensors(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``accelerometer`` and ``gyro`` at the IMU site (see :meth:`read_imu`)."""
        sd = self.data.sensordata
        return sd[self._acc:self._acc + 3].copy(), sd[self._gyr:self._gyr + 3].copy()

    def step_to(self, targets_deg, duration_s: float, sample_hz: float = 500.0):
        """Command ``targets_deg``, simulate ``duration_s``, sample the IMU at ``sample_hz``.

        Returns ``(accel_ms2, gyro_rads)``, arrays ``(n, 3)``, true values (no sensor
        model). ``sample_hz`` is rounded to a whole number of physics steps per sample.
        """
        self.set_targets_deg(targets_deg)
        every = max(1, int(round(1.0 / (sample_hz * self.dt))))
        acc, gyr = [], []

        def rec(k):
            if (k + 1) % every == 0:
                a, g = self.read_imu()
                acc.append(a)
                gyr.append(g)

        self.advance(duration_s, rec)
        return np.reshape(acc, (-1, 3)), np.reshape(gyr, (-1, 3))

    # -- poses ------------------------------------------------------------------------
    def chassis_pose(self) -> tuple[float, float, float]:
        """Chassis x, y (m, world) and yaw (rad, CCW)."""
        q = self.data.qpos
        return float(q[0]), float(q[1]), _yaw(q[3:7])

    def points(self) -> dict[str, list[float]]:
        """World positions (m) of shoulder, elbow and tip, for drawing."""
        d = self.data
        return {"shoulder": d.xpos[self._shoulder_body].tolist(),
                "elbow": d.xpos[self._elbow_body].tolist(),
                "tip": d.site_xpos[self._tip].tolist()}


class SimRobot:
    """The physics robot: one stroke per :meth:`perform` (see :mod:`onearm.robots.stroke`).

    Args:
        seed: seed for the sensor-noise generator, or
        rng: a ``numpy.random.Generator`` to draw sensor biases and noise from.
        imu: MPU6050 configuration (sample rate, ranges, noise).
        gait: the stroke definition; default :class:`onearm.robots.stroke.Stroke`.
        trace: include a 50 Hz trace in each Outcome.
        xml_path: MJCF file; default the packaged model.
        estimator: ``method`` of :func:`onearm.sensing.estimate.estimate_stroke`.
    """

    def __init__(self, seed: int | None = 0, rng: np.random.Generator | None = None,
                 imu: MPU6050Config | None = None, gait: "gaits.Stroke | None" = None,
                 trace: bool = True, xml_path: str | None = None,
                 estimator: str = "strapdown"):
        self.physics = SimPhysics(xml_path)
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.imu = MPU6050Model(self.rng, imu)
        self.gait = gait or gaits.Stroke()
        self.trace = trace
        self.estimator = estimator
        self.limits_deg = self.physics.limits_deg.copy()
        self.n_servos = 2
        self._closed = False

    # -- the stroke -------------------------------------------------------------------
    def perform(self, angles_deg) -> Outcome:
        """One stroke towards ``angles_deg`` (shoulder, elbow; degrees, clamped).

        The stroke ends when the IMU reads the robot as still (:meth:`onearm.robots.stroke.
        Stroke.wait_still`, :class:`onearm.sensing.estimate.StillRule`). If it is still moving
        after the gait's ``max_settle_s``, the stroke is unmeasurable: ``dx_cm``,
        ``dy_cm`` and ``dheading_deg`` are NaN (the ``true_*`` fields are filled as
        always); learners skip such strokes."""
        if self._closed:
            raise BadInput("the simulated robot is closed: make a new SimRobot")
        ph = self.physics
        ph.set_targets_deg(ph.home_deg)
        cmd = ph.clamp_deg(angles_deg)  # NaN -> home: the servo holds its pose
        fs = self.imu.config.sample_hz
        every = max(1, int(round(1.0 / (fs * ph.dt))))
        fs = 1.0 / (every * ph.dt)
        tr_every = max(1, int(round(1.0 / (TRACE_HZ * ph.dt))))
        x0, y0, yaw0 = ph.chassis_pose()
        t0 = float(ph.data.time)
        acc, gyr = [], []
        tr: dict[str, list] = {k: [] for k in (
            "time_s", "x_m", "y_m", "z_m", "yaw_deg", "pitch_deg", "shoulder_deg", "elbow_deg",
            "shoulder_xyz_m", "elbow_xyz_m", "tip_xyz_m", "tip_contact", "phase")}
        reached = cmd.copy()
        step_count = [0]
        phase_name = ["rest"]

        def rec(k):
            step_count[0] += 1
            i = step_count[0]
            if i % every == 0:
                a, g = ph.read_imu()
                acc.append(a)
                gyr.append(g)
            if self.trace and i % tr_every == 0:
                self._trace_row(tr, t0, phase_name[0])

        for name, target, dur in self.gait.phases(ph.home_deg, cmd, ph.servo_speed_dps):
            phase_name[0] = name
            ph.set_targets_deg(target)
            ph.advance(dur, rec)
            if name == "sweep":
                reached = ph.servo_deg()  # the commanded pose, as far as the servos got
        # hold home until the IMU (as the robot reads it) says it is still, as the Pi does
        a_meas: list[np.ndarray] = []
        g_meas: list[np.ndarray] = []

        def measured() -> tuple[np.ndarray, np.ndarray]:
            done = sum(len(x) for x in a_meas)
            if len(acc) > done:
                am, gm = self.imu.measure(np.reshape(acc[done:], (-1, 3)),
                                          np.reshape(gyr[done:], (-1, 3)))
                a_meas.append(am)
                g_meas.append(gm)
            return np.concatenate(a_meas), np.concatenate(g_meas)

        rule = StillRule.for_imu(self.imu.config, window_s=self.gait.rest_end_s)
        still = self.gait.wait_still(
            lambda: rule.stroke_is_still(*measured(), fs, self.gait.rest_start_s),
            lambda dt: ph.advance(dt, rec))
        a_all, g_all = measured()
        if still:
            est = estimate_stroke(a_all, g_all, fs, self.gait.rest_start_s,
                                  self.gait.rest_end_s, method=self.estimator)
        else:  # still moving after max_settle_s: the zero-velocity update cannot hold
            est = Estimate(NAN, NAN, NAN)
        x1, y1, yaw1 = ph.chassis_pose()
        c, s = math.cos(yaw0), math.sin(yaw0)
        dxw, dyw = x1 - x0, y1 - y0
        dpsi = math.remainder(yaw1 - yaw0, 2 * math.pi)
        return Outcome(
            angles_deg=reached,
            dx_cm=est.dx_cm, dy_cm=est.dy_cm, dheading_deg=est.dheading_deg,
            true_dx_cm=100 * (c * dxw + s * dyw), true_dy_cm=100 * (-s * dxw + c * dyw),
            true_dheading_deg=math.degrees(dpsi),
            duration_s=float(ph.data.time) - t0,
            trace=tr if self.trace else None,
        )

    def _trace_row(self, tr, t0, phase) -> None:
        ph = self.physics
        x, y, yaw = ph.chassis_pose()
        q = ph.data.qpos[3:7]
        w, qx, qy, qz = q
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * qy - qz * qx))))
        sd = ph.servo_deg()
        p = ph.points()
        tr["time_s"].append(round(float(ph.data.time) - t0, 6))
        tr["x_m"].append(x)
        tr["y_m"].append(y)
        tr["z_m"].append(float(ph.data.qpos[2]))
        tr["yaw_deg"].append(math.degrees(yaw))
        tr["pitch_deg"].append(math.degrees(pitch))
        tr["shoulder_deg"].append(float(sd[0]))
        tr["elbow_deg"].append(float(sd[1]))
        tr["shoulder_xyz_m"].append(p["shoulder"])
        tr["elbow_xyz_m"].append(p["elbow"])
        tr["tip_xyz_m"].append(p["tip"])
        tr["tip_contact"].append(bool(p["tip"][2] < 0.0075))
        tr["phase"].append(phase)

    # -- Robot protocol ---------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        return {"physics": self.physics.get_state(), "imu": self.imu.get_state(),
                "rng": self.rng.bit_generator.state}

    def set_state(self, state: dict[str, Any]) -> None:
        self.physics.set_state(state["physics"])
        self.imu.set_state(state["imu"])
        self.rng.bit_generator.state = state["rng"]

    def close(self) -> None:
        """Leave the robot in its home pose; further strokes raise. Idempotent."""
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def grid_search(step_deg: float = 5.0, max_abs_dheading_deg: float = 5.0, repeats: int = 1,
                seed: int = 0) -> list[dict[str, float]]:
    """True forward displacement of every stroke on a grid over both servo ranges.

    Each stroke starts from the settled home pose at the origin (a fresh state), so the
    table does not depend on the order of the grid. Returns one dict per grid point,
    sorted best first among strokes with |true dheading| <= ``max_abs_dheading_deg``
    (others follow): shoulder_deg, elbow_deg, dx_cm, dy_cm, dheading_deg (true values,
    mean over ``repeats`` consecutive strokes).
    """
    robot = SimRobot(seed=seed, trace=False)
    start = robot.get_state()
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    rows = []
    for s in np.arange(lo[0], hi[0] + 1e-9, step_deg):
        for e in np.arange(lo[1], hi[1] + 1e-9, step_deg):
            robot.set_state(start)
            outs = [robot.perform([s, e]) for _ in range(repeats)]
            rows.append({"shoulder_deg": float(s), "elbow_deg": float(e),
                         "dx_cm": float(np.mean([o.true_dx_cm for o in outs])),
                         "dy_cm": float(np.mean([o.true_dy_cm for o in outs])),
                         "dheading_deg": float(np.mean([o.true_dheading_deg for o in outs]))})
    ok = [r for r in rows if abs(r["dheading_deg"]) <= max_abs_dheading_deg]
    bad = [r for r in rows if abs(r["dheading_deg"]) > max_abs_dheading_deg]
    return sorted(ok, key=lambda r: -r["dx_cm"]) + sorted(bad, key=lambda r: -r["dx_cm"])


def estimator_errors(n_strokes: int = 200, seed: int = 0, estimator: str = "strapdown"
                     ) -> dict[str, np.ndarray]:
    """Estimate minus truth over ``n_strokes`` random strokes (uniform over the servo box),
    one robot that is never reset, noise seeded by ``seed``. Returns arrays (cm, cm, deg)
    under keys dx_cm, dy_cm, dheading_deg, and the true values under true_*."""
    robot = SimRobot(seed=seed, trace=False, estimator=estimator)
    rng = np.random.default_rng(seed + 10_000)
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    out: dict[str, list[float]] = {k: [] for k in (
        "dx_cm", "dy_cm", "dheading_deg", "true_dx_cm", "true_dy_cm", "true_dheading_deg")}
    for _ in range(n_strokes):
        o = robot.perform(rng.uniform(lo, hi))
        for k in ("dx_cm", "dy_cm", "dheading_deg"):
            out[k].append(getattr(o, k) - getattr(o, "true_" + k))
            out["true_" + k].append(getattr(o, "true_" + k))
    return {k: np.asarray(v) for k, v in out.items()}
