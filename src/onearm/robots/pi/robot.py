"""The real robot on a Raspberry Pi: two servos on PWM outputs and an MPU6050 on I2C.

:class:`PiRobot` performs the same stroke as the simulator (:class:`onearm.robots.stroke.Stroke`:
rest, the poses towards the command and back home, settle), records the IMU through its FIFO at an even
rate during the whole stroke (rest segments at both ends included), and measures the
stroke with the shared estimator :func:`onearm.sensing.estimate.estimate_stroke`. On the real
robot the ``true_*`` fields of the Outcome are NaN.

Safety: any exception during a stroke (a lost IMU, a bus fault, Ctrl-C) moves the servos
to rest and releases them before it propagates; :meth:`PiRobot.close` does the same and
is idempotent; :meth:`PiRobot.safe_run` also turns SIGTERM (``systemctl stop``) into a
:class:`Terminated` exception so the same safe stop runs.

:func:`onearm.robots.pi.emulated.emulated_pi_robot` builds the whole stack against emulated devices (a fake sysfs
PWM tree and a fake MPU6050 bus) with the MuJoCo simulator as the world; mujoco is only
imported there, so the Pi install needs no simulator.
"""

from __future__ import annotations

import contextlib
import logging
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from onearm.errors import BadInput, HardwareError, require
from onearm.hardware import SystemClock
from onearm.hardware.mpu6050 import MPU6050
from onearm.hardware.servo import Servo, move_together
from onearm.robots import stroke as gaits
from onearm.robots.base import NAN, Outcome
from onearm.robots.pose import relative
from onearm.robots.pi.build import make_imu, make_outputs
from onearm.robots.pi.config import SERVOS, RobotConfig, load_robot_config
from onearm.sensing.estimate import Estimate, estimate_stroke
from onearm.sensing.mpu6050_spec import MPU6050Config
from onearm.sensing.still import StillRule
from onearm.stopping import Terminated, sigterm_raises

__all__ = ["PiRobot", "Terminated"]

log = logging.getLogger(__name__)

STEP_S = 0.02  #: one PWM frame: servo commands and FIFO drains happen this often, s


