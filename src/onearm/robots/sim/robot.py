"""The MuJoCo physics model of the robot (``assets/onearm.xml``) as a :class:`Robot`.

Two layers:

* :class:`SimPhysics` is the robot's body: servo targets in, physics, raw sensor values
  out, step by step. It is what an emulated Pi (fake PWM + fake MPU6050) drives::

      phys = SimPhysics()                      # deterministic; noise is the IMU model's
      phys.set_targets_deg([60, 120])          # servo angles, degrees, 0..180
      phys.advance(0.5)                        # simulate 0.5 s
      acc, gyr = phys.read_imu()
      # acc: true specific force at the MPU6050 site, m/s^2 (gravity included)
      # gyr: true angular velocity at the site, rad/s

  Feed those values to :class:`onearm.sensing.mpu6050_model.MPU6050Model` to get register counts.
  Each servo is a DC motor behind a proportional controller with a deadband (MuJoCo's
  ``dcmotor``; docs/simulator.md). A NaN target keeps the previous target (the servo
  holds its pose).

* :class:`SimRobot` performs one stroke per generation (see :mod:`onearm.robots.stroke`), measures
  it with the MPU6050 model and :func:`onearm.sensing.estimate.estimate_stroke`, and returns an
  :class:`Outcome` with the estimate, the ground truth and a 50 Hz trace.

Servo convention: servo angle (deg) = joint angle (deg) + 90, so the model's joint range
-90..90 deg is the servo's 0..180 deg; ``limits_deg`` is read from the model.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from onearm.errors import BadInput
from onearm.robots import stroke as gaits
from onearm.robots.base import Outcome
from onearm.robots.sim.params import SimParams
from onearm.robots.sim.physics import SimPhysics
from onearm.sensing.mpu6050_model import MPU6050Model
from onearm.sensing.mpu6050_spec import G, MPU6050Config
from onearm.sensing.still import StillRule
from onearm.servo_spec import ramp

TRACE_HZ = 50.0


class SimRobot:
    """The physics robot: one stroke per :meth:`perform` (see :mod:`onearm.robots.stroke`).

    Args:
        seed: seed for the sensor-noise generator, or
        rng: a ``numpy.random.Generator`` to draw sensor biases and noise from.
        imu: MPU6050 configuration (sample rate, ranges, noise).
        gait: the stroke definition; default :class:`onearm.robots.stroke.StrokeTiming`.
        trace: include a 50 Hz trace in each Outcome.
        xml_path: MJCF file; default the packaged model.
        params: the robot's physical parameters, a variant
            (:func:`onearm.robots.sim.params.make_params`); default the nominal robot.
            Its IMU scale factors and biases apply to the true values before the MPU6050
            model (misalignment is the model's ``imu`` site orientation).
        timestep_s: override the physics step, seconds (convergence checks).
    """

    def __init__(self, seed: int | None = 0, rng: np.random.Generator | None = None,
                 imu: MPU6050Config | None = None, gait: "gaits.StrokeTiming | None" = None,
                 trace: bool = True, xml_path: str | None = None,
                 params: SimParams | None = None,
                 timestep_s: float | None = None):
        self.physics = SimPhysics(xml_path, params, timestep_s)
        self.params = self.physics.params
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.imu = MPU6050Model(self.rng, imu)
        p = self.params
        self._acc_scale, self._gyr_scale = p["imu_accel_scale"], p["imu_gyro_scale"]
        self._acc_bias = np.asarray(p["imu_accel_bias_mg"]) * 1e-3 * G
        self._gyr_bias = np.deg2rad(np.asarray(p["imu_gyro_bias_dps"]))
        self.gait = gait or gaits.StrokeTiming()
        self.trace = trace
        self.limits_deg = self.physics.limits_deg.copy()
        self.n_servos = 2
        #: called with no arguments after every physics step of a stroke, or None (the
        #: Gymnasium env's video frames, :mod:`onearm.env`)
        self.on_step = None
        self._closed = False

    # -- the stroke -------------------------------------------------------------------
    def perform(self, angles_deg) -> Outcome:
        """One stroke towards ``angles_deg`` (shoulder, elbow; degrees, clamped), by the
        stroke driver shared with the Pi (:func:`onearm.robots.stroke.perform_stroke`).

        The stroke ends when the IMU reads the robot as still (:meth:`onearm.robots.stroke.
        StrokeTiming.wait_still`, :class:`onearm.sensing.still.StillRule`). If it is still moving
        after the gait's ``max_settle_s``, the stroke is unmeasurable: ``dx_cm``,
        ``dy_cm`` and ``dheading_deg`` are NaN (the ``true_*`` fields are filled as
        always); learners skip such strokes. The estimate is of the chassis origin's
        motion: the IMU's lever arm is the model's ``imu`` site (:func:`imu_position_m`)."""
        if self._closed:
            raise BadInput("the simulated robot is closed: make a new SimRobot")
        ph = self.physics
        ph.set_targets_deg(ph.home_deg)
        cmd = ph.clamp_deg(angles_deg)  # NaN -> home: the servo holds its pose
        body = _SimBody(self)
        rule = StillRule.for_imu(self.imu.config, window_s=self.gait.rest_end_s)
        out = gaits.perform_stroke(self.gait, body, cmd, rule, imu_position_m=imu_position_m(ph))
        out.trace = body.tr if self.trace else None
        return out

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


def imu_position_m(physics) -> np.ndarray:
    """The IMU's position from the chassis origin in the sensor's axes, m: the model's
    ``imu`` site (``assets/onearm.xml``), the one place it is written down."""
    m = physics.model
    sid = m.site("imu").id
    rot = np.empty(9)
    physics._mj.mju_quat2Mat(rot, m.site_quat[sid])  # site axes in chassis axes
    return rot.reshape(3, 3).T @ np.asarray(m.site_pos[sid], dtype=float)


class _SimBody:
    """The simulator as a :class:`onearm.robots.stroke.StrokeBody`: servo targets held in
    physics time, the true IMU values read every ``1 / sample_hz`` and measured through the
    MPU6050 model as the stillness checks ask for them, a 50 Hz trace."""

    def __init__(self, robot: SimRobot):
        self.robot, self.ph = robot, robot.physics
        ph = self.ph
        self.home_deg = ph.home_deg
        # open-loop phase timing at the datasheet speed, as the Pi does it: a loaded or
        # under-volted servo is slower than that, and the stroke shows it
        self.speed_dps = ph.rated_speed_dps
        self.every = max(1, int(round(1.0 / (robot.imu.config.sample_hz * ph.dt))))
        self.sample_hz = 1.0 / (self.every * ph.dt)
        self.tr_every = max(1, int(round(1.0 / (TRACE_HZ * ph.dt))))
        # coarse steps in the air only where no IMU sample or trace row falls inside one
        self.coarse = self.every % ph.air_ticks == 0 and self.tr_every % ph.air_ticks == 0
        self.a_meas: list[np.ndarray] = []
        self.g_meas: list[np.ndarray] = []
        self.tr: dict[str, list] = {k: [] for k in (
            "time_s", "x_m", "y_m", "z_m", "yaw_deg", "pitch_deg", "shoulder_deg",
            "elbow_deg", "shoulder_xyz_m", "elbow_xyz_m", "tip_xyz_m", "tip_contact", "phase")}
        self.steps, self.phase, self.t0 = 0, "rest", 0.0
        self._sample, self._trace = ph.sample_imu, robot.trace

    def begin(self) -> None:
        self.ph.imu_samples()  # samples an earlier stroke took and did not read are not ours
        self.ph.align()
        self.ph.set_targets_deg(self.ph.home_deg)
        self.command = np.asarray(self.ph.home_deg, dtype=float)
        self.t0 = float(self.ph.data.time)

    def _rec(self, k) -> None:
        """After every physics tick: the IMU every ``every`` ticks, the trace every
        ``tr_every``, the robot's ``on_step``."""
        self.steps = steps = self.steps + 1
        if steps % self.every == 0:
            self._sample()
        if self._trace and steps % self.tr_every == 0:
            self.robot._trace_row(self.tr, self.t0, self.phase)
        if self.robot.on_step is not None:
            self.robot.on_step()

    def hold_pose(self, phase: str, target_deg, duration_s: float) -> None:
        """Ramp the servo commands to ``target_deg`` at the rated speed, one PWM frame
        (``FRAME_S``) at a time, as the Pi's servos are commanded, then hold until
        ``duration_s`` has passed."""
        self.phase = phase
        target = np.asarray(target_deg, dtype=float)
        poses = ramp(self.command, target, self.speed_dps, gaits.FRAME_S)
        for pose in poses:
            self.ph.set_targets_deg(pose)
            self.ph.advance(gaits.FRAME_S, self._rec, self.coarse)
        self.command = target
        if duration_s - len(poses) * gaits.FRAME_S > 1e-9:
            self.ph.advance(duration_s - len(poses) * gaits.FRAME_S, self._rec, self.coarse)

    def record(self) -> tuple[np.ndarray, np.ndarray]:
        acc, gyr = self.ph.imu_samples()  # measure only the new samples: noise in order
        if len(acc):
            r = self.robot  # the variant's IMU scale and bias, then the chip's model
            am, gm = r.imu.measure(acc * r._acc_scale + r._acc_bias,
                                   gyr * r._gyr_scale + r._gyr_bias)
            self.a_meas.append(am)
            self.g_meas.append(gm)
        if not self.a_meas:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return np.concatenate(self.a_meas), np.concatenate(self.g_meas)

    def servo_deg(self) -> np.ndarray:
        return self.ph.servo_deg()

    def end(self) -> None:
        pass

    def elapsed_s(self) -> float:
        return float(self.ph.data.time) - self.t0

    def truth(self) -> tuple[float, float, float]:
        return self.ph.chassis_pose()
