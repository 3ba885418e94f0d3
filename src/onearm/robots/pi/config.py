"""The robot's TOML (examples/pi.toml), read once, strictly: typed tables, every key checked.

:func:`load_robot_config` is the only reader of the file: :class:`~onearm.robots.pi.robot.
PiRobot`, ``onearm check``, ``onearm calibrate`` and the emulation all take its
:class:`RobotConfig`. Tables and keys:

``[pwm]``
    ``backend`` (``sysfs``, ``pca9685`` or ``gpiozero``), ``root``, ``chip`` (sysfs),
    ``bus``, ``address``, ``freq_hz`` (pca9685), ``pins`` (gpiozero).
``[servo.shoulder]``, ``[servo.elbow]``
    :class:`~onearm.hardware.servo.ServoConfig`'s fields.
``[imu]``
    ``bus``, ``address``, ``accel_range_g``, ``gyro_range_dps``, ``dlpf``,
    ``sample_rate_hz``, ``retries``, ``gyro_bias_rads``.
``[stroke]``
    :class:`~onearm.robots.stroke.StrokeTiming`'s fields, seconds.

An unknown table or key, a value of the wrong type or out of range is a
:class:`~onearm.errors.BadInput` in one wording: ``FILE: [table] key = value is invalid:
the fix`` (``is unknown: use ...`` for names). Imports no simulator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from onearm.config import load_toml
from onearm.errors import BadInput
from onearm.hardware.pwm import PWM_2CHAN_BCM
from onearm.hardware.servo import ServoConfig
from onearm.robots.stroke import StrokeTiming
from onearm.sensing.mpu6050_spec import ACCEL_RANGES_G, ADDRESSES, GYRO_RANGES_DPS

SERVOS = ("shoulder", "elbow")
PWM_BACKENDS = ("sysfs", "pca9685", "gpiozero")
TABLES = ("pwm", "servo", "imu", "stroke")


@dataclass(frozen=True)
class PwmConfig:
    """The ``[pwm]`` table: how pulses reach the servos.

    Attributes:
        backend: ``sysfs`` (kernel hardware PWM), ``pca9685`` (I2C board) or ``gpiozero``
            (software PWM).
        root: sysfs: the PWM class folder.
        chip: sysfs: the pwmchip number (0 on a Pi 3).
        bus: pca9685: I2C bus number.
        address: pca9685: the board's I2C address.
        freq_hz: pca9685: PWM frequency, Hz.
        pins: gpiozero: BCM pins of the shoulder and the elbow.
    """

    backend: str = "sysfs"
    root: str = "/sys/class/pwm"
    chip: int = 0
    bus: int = 1
    address: int = 0x40
    freq_hz: float = 50.0
    pins: tuple[int, ...] = PWM_2CHAN_BCM


@dataclass(frozen=True)
class ImuConfig:
    """The ``[imu]`` table: the MPU6050 on I2C.

    Attributes:
        bus: I2C bus number (``/dev/i2c-1``).
        address: 0x68 (AD0 low) or 0x69 (AD0 high).
        accel_range_g: full scale, +-g (2, 4, 8 or 16).
        gyro_range_dps: full scale, +-deg/s (250, 500, 1000 or 2000).
        dlpf: digital low-pass setting (CONFIG 0..6; 7 as 0).
        sample_rate_hz: FIFO sample rate, Hz.
        retries: tries per I2C transfer.
        gyro_bias_rads: gyro bias from ``onearm calibrate``, rad/s, or None.
        position_m: where the sensor sits, [x, y, z] in m from the chassis origin in the
            sensor's axes (measure it on the robot); the estimator corrects the motion it
            reports for this lever arm. None: no correction (the emulation then uses the
            simulator model's ``imu`` site).
    """

    bus: int = 1
    address: int = 0x68
    accel_range_g: int = 8
    gyro_range_dps: int = 500
    dlpf: int = 3
    sample_rate_hz: float = 200.0
    retries: int = 6
    gyro_bias_rads: tuple[float, ...] | None = None
    position_m: tuple[float, ...] | None = None

    def driver_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~onearm.hardware.mpu6050.MPU6050` (bus aside)."""
        return {"address": self.address, "accel_range_g": self.accel_range_g,
                "gyro_range_dps": self.gyro_range_dps, "dlpf": self.dlpf,
                "sample_rate_hz": self.sample_rate_hz, "retries": self.retries}


@dataclass(frozen=True)
class RobotConfig:
    """The whole robot TOML, typed. ``servos`` is None when the file has no ``[servo]``
    tables and they were not required (the emulation then uses the simulator's)."""

    source: str = "robot config"
    pwm: PwmConfig = field(default_factory=PwmConfig)
    servos: tuple[ServoConfig, ...] | None = None
    imu: ImuConfig = field(default_factory=ImuConfig)
    stroke: StrokeTiming = field(default_factory=StrokeTiming)


def load_robot_config(config: str | Path | dict[str, Any] | RobotConfig | None = None, *,
                      servos_required: bool = True) -> RobotConfig:
    """Read and check a robot TOML (a path, or its already parsed dict).

    Args:
        config: the file, a dict of its tables, a RobotConfig (returned as is) or None
            (every default; then no servos).
        servos_required: the ``[servo.shoulder]`` and ``[servo.elbow]`` tables must be
            there (the real robot); the check and the emulation do without.
    """
    if isinstance(config, RobotConfig):
        return config
    if config is None:
        data, source = {}, "robot config"
    elif isinstance(config, dict):
        data, source = config, "robot config"
    else:
        data, source = load_toml(config), str(config)
    r = _Reader(source)
    r.keys("", data, TABLES, what="table")
    pwm = r.table("pwm", data.get("pwm", {}), PwmConfig)
    if pwm.backend not in PWM_BACKENDS:
        r.fail("pwm", "backend", pwm.backend, f"use {', '.join(PWM_BACKENDS)}", "unknown")
    if len(pwm.pins) != len(SERVOS):
        r.fail("pwm", "pins", list(pwm.pins), "give one BCM pin per servo, e.g. [18, 19]")
    imu = r.table("imu", data.get("imu", {}), ImuConfig)
    _check_imu(r, imu)
    servo_tables = data.get("servo")
    servos = None
    if servo_tables is not None or servos_required:
        servo_tables = r.mapping("servo", servo_tables or {})
        r.keys("servo", servo_tables, SERVOS, what="table")
        for name in SERVOS:
            if name not in servo_tables:
                raise BadInput(f"{source}: has no [servo.{name}] table: add one (see "
                               "examples/pi.toml)")
        servos = tuple(r.table(f"servo.{n}", servo_tables[n], ServoConfig) for n in SERVOS)
    stroke = r.table("stroke", data.get("stroke", {}), StrokeTiming)
    return RobotConfig(source, pwm, servos, imu, stroke)


def _check_imu(r: "_Reader", imu: ImuConfig) -> None:
    if imu.address not in ADDRESSES:
        r.fail("imu", "address", imu.address, "give 0x68 (AD0 low) or 0x69 (AD0 high)")
    if imu.accel_range_g not in ACCEL_RANGES_G:
        r.fail("imu", "accel_range_g", imu.accel_range_g, "give 2, 4, 8 or 16 (g)")
    if imu.gyro_range_dps not in GYRO_RANGES_DPS:
        r.fail("imu", "gyro_range_dps", imu.gyro_range_dps, "give 250, 500, 1000 or 2000 (deg/s)")
    if not 0 <= imu.dlpf <= 7:
        r.fail("imu", "dlpf", imu.dlpf, "give 0..6 (3 = 44 Hz)")
    if imu.retries < 1:
        r.fail("imu", "retries", imu.retries, "give a whole number >= 1")
    if not imu.sample_rate_hz > 0:
        r.fail("imu", "sample_rate_hz", imu.sample_rate_hz, "give a positive rate in Hz, "
               "e.g. 200")
    if imu.gyro_bias_rads is not None and len(imu.gyro_bias_rads) != 3:
        r.fail("imu", "gyro_bias_rads", list(imu.gyro_bias_rads), "give three rates in rad/s "
               "(onearm calibrate writes them)")
    p = imu.position_m
    if p is not None and (len(p) != 3 or not all(math.isfinite(v) and abs(v) <= 1.0 for v in p)):
        r.fail("imu", "position_m", list(p), "give [x, y, z], m from the chassis origin in the "
               "sensor's axes, e.g. [-0.015, 0.0, 0.048]")


class _Reader:
    """Checks tables against their dataclass, every message in the one wording."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, table: str, key: str, value: Any, fix: str, word: str = "invalid"):
        raise BadInput(f"{self.source}: [{table}] {key} = {value!r} is {word}: {fix}")

    def mapping(self, table: str, d: Any) -> dict[str, Any]:
        if not isinstance(d, dict):
            raise BadInput(f"{self.source}: {table} = {d!r} is invalid: it must be a table "
                           f"[{table}]")
        return d

    def keys(self, table: str, d: dict[str, Any], allowed, what: str = "key") -> None:
        for k in d:
            if k not in allowed:
                where = f"[{table}] has" if table else "has"
                raise BadInput(f"{self.source}: {where} unknown {what} {k!r}: use "
                               f"{', '.join(allowed)}")

    def table(self, table: str, d: Any, cls):
        d = self.mapping(table, d)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        self.keys(table, d, tuple(fields))
        kw = {k: self._typed(table, k, v, fields[k]) for k, v in d.items()}
        try:
            return cls(**kw)
        except BadInput as exc:
            raise BadInput(f"{self.source}: [{table}] {exc}") from None

    def _typed(self, table: str, key: str, v: Any, f: dataclasses.Field) -> Any:
        default = f.default
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if "tuple" in kind:  # a list of numbers
            if v is None and "None" in kind:
                return None
            if not isinstance(v, list) or not all(_is_number(x) for x in v):
                self.fail(table, key, v, "give a list of numbers")
            return tuple(int(x) if "int" in kind else float(x) for x in v)
        if isinstance(default, str):
            if not isinstance(v, str):
                self.fail(table, key, v, "give a string in quotes")
            return v
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(v, str):  # an address written "0x68"
                try:
                    v = int(v, 0)
                except ValueError:
                    self.fail(table, key, v, "give a whole number, e.g. 0x68 or 1")
            if isinstance(v, bool) or not isinstance(v, int):
                self.fail(table, key, v, "give a whole number")
            return v
        if isinstance(default, float):
            if not _is_number(v):
                self.fail(table, key, v, "give a finite number")
            return float(v)
        return v


def _is_number(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
