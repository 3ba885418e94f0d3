"""``onearm check``: what the Pi is missing to drive the robot, each with its fix.

:func:`check_hardware` returns a list of :class:`Finding` (empty: all present). Paths, the
access test and the bus are injectable so tests run anywhere.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

from onearm.sensing.mpu6050_spec import ADDRESSES, WHO_AM_I, WHO_AM_I_VALUE

CONFIG_TXT = "/boot/firmware/config.txt"


@dataclass(frozen=True)
class Finding:
    """A missing piece: ``what`` is wrong, ``fix`` says how to put it right."""

    what: str
    fix: str

    def __str__(self) -> str:
        return f"{self.what}: {self.fix}"


def _probe(bus, address: int) -> int | None:
    try:
        return int(bus.read_byte_data(address, WHO_AM_I))
    except OSError:
        return None


def check_hardware(i2c_dev: str = "/dev/i2c-1", pwm_chip: str = "/sys/class/pwm/pwmchip0",
                   open_bus: Callable[[int], object] | None = None, i2c_bus: int = 1,
                   address: int = 0x68,
                   access: Callable[[str, int], bool] = os.access) -> list[Finding]:
    """Check I2C, its permission, the PWM overlay and its permission, and the MPU6050.

    Args:
        i2c_dev: the I2C device node of bus ``i2c_bus``.
        pwm_chip: the kernel PWM chip folder that ``dtoverlay=pwm-2chan`` creates.
        open_bus: ``open_bus(n)`` -> an smbus2-like bus; default ``smbus2.SMBus``.
        address: the address the config expects the sensor at (0x68 or 0x69).
        access: ``os.access``-like permission test.
    """
    out: list[Finding] = []
    if not os.path.exists(i2c_dev):
        out.append(Finding(
            f"I2C is not enabled ({i2c_dev} missing)",
            f"run sudo raspi-config (Interface Options > I2C) or add dtparam=i2c_arm=on to "
            f"{CONFIG_TXT}, then reboot"))
    elif not access(i2c_dev, os.R_OK | os.W_OK):
        out.append(Finding(f"no permission to use {i2c_dev}",
                           "add the user to group i2c (sudo usermod -aG i2c $USER), then log out and back in"))
    else:
        out.extend(_check_sensor(open_bus, i2c_bus, address))
    if not os.path.isdir(pwm_chip):
        out.append(Finding(
            f"the PWM overlay is not loaded ({pwm_chip} missing)",
            f"add dtoverlay=pwm-2chan and dtparam=audio=off to {CONFIG_TXT}, then reboot"))
    elif not access(os.path.join(pwm_chip, "export"), os.W_OK):
        out.append(Finding(
            f"no permission to export PWM channels ({pwm_chip}/export)",
            "add the user to group gpio (sudo usermod -aG gpio $USER) and install the udev rule for /sys/class/pwm "
            "from docs/robot.md, then log out and back in"))
    return out


def _check_sensor(open_bus, i2c_bus: int, address: int) -> list[Finding]:
    if open_bus is None:
        try:
            import smbus2
        except ImportError:
            return [Finding("smbus2 is not installed",
                            "in the onearm clone: pip install -e '.[pi]' (or bash scripts/run check)")]
        open_bus = smbus2.SMBus
    try:
        bus = open_bus(i2c_bus)
    except OSError as exc:
        return [Finding(f"cannot open I2C bus {i2c_bus} ({exc})",
                        "check that I2C is enabled and the user is in group i2c")]
    try:
        found = {a: _probe(bus, a) for a in ADDRESSES}
    finally:
        close = getattr(bus, "close", None)
        if close:
            close()
    other = ADDRESSES[1] if address == ADDRESSES[0] else ADDRESSES[0]
    who = found[address]
    if who == WHO_AM_I_VALUE:
        return []
    if who is not None:
        return [Finding(f"the sensor at {address:#04x} reports WHO_AM_I {who:#04x}, not 0x68",
                        "this is not an MPU6050 (an MPU6500/9250 or a clone); fit a genuine "
                        "MPU6050 board")]
    if found[other] == WHO_AM_I_VALUE:
        return [Finding(f"the MPU6050 answers at {other:#04x}, not at {address:#04x}",
                        f"set address = {other:#04x} in the [imu] table of the config, or "
                        f"tie AD0 {'low' if other == 0x69 else 'high'}")]
    return [Finding("no MPU6050 answers at 0x68 or 0x69",
                    "check the wiring (docs/robot.md): VCC to 3.3 V (pin 17 or 1), GND (pin 9), "
                    "SDA to pin 3, SCL to pin 5; then i2cdetect -y 1 should show 68")]
