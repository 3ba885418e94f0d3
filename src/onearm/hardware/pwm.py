"""PWM outputs for hobby servos (50 Hz, 20 ms period) behind one interface.

Backends:
    :class:`SysfsPWM`: the kernel's hardware PWM through ``/sys/class/pwm`` (jitter-free;
        on a Pi 3 GPIO18/GPIO19 with ``dtoverlay=pwm-2chan`` and ``dtparam=audio=off``).
        The default.
    :class:`PCA9685`: a 16-channel I2C PWM board over an smbus2-like bus; its
        :meth:`PCA9685.channel` gives :class:`PCA9685Channel` outputs.
    :class:`GpiozeroPWM`: gpiozero's ``PWMOutputDevice`` (software-timed on most pin
        factories: jitters, and lgpio rounds duty to whole percent). Last resort.

Every output is a context manager with ``set_pulse_us(pulse_us)``, ``disable()`` (no
pulses: the servo goes limp) and an idempotent ``close()`` that disables it. ``disable``
and ``close`` try every write they need even when one fails (each one alone releases the
servo), then raise the first failure.
"""

from __future__ import annotations

import errno
import math
import os
import time
from pathlib import Path
from typing import Callable, Protocol, runtime_checkable

from onearm.errors import BadInput, HardwareError, require
from onearm.hardware import raise_first, try_each
from onearm.servo_spec import FRAME_S

PERIOD_NS = round(FRAME_S * 1e9)  #: servo frame, ns (50 Hz)

#: The BCM GPIO of each kernel PWM channel that ``dtoverlay=pwm-2chan`` makes on a Pi 3:
#: channel 0 is GPIO18 (header pin 12), channel 1 is GPIO19 (pin 35).
PWM_2CHAN_BCM = (18, 19)


@runtime_checkable
class PWMOutput(Protocol):
    """One PWM output driving one servo."""

    period_ns: int

    def set_pulse_us(self, pulse_us: float) -> None:
        """Emit pulses ``pulse_us`` microseconds wide every period (enables the output)."""
        ...

    def disable(self) -> None:
        """Stop the pulses (duty 0, output disabled): the servo goes limp."""
        ...

    def close(self) -> None:
        """Disable and let go of the output. Idempotent."""
        ...


class PartialRelease(HardwareError):
    """One of an output's release writes failed, but another stopped its pulses: the
    servo is limp all the same."""


def _check_pulse(pulse_us: float, period_ns: int, who: str) -> float:
    try:
        if isinstance(pulse_us, (str, bytes, bool)):
            raise TypeError
        p = float(pulse_us)
    except (TypeError, ValueError):
        raise BadInput(f"{who}: pulse {pulse_us!r} is not a number: give microseconds") from None
    if not math.isfinite(p) or p < 0 or p * 1000 > period_ns:
        raise BadInput(f"{who}: pulse {p!r} us is outside 0..{period_ns / 1000:g} us "
                       "(the PWM period): give a pulse width within the period")
    return p


