"""The MuJoCo model of the one-armed robot: servos, contacts, the IMU site and the ground truth."""

from __future__ import annotations

import math
from importlib import resources
from typing import Any

import numpy as np

from onearm.errors import BadInput, require

SERVO_OFFSET_DEG = 90.0  # servo angle = joint angle + 90 (see module doc)



SERVOS = ("shoulder", "elbow")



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

