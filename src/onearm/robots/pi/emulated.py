"""The Pi robot on emulated devices: fake sysfs PWM and a fake MPU6050 bus driven by the MuJoCo simulator, so the whole Pi code path runs on a laptop. Imports MuJoCo."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from onearm.hardware import raise_first, try_each
from onearm.hardware.fakes import (
    EmulatedClock,
    FakeMPU6050Bus,
    FakePWMTree,
    StreamSource,
)
from onearm.hardware.servo import Servo, ServoConfig
from onearm.robots.base import NAN
from onearm.robots.pi.build import make_imu, make_outputs
from onearm.robots.pi.config import SERVOS, PwmConfig, load_robot_config
from onearm.robots.pi.robot import PiRobot
from onearm.sensing.mpu6050_model import MPU6050Model
from onearm.sensing.mpu6050_spec import G, MPU6050Config
from onearm.servo_spec import SG90

#: How often the emulated world pushes its motion to the fake MPU6050's sample stream,
#: seconds of physics (1 kHz, five times the fake's 200 Hz; the physics step is finer).
PUSH_S = 0.001


class EmulatedWorld:
    """Reads the servo pulses from a fake sysfs tree, drives
    :class:`~onearm.robots.sim.physics.SimPhysics` with them, and pushes its true IMU
    values into a sample source, as emulated time advances (an
    :class:`~onearm.hardware.fakes.EmulatedClock` listener).

    A channel with no pulse (released) keeps its last target: the sim servo cannot go
    limp, which is the safe side for a test.
    """

    def __init__(self, physics, tree, source, channels=(0, 1), accel_bias_mps2=(0, 0, 0)):
        self.physics, self.tree, self.source = physics, tree, source
        self.channels = tuple(channels)
        self.accel_bias = np.asarray(accel_bias_mps2, dtype=float)
        self.t0_sim = float(physics.data.time)
        self.t = 0.0
        self._push(0.0)

    def servo_targets_deg(self) -> np.ndarray:
        """The angles the servos' pulses command (the SG90's map,
        :data:`onearm.servo_spec.SG90`), degrees; NaN for a released servo."""
        out = []
        for ch in self.channels:
            p = self.tree.pulse_us(ch)
            out.append(SG90.horn_deg(p) if p > 0 else NAN)
        return np.array(out)

    def _push(self, t: float) -> None:
        a, g = self.physics.read_imu()
        self.source.push(t, a + self.accel_bias, g)

    def __call__(self, t_s: float) -> None:
        """Simulate up to the first physics step ending at or after ``t_s``: the sensor
        ticking at ``t_s`` reads the step that holds it (a physics step's values belong to
        the interval it ends, :class:`~onearm.hardware.fakes.StreamSource`). The motion is
        pushed to the sensor every ``PUSH_S`` of physics (and at that last step), each
        push the mean over its interval (:meth:`SimPhysics.read_imu`)."""
        ph = self.physics
        ph.set_targets_deg(self.servo_targets_deg())
        n = int(math.ceil((t_s - self.t) / ph.dt - 1e-9))
        if n <= 0:
            return

        every = max(1, round(PUSH_S / ph.dt))

        def rec(k):  # every PUSH_S of physics, and the step that holds t_s
            if (k + 1) % every == 0 or k == n - 1:
                self._push(float(ph.data.time) - self.t0_sim)

        ph.advance(n * ph.dt, rec)
        self.t = float(ph.data.time) - self.t0_sim

    def pose(self) -> tuple[float, float, float]:
        return self.physics.chassis_pose()



def emulated_pi_robot(seed: int = 0, config=None, *, pwm_root=None, xml_path=None,
                      bus_faults=None, cls=PiRobot) -> PiRobot:
    """The whole Pi stack against emulated devices, the MuJoCo simulator as the world.

    Args:
        seed: seeds the sensor noise and bias of the fake MPU6050.
        config: pi TOML (path or dict); default: calibration matching the simulator
            (the SG90's pulse map and rated speed, :mod:`onearm.servo_spec`; rest at the
            model's home pose) and the IMU's
            position (``[imu] position_m``) from the model's ``imu`` site.
        pwm_root: folder for the fake sysfs tree (a temporary one, removed on close,
            if None).
        bus_faults: ``bus_faults(fake_bus)`` called after set-up, to inject faults.
    """
    from onearm.robots.sim.physics import SimPhysics
    from onearm.robots.sim.robot import imu_position_m

    physics = SimPhysics(xml_path)
    rc = load_robot_config(config, servos_required=False)
    if rc.servos is None:
        lo, hi = physics.limits_deg[:, 0], physics.limits_deg[:, 1]
        rc = dataclasses.replace(rc, servos=tuple(
            ServoConfig(channel=i, min_deg=float(lo[i]), max_deg=float(hi[i]),
                        rest_deg=float(physics.home_deg[i]))  # the SG90's map and speed
            for i in range(len(SERVOS))))
    cfgs = rc.servos
    # the lever arm the estimator corrects for: the config's, else the model's imu site
    position = (np.asarray(rc.imu.position_m) if rc.imu.position_m is not None
                else imu_position_m(physics))
    rng = np.random.default_rng(seed)
    model = MPU6050Model(rng, MPU6050Config(sample_hz=rc.imu.sample_rate_hz))
    tree = FakePWMTree(pwm_root)
    source = StreamSource()
    world = EmulatedWorld(physics, tree, source, [c.channel for c in cfgs],
                          accel_bias_mps2=model.accel_bias_ms2)
    c = model.config  # the chip's noise densities, filtered by its DLPF in the fake
    bus = FakeMPU6050Bus(source, address=rc.imu.address,
                         accel_noise_density=c.accel_noise_ug_rthz * 1e-6 * G,
                         gyro_noise_density=math.radians(c.gyro_noise_dps_rthz),
                         gyro_bias_rads=model.gyro_bias_rads, rng=rng)
    clock = EmulatedClock()
    # pins first (what the servos are told), then physics, then the sensor sampling it
    clock.listeners += [tree.service, world, bus.advance_to]
    outputs = make_outputs(PwmConfig(), cfgs, clock, pwm_root=tree.root)  # the fake sysfs tree
    servos = [Servo(o, c, clock, n) for o, c, n in zip(outputs, cfgs, SERVOS)]
    imu = make_imu(bus, rc.imu, clock)
    if bus_faults is not None:
        bus_faults(bus)

    def close_all():  # every output tried, whatever the others do
        try:
            raise_first(try_each(o.close for o in outputs))
        finally:
            tree.service(clock.now())  # record the final (released) pulses
            tree.cleanup()

    robot = cls(servos, imu, clock, gait=rc.stroke, truth=world.pose,
                on_close=close_all, imu_position_m=position)
    robot.devices = {"tree": tree, "bus": bus, "world": world, "clock": clock}
    return robot