class PiRobot:
    """Two calibrated servos and an MPU6050 performing one stroke per :meth:`perform`.

    Args:
        servos: shoulder and elbow :class:`~onearm.hardware.servo.Servo`.
        imu: a configured :class:`~onearm.hardware.mpu6050.MPU6050`.
        clock: ``now()``/``sleep(dt_s)``; the servos' clock (wall clock on the Pi).
        gait: the stroke definition, shared with the simulator.
        truth: ``truth() -> (x_m, y_m, yaw_rad)`` of the chassis, only in emulation;
            fills the ``true_*`` fields. None on the real robot (they stay NaN).
        on_close: called last by :meth:`close` (closes buses, removes temp folders).
        lost_imu_s: no new IMU sample for this long during a stroke is a lost IMU, s.
    """

    def __init__(self, servos: Sequence[Servo], imu: MPU6050, clock=None,
                 gait: gaits.Stroke | None = None,
                 truth: Callable[[], tuple[float, float, float]] | None = None,
                 on_close: Callable[[], None] | None = None, lost_imu_s: float = 0.1,
                 trace: bool = True):
        if len(servos) != 2:
            raise BadInput(f"PiRobot needs 2 servos (shoulder, elbow), got {len(servos)}")
        self.servos = list(servos)
        self.imu = imu
        self.clock = clock or servos[0].clock
        self.gait = gait or gaits.Stroke()
        self.truth, self._on_close = truth, on_close
        self.lost_imu_s = max(float(lost_imu_s), 5.0 / imu.sample_rate_hz)
        self.trace = trace
        self.n_servos = 2
        self.limits_deg = np.array([[s.config.min_deg, s.config.max_deg] for s in servos])
        self.home_deg = np.array([s.config.rest_deg for s in servos])
        self.speed_dps = min(s.config.max_speed_dps for s in servos)
        self.state: dict[str, Any] = {}
        self._closed = False

    # --- building --------------------------------------------------------------------

    @classmethod
    def from_config(cls, config: str | Path | dict[str, Any] | RobotConfig, *, bus=None,
                    pwm_root: str | None = None, clock=None) -> "PiRobot":
        """The real robot from a TOML file (see ``examples/pi.toml``), its dict or its
        checked :class:`~onearm.robots.pi.config.RobotConfig`.

        ``bus`` defaults to ``smbus2.SMBus(imu.bus)``; ``pwm_root`` overrides
        ``[pwm] root``.
        """
        rc = load_robot_config(config)
        clock = clock or SystemClock()
        closers: list[Callable[[], None]] = []
        if bus is None:
            smbus2 = require("smbus2", "pi")
            n = rc.imu.bus
            try:
                bus = smbus2.SMBus(n)
            except OSError as exc:
                raise HardwareError(f"cannot open I2C bus {n} (/dev/i2c-{n}: {exc.strerror}): "
                                    "run onearm check for the fix") from None
            closers.append(bus.close)
        try:
            outputs = make_outputs(rc.pwm, rc.servos, clock, pwm_root=pwm_root,
                                   closers=closers)
            servos = [Servo(o, c, clock, n) for o, c, n in zip(outputs, rc.servos, SERVOS)]
            imu = make_imu(bus, rc.imu, clock)
        except BaseException:
            for c in reversed(closers):
                c()
            raise

        def close_all():
            for o in outputs:
                o.close()
            for c in reversed(closers):
                c()

        return cls(servos, imu, clock, gait=rc.stroke, on_close=close_all)

    # --- the stroke ------------------------------------------------------------------

    def perform(self, angles_deg) -> Outcome:
        """One stroke towards ``angles_deg`` (shoulder, elbow; degrees, clamped to the
        limits; NaN entries mean the home angle). On any exception the servos go to
        rest and are released before it propagates.

        The stroke ends when the IMU reads the robot as still (the simulator's rule:
        :meth:`onearm.robots.stroke.Stroke.wait_still`, :class:`onearm.sensing.estimate.StillRule`); if
        it is not still after the gait's ``max_settle_s`` the stroke is unmeasurable and
        ``dx_cm``, ``dy_cm``, ``dheading_deg`` are NaN."""
        if self._closed:
            raise BadInput("the Pi robot is closed: make a new one")
        cmd = self._command(angles_deg)
        try:
            return self._stroke(cmd)
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                log.info("stroke interrupted (%s): safe stop", exc or type(exc).__name__)
            else:
                log.warning("fault during a stroke (%s): safe stop", exc)
            self.safe_stop()
            raise

    def _command(self, angles_deg) -> np.ndarray:
        if isinstance(angles_deg, (str, bytes)):
            raise BadInput(f"servo angles {angles_deg!r}: give 2 numbers, degrees")
        try:
            a = np.asarray(angles_deg, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise BadInput(f"servo angles {angles_deg!r}: give 2 numbers, degrees") from None
        if a.shape != (2,):
            raise BadInput(f"servo angles {list(a)}: give 2 angles (shoulder, elbow), degrees")
        a = np.where(np.isfinite(a), a, self.home_deg)
        return np.clip(a, self.limits_deg[:, 0], self.limits_deg[:, 1])

    def still_rule(self) -> StillRule:
        """The stillness rule for this IMU (noise thresholds at its sample rate)."""
        imu = self.imu
        return StillRule.for_imu(MPU6050Config(sample_hz=imu.sample_rate_hz,
                                               accel_range_g=imu.accel_range_g,
                                               gyro_range_dps=imu.gyro_range_dps),
                                 window_s=self.gait.rest_end_s)

    def _stroke(self, cmd: np.ndarray) -> Outcome:
        clock, imu = self.clock, self.imu
        acc: list[np.ndarray] = []
        gyr: list[np.ndarray] = []
        tr: dict[str, list] = {"time_s": [], "shoulder_deg": [], "elbow_deg": [],
                               "phase": []}
        phase = ["rest"]

        def on_step():
            a, g = imu.read_fifo()
            now = clock.now()
            if len(a):
                acc.append(a)
                gyr.append(g)
                last_sample[0] = now
            elif now - last_sample[0] > self.lost_imu_s:
                raise HardwareError(
                    f"MPU6050 stopped producing samples ({now - last_sample[0]:.2f} s without"
                    " one during a stroke): check its power and wiring")
            if self.trace:
                tr["time_s"].append(round(now - t0, 6))
                tr["shoulder_deg"].append(self.servos[0].angle_deg)
                tr["elbow_deg"].append(self.servos[1].angle_deg)
                tr["phase"].append(phase[0])

        # the stroke starts from the rest pose, whatever happened before
        move_together(self.servos, self.home_deg, STEP_S)
        pose0 = self.truth() if self.truth else None
        imu.start_fifo()
        t0 = clock.now()
        last_sample = [t0]
        reached, at_cmd = cmd.copy(), False
        for name, target, dur in self.gait.phases(self.home_deg, cmd, self.speed_dps):
            phase[0] = name
            start = clock.now()
            move_together(self.servos, target, STEP_S, on_step)
            while (left := dur - (clock.now() - start)) > 1e-9:
                clock.sleep(min(STEP_S, left))
                on_step()
            if not at_cmd and np.array_equal(target, cmd):  # the commanded pose
                reached, at_cmd = np.array([s.angle_deg for s in self.servos]), True

        # hold home until the IMU says the robot is still (the same rule as the simulator)
        def record():
            return (np.concatenate(acc) if acc else np.zeros((0, 3)),
                    np.concatenate(gyr) if gyr else np.zeros((0, 3)))

        def hold(dt_s):
            start = clock.now()
            while (left := dt_s - (clock.now() - start)) > 1e-9:
                clock.sleep(min(STEP_S, left))
                on_step()

        rule = self.still_rule()
        still = self.gait.wait_still(
            lambda: rule.stroke_is_still(*record(), imu.sample_rate_hz,
                                         self.gait.rest_start_s), hold)
        imu.stop_fifo()
        a, g = record()
        try:
            est = estimate_stroke(a, g, imu.sample_rate_hz, self.gait.rest_start_s,
                                  self.gait.rest_end_s)
        except BadInput as exc:
            raise HardwareError(f"IMU record of the stroke is unusable: {exc}") from exc
        if not still:  # still moving after max_settle_s: unmeasurable, the learner skips it
            est = Estimate(NAN, NAN, NAN)
        out = Outcome(angles_deg=reached, dx_cm=est.dx_cm, dy_cm=est.dy_cm,
                      dheading_deg=est.dheading_deg, duration_s=clock.now() - t0,
                      trace=dict(tr, imu_hz=imu.sample_rate_hz, imu_samples=len(a))
                      if self.trace else None)
        if pose0 is not None:
            fwd, left, turn = relative(pose0, self.truth())
            out.true_dx_cm, out.true_dy_cm = 100 * fwd, 100 * left
            out.true_dheading_deg = math.degrees(turn)
        return out

    # --- safety ----------------------------------------------------------------------

    def safe_stop(self) -> None:
        """Servos to rest (rate-limited), then released (no pulses). Never raises; a
        second Ctrl-C during the move to rest skips straight to the release."""
        log.info("safe stop: servos to rest, then released")
        try:
            self.imu.stop_fifo()
        except Exception:  # noqa: BLE001 - the IMU may be the thing that failed
            pass
        try:
            move_together(self.servos, self.home_deg, STEP_S)
        except BaseException:  # noqa: BLE001 - release below whatever happened
            pass
        for s in self.servos:
            try:
                s.release()
            except BaseException:  # noqa: BLE001
                pass

    def close(self) -> None:
        """Rest, release, put the IMU to sleep, close the devices. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.safe_stop()
        self.imu.sleep_mode()
        if self._on_close is not None:
            self._on_close()

    @contextlib.contextmanager
    def safe_run(self):
        """``with robot.safe_run():`` SIGTERM raises :class:`Terminated`; on leaving
        (normally, by an exception or Ctrl-C) the robot is closed: rest, then released."""
        with sigterm_raises("SIGTERM: stopping safely (servos to rest, released)"):
            try:
                yield self
            finally:
                self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- checkpoint ------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        return dict(self.state)

    def set_state(self, state: dict[str, Any]) -> None:
        self.state = dict(state)


# --- building blocks (also used by onearm calibrate and the hardware check) ------------


# --- emulation: the Pi code path against fake devices, the simulator as the world ------


