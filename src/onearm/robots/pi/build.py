"""From the robot's checked configuration (:mod:`onearm.robots.pi.config`) to its devices:
the PWM outputs of the servos and the MPU6050."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from onearm.errors import require
from onearm.hardware import pwm as pwm_mod
from onearm.hardware.mpu6050 import MPU6050
from onearm.hardware.servo import ServoConfig
from onearm.robots.pi.config import ImuConfig, PwmConfig


def make_outputs(pwm: PwmConfig, cfgs: Sequence[ServoConfig], clock, *,
                 pwm_root=None, closers: list | None = None) -> list:
    """PWM outputs for the servos from the ``[pwm]`` table (checked by the loader);
    each output's ``close`` is appended to ``closers``."""
    closers = closers if closers is not None else []
    if pwm.backend == "sysfs":
        root = pwm_root or pwm.root
        outs = []
        for c in cfgs:
            outs.append(pwm_mod.SysfsPWM(c.channel, chip=pwm.chip, root=root, sleep=clock.sleep))
            closers.append(outs[-1].close)
        return outs
    if pwm.backend == "pca9685":
        smbus2 = require("smbus2", "pi")
        bus = smbus2.SMBus(pwm.bus)
        closers.append(bus.close)
        chip = pwm_mod.PCA9685(bus, pwm.address, pwm.freq_hz, sleep=clock.sleep)
        closers.append(chip.close)
        return [chip.channel(c.channel) for c in cfgs]
    outs = [pwm_mod.GpiozeroPWM(pwm.pins[i]) for i in range(len(cfgs))]  # gpiozero
    closers.extend(o.close for o in outs)
    return outs


def make_imu(bus, imu: ImuConfig, clock) -> MPU6050:
    """The MPU6050 on ``bus`` from the ``[imu]`` table, with its saved gyro bias."""
    dev = MPU6050(bus, sleep=clock.sleep, **imu.driver_kwargs())
    if imu.gyro_bias_rads is not None:
        dev.bias.gyro_rads = np.asarray(imu.gyro_bias_rads, dtype=float)
    return dev

