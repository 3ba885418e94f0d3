"""From the robot's TOML to its devices: PWM outputs, servos, the MPU6050 and the stroke timing."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from onearm.errors import BadInput, require
from onearm.hardware import pwm as pwm_mod
from onearm.hardware.mpu6050 import MPU6050
from onearm.hardware.servo import ServoConfig
from onearm.robots import stroke as gaits


def _load(config) -> dict[str, Any]:
    if isinstance(config, dict):
        return config
    p = Path(config)
    try:
        return tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise BadInput(f"robot config {p} not found: give --robot-config examples/pi.toml "
                       "or a copy of it") from None
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"robot config {p} is not valid TOML: {exc}") from None



def make_outputs(pwm: dict[str, Any], cfgs: Sequence[ServoConfig], clock, *,
                 pwm_root=None, closers: list | None = None) -> list:
    """PWM outputs for the servos from the ``[pwm]`` table."""

    backend = pwm.get("backend", "sysfs")
    closers = closers if closers is not None else []
    if backend == "sysfs":
        root = pwm_root or pwm.get("root", "/sys/class/pwm")
        outs = []
        for c in cfgs:
            outs.append(pwm_mod.SysfsPWM(c.channel, chip=int(pwm.get("chip", 0)), root=root,
                                         sleep=clock.sleep))
            closers.append(outs[-1].close)
        return outs
    if backend == "pca9685":
        smbus2 = require("smbus2", "pi")
        bus = smbus2.SMBus(int(pwm.get("bus", 1)))
        closers.append(bus.close)
        chip = pwm_mod.PCA9685(bus, int(pwm.get("address", 0x40)),
                               float(pwm.get("freq_hz", 50.0)), sleep=clock.sleep)
        closers.append(chip.close)
        return [chip.channel(c.channel) for c in cfgs]
    if backend == "gpiozero":
        pins = pwm.get("pins", [18, 19])
        outs = [pwm_mod.GpiozeroPWM(int(pins[i])) for i in range(len(cfgs))]
        closers.extend(o.close for o in outs)
        return outs
    raise BadInput(f"[pwm] backend = {backend!r} is unknown: use sysfs, pca9685 or gpiozero")



IMU_FIELDS = ("bus", "address", "accel_range_g", "gyro_range_dps", "dlpf", "sample_rate_hz",
              "retries", "gyro_bias_rads", "position_m")



def make_imu(bus, imu_cfg: dict[str, Any], clock) -> MPU6050:
    """The MPU6050 from the ``[imu]`` table (``bus`` there is the I2C bus number)."""
    unknown = set(imu_cfg) - set(IMU_FIELDS)
    if unknown:
        raise BadInput(f"[imu] has unknown field(s) {', '.join(sorted(unknown))}: use "
                       f"{', '.join(IMU_FIELDS)}")
    kw = {k: imu_cfg[k] for k in ("address", "accel_range_g", "gyro_range_dps", "dlpf",
                                   "sample_rate_hz", "retries") if k in imu_cfg}
    imu = MPU6050(bus, sleep=clock.sleep, **kw)
    if "gyro_bias_rads" in imu_cfg:
        imu.bias.gyro_rads = np.asarray(imu_cfg["gyro_bias_rads"], dtype=float)
    return imu



def make_gait(data: dict[str, Any]) -> gaits.Stroke:
    st = data.get("stroke", {})
    try:
        return gaits.Stroke(**st)
    except TypeError:
        raise BadInput(f"[stroke] fields {sorted(st)}: use rest_start_s, settle_s, "
                       "rest_end_s, settle_end_s (seconds)") from None