def _check_int(value, name: str, lo: int, hi: int, fix: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise BadInput(f"{name} {value!r} is invalid: {fix}")
    return value


class _Closing:
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SysfsPWM(_Closing):
    """A kernel PWM channel through sysfs: ``<root>/pwmchip<chip>/pwm<channel>``.

    Args:
        channel: PWM channel, 0 (GPIO18, pin 12) or 1 (GPIO19, pin 35) with pwm-2chan.
        chip: pwmchip number (0 on a Pi 3 with pwm-2chan).
        root: the sysfs PWM class folder; a temporary folder stands in for tests.
        period_ns: PWM period in ns; 20_000_000 (50 Hz) for hobby servos.
        export_timeout_s: how long to wait after exporting for ``pwmN/`` to appear and
            become writable (udev sets the group permissions a few ms later).
        sleep: ``sleep(dt_s)`` used while waiting; injectable so emulated time passes.
    """

    def __init__(self, channel: int, chip: int = 0, root: str | os.PathLike = "/sys/class/pwm",
                 period_ns: int = PERIOD_NS, export_timeout_s: float = 2.0,
                 sleep: Callable[[float], None] = time.sleep):
        self.channel = _check_int(channel, "PWM channel", 0, 15,
                                  "give 0 (GPIO18) or 1 (GPIO19) for dtoverlay=pwm-2chan")
        self.chip = _check_int(chip, "pwmchip", 0, 63, "give the pwmchip number (0 on a Pi 3)")
        self.period_ns = _check_int(period_ns, "PWM period", 1_000_000, 100_000_000,
                                    "give nanoseconds, 20000000 for 50 Hz servos")
        if not (isinstance(export_timeout_s, (int, float)) and 0 < export_timeout_s < 60):
            raise BadInput(f"export_timeout_s {export_timeout_s!r} is invalid: give 0..60 s")
        self.chip_dir = Path(root) / f"pwmchip{chip}"
        self.dir = self.chip_dir / f"pwm{channel}"
        self._sleep = sleep
        self._timeout_s = float(export_timeout_s)
        self._enabled = False
        self._closed = False
        if not self.chip_dir.is_dir():
            raise HardwareError(
                f"PWM chip {self.chip_dir} not found: add dtoverlay=pwm-2chan and "
                "dtparam=audio=off to /boot/firmware/config.txt and reboot")
        self._export()
        self._write_retry("enable", "0")
        self._write_retry("duty_cycle", "0")
        self._write_retry("period", str(self.period_ns))

    def _export(self) -> None:
        if self.dir.is_dir():
            return
        try:
            (self.chip_dir / "export").write_text(f"{self.channel}\n")
        except PermissionError as exc:
            raise HardwareError(
                f"cannot export PWM channel {self.channel} ({self.chip_dir}/export: "
                "permission denied): add the user to group gpio and install the udev "
                "rule in docs/robot.md, or run as root") from exc
        except OSError as exc:
            if not self.dir.is_dir():
                raise HardwareError(f"cannot export PWM channel {self.channel}: {exc}") from exc

    def _write_retry(self, name: str, value: str) -> None:
        """Write an attribute, waiting (bounded) for export and udev to catch up."""
        path = self.dir / name
        deadline_tries = max(3, int(self._timeout_s / 0.005))
        delay = 0.001
        for attempt in range(deadline_tries):
            if path.is_file():
                try:
                    with open(path, "w") as f:
                        f.write(value + "\n")
                    return
                except PermissionError:
                    pass  # udev has not chmod-ed the new attribute yet
            self._sleep(delay)
            delay = min(delay * 2, 0.05)
        raise HardwareError(
            f"PWM {path} did not become writable after export: check that the user is in "
            "group gpio and the udev rule for /sys/class/pwm is installed (docs/robot.md)")

    def _write(self, name: str, value: int) -> None:
        if self._closed:
            raise HardwareError(f"PWM channel {self.channel} is closed")
        try:
            with open(self.dir / name, "w") as f:
                f.write(f"{value}\n")
        except OSError as exc:
            code = errno.errorcode.get(exc.errno, exc.errno) if exc.errno else "?"
            raise HardwareError(f"PWM write {self.dir / name} = {value} failed ({code}: "
                                f"{exc.strerror or exc}); run onearm check") from exc

    def set_pulse_us(self, pulse_us: float) -> None:
        p = _check_pulse(pulse_us, self.period_ns, f"PWM channel {self.channel}")
        self._write("duty_cycle", int(round(p * 1000)))
        if not self._enabled:
            self._write("enable", 1)
            self._enabled = True

    def disable(self) -> None:
        """``enable = 0`` (no pulses), then ``duty_cycle = 0`` (no pulse width, should
        the output stay enabled): each write is tried even if the other fails, so either
        releases the servo. One failed: :class:`PartialRelease` (the servo is limp); both:
        the first failure, the second after it."""
        if self._closed:
            return

        def off() -> None:
            self._write("enable", 0)
            self._enabled = False

        errors = try_each((off, lambda: self._write("duty_cycle", 0)))
        if len(errors) == 1:
            done = "duty_cycle = 0" if self._enabled else "enable = 0"
            raise PartialRelease(f"{errors[0]} ({done} written: no pulses)") from errors[0]
        raise_first(errors)

    def close(self) -> None:
        if self._closed:
            return
        try:
            self.disable()
        finally:
            self._closed = True


# --- PCA9685 ---------------------------------------------------------------------------

MODE1, MODE2, PRESCALE, LED0_ON_L, ALL_LED_OFF_H = 0x00, 0x01, 0xFE, 0x06, 0xFD
MODE1_RESTART, MODE1_AI, MODE1_SLEEP = 0x80, 0x20, 0x10
MODE2_OUTDRV = 0x04
FULL_OFF = 0x10  #: bit 4 of LEDn_OFF_H
OSC_HZ = 25_000_000


class PCA9685(_Closing):
    """A PCA9685 16-channel PWM controller over an smbus2-like ``bus``.

    Args:
        bus: object with ``read_byte_data(addr, reg)`` and ``write_byte_data(addr, reg, v)``
            (an ``smbus2.SMBus(1)`` on a Pi).
        address: I2C address, 0x40 by default (0x40..0x7F with the address jumpers).
        freq_hz: PWM frequency, Hz (50 for servos; 24..1526 possible).
        osc_hz: oscillator frequency, Hz (25 MHz internal; trim it to calibrate).
        sleep: ``sleep(dt_s)`` for the 500 us oscillator start-up.
    """

    def __init__(self, bus, address: int = 0x40, freq_hz: float = 50.0,
                 osc_hz: float = OSC_HZ, sleep: Callable[[float], None] = time.sleep):
        self.address = _check_int(address, "PCA9685 address", 0x40, 0x7F,
                                  "give 0x40..0x7F (0x40 with no address jumpers)")
        if not (isinstance(freq_hz, (int, float)) and 24 <= freq_hz <= 1526):
            raise BadInput(f"PCA9685 frequency {freq_hz!r} Hz is invalid: give 24..1526 Hz "
                           "(50 for servos)")
        self.bus = bus
        self.prescale = int(round(osc_hz / (4096 * freq_hz))) - 1
        self.period_ns = int(round(4096 * (self.prescale + 1) / osc_hz * 1e9))
        self._sleep = sleep
        self._closed = False
        self._channels: dict[int, PCA9685Channel] = {}
        try:
            old = bus.read_byte_data(self.address, MODE1)
            # PRESCALE can only be written while asleep; then wake, wait for the oscillator,
            # and restart to resume the PWM channels.
            sleepy = (old & ~MODE1_RESTART & 0xFF) | MODE1_SLEEP
            bus.write_byte_data(self.address, MODE1, sleepy)
            bus.write_byte_data(self.address, PRESCALE, self.prescale)
            bus.write_byte_data(self.address, MODE2, MODE2_OUTDRV)
            awake = (sleepy & ~MODE1_SLEEP & 0xFF) | MODE1_AI
            bus.write_byte_data(self.address, MODE1, awake)
            sleep(0.0005)
            bus.write_byte_data(self.address, MODE1, awake | MODE1_RESTART)
        except OSError as exc:
            raise HardwareError(f"PCA9685 at {self.address:#04x} does not answer ({exc}): "
                                "check SDA/SCL, power and i2cdetect -y 1") from exc

    def channel(self, n: int) -> "PCA9685Channel":
        """Output ``n`` (0..15) as a :class:`PWMOutput`."""
        _check_int(n, "PCA9685 channel", 0, 15, "give 0..15")
        if n not in self._channels:
            self._channels[n] = PCA9685Channel(self, n)
        return self._channels[n]

    def _set(self, n: int, on: int, off: int) -> None:
        if self._closed:
            raise HardwareError("PCA9685 is closed")
        reg = LED0_ON_L + 4 * n
        try:
            for i, v in enumerate((on & 0xFF, on >> 8, off & 0xFF, off >> 8)):
                self.bus.write_byte_data(self.address, reg + i, v)
        except OSError as exc:
            raise HardwareError(f"PCA9685 at {self.address:#04x}: write failed ({exc})") from exc

    def close(self) -> None:
        """Every channel off, one by one, then all of them at once (ALL_LED_OFF), each
        write tried whatever the others did; the first failure is raised."""
        if self._closed:
            return

        def all_off() -> None:
            try:
                self.bus.write_byte_data(self.address, ALL_LED_OFF_H, FULL_OFF)
            except OSError as exc:
                raise HardwareError(f"PCA9685 at {self.address:#04x}: write of ALL_LED_OFF "
                                    f"failed ({exc})") from exc

        try:
            raise_first(try_each([ch.disable for ch in self._channels.values()] + [all_off]))
        finally:
            self._closed = True


class PCA9685Channel(_Closing):
    """One PCA9685 output; pulses are quantized to period/4096 (about 4.9 us at 50 Hz)."""

    def __init__(self, chip: PCA9685, n: int):
        self.chip, self.n, self.period_ns = chip, n, chip.period_ns
        self._closed = False

    def set_pulse_us(self, pulse_us: float) -> None:
        p = _check_pulse(pulse_us, self.period_ns, f"PCA9685 channel {self.n}")
        off = min(4095, int(round(p * 1000 / self.period_ns * 4096)))
        self.chip._set(self.n, 0, off)

    def disable(self) -> None:
        if not self._closed and not self.chip._closed:
            self.chip._set(self.n, 0, FULL_OFF << 8)

    def close(self) -> None:
        if not self._closed:
            try:
                self.disable()
            finally:
                self._closed = True


class GpiozeroPWM(_Closing):
    """gpiozero ``PWMOutputDevice`` at 50 Hz on ``pin`` (software-timed: it jitters).

    Args:
        pin: BCM GPIO number, e.g. 18.
        pin_factory: a gpiozero pin factory (``MockFactory(pin_class=MockPWMPin)`` in tests).
    """

    def __init__(self, pin: int, pin_factory=None, period_ns: int = PERIOD_NS):

        gpiozero = require("gpiozero", "gpio")
        self.period_ns = _check_int(period_ns, "PWM period", 1_000_000, 100_000_000,
                                    "give nanoseconds, 20000000 for 50 Hz servos")
        self._dev = gpiozero.PWMOutputDevice(pin, frequency=1e9 / period_ns,
                                             pin_factory=pin_factory)
        self._closed = False

    def set_pulse_us(self, pulse_us: float) -> None:
        p = _check_pulse(pulse_us, self.period_ns, "gpiozero PWM")
        self._dev.value = p * 1000 / self.period_ns

    def disable(self) -> None:
        if not self._closed:
            self._dev.value = 0

    def close(self) -> None:
        if not self._closed:
            try:
                raise_first(try_each((self.disable, self._dev.close)))
            finally:
                self._closed = True
