"""Emulated devices: the bytes and pulses the real ones would see, on any computer.

:class:`EmulatedClock`
    ``now()``/``sleep(dt_s)`` like :class:`~onearm.hardware.SystemClock`, but sleeping
    advances emulated time and calls the listeners (fake devices, the simulator).
:class:`FakePWMTree`
    A temporary folder laid out like ``/sys/class/pwm/pwmchip0``: writing a channel
    number to ``export`` creates ``pwmN/{period,duty_cycle,enable,polarity}`` (optionally
    late, as udev does); :meth:`FakePWMTree.pulse_us` decodes the pulse a servo would see.
:class:`FakePCA9685Bus`
    The PCA9685 register map behind ``read_byte_data``/``write_byte_data``.
:class:`FakeMPU6050Bus`
    The MPU6050 register map behind the smbus2 interface, fed by a *sample source*
    ``source(t_s) -> (accel_mps2, gyro_rads)`` (sensor frame, specific force), with a
    FIFO that fills at the configured sample rate as emulated time advances, and
    injectable faults.

The register maps here are written from the datasheets independently of the drivers, so
a wrong register or bit in a driver shows up as a failing test.
"""

from __future__ import annotations

import errno
import math
import os
import shutil
import tempfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from onearm.sensing.mpu6050_spec import ACCEL_LSB_PER_G, GYRO_LSB_PER_DPS, G



class EmulatedClock:
    """Emulated time in seconds. ``sleep(dt)`` advances it and calls every listener
    ``listener(t_s)`` in the order added (put the simulator first, the devices after)."""

    def __init__(self, t0_s: float = 0.0):
        self.t = float(t0_s)
        self.listeners: list[Callable[[float], None]] = []

    def now(self) -> float:
        return self.t

    def sleep(self, dt_s: float) -> None:
        if dt_s > 0:
            self.t += float(dt_s)
        for f in self.listeners:
            f(self.t)


# --- sysfs PWM ---------------------------------------------------------------------------


@dataclass
class PWMState:
    """One exported channel as the kernel would drive it: ns and enable flag."""

    period_ns: int
    duty_ns: int
    enabled: bool


class FakePWMTree:
    """A folder standing in for ``/sys/class/pwm`` with ``pwmchip<chip>`` inside.

    Args:
        root: folder to build in; a fresh temporary folder if None (removed by
            :meth:`cleanup`).
        npwm: channels the chip has (2 with pwm-2chan).
        export_delay: :meth:`service` calls before an exported ``pwmN/`` appears.
        attr_delay: further calls before its attribute files appear (the udev race).

    The driver sees plain files, so the tree reacts in :meth:`service`, which the
    emulated clock (or a test's ``sleep``) calls. Each call records every channel's
    pulse in :attr:`history` (``(t_s, channel, pulse_us)``): what the servo saw.
    """

    def __init__(self, root: str | os.PathLike | None = None, chip: int = 0, npwm: int = 2,
                 export_delay: int = 0, attr_delay: int = 0):
        self._own = root is None
        self.root = Path(tempfile.mkdtemp(prefix="fake-pwm-") if root is None else root)
        self.chip_dir = self.root / f"pwmchip{chip}"
        self.chip_dir.mkdir(parents=True, exist_ok=True)
        for name in ("export", "unexport"):
            (self.chip_dir / name).write_text("")
        (self.chip_dir / "npwm").write_text(f"{npwm}\n")
        self.npwm, self.export_delay, self.attr_delay = npwm, export_delay, attr_delay
        self._pending: dict[int, int] = {}  # channel -> service calls until created
        self.history: list[tuple[float, int, float]] = []
        self.t = 0.0

    def service(self, t_s: float | None = None) -> None:
        """Act on writes to export/unexport and record the pulses now on the pins."""
        if t_s is not None:
            self.t = t_s
        for name in ("export", "unexport"):
            f = self.chip_dir / name
            text = f.read_text().strip()
            if not text:
                continue
            f.write_text("")
            ch = int(text.split()[-1])
            if not 0 <= ch < self.npwm:
                continue
            if name == "export" and not (self.chip_dir / f"pwm{ch}").exists():
                self._pending[ch] = self.export_delay + self.attr_delay
            elif name == "unexport":
                shutil.rmtree(self.chip_dir / f"pwm{ch}", ignore_errors=True)
        for ch in list(self._pending):
            left = self._pending[ch]
            d = self.chip_dir / f"pwm{ch}"
            if left <= self.attr_delay:
                d.mkdir(exist_ok=True)
            if left == 0:
                for attr, v in (("period", "0"), ("duty_cycle", "0"), ("enable", "0"),
                                ("polarity", "normal")):
                    (d / attr).write_text(v + "\n")
                del self._pending[ch]
            else:
                self._pending[ch] = left - 1
        for ch in range(self.npwm):
            if self.exported(ch):
                self.history.append((self.t, ch, self.pulse_us(ch)))

    def sleep(self, dt_s: float) -> None:
        """A ``sleep`` for drivers under test: services the tree."""
        self.service(self.t + dt_s)

    def exported(self, ch: int) -> bool:
        return (self.chip_dir / f"pwm{ch}" / "enable").is_file()

    def state(self, ch: int) -> PWMState | None:
        """The channel's period, duty and enable, or None if not exported."""
        if not self.exported(ch):
            return None
        d = self.chip_dir / f"pwm{ch}"
        rd = lambda n: (d / n).read_text().strip()  # noqa: E731
        s = PWMState(int(rd("period")), int(rd("duty_cycle")), rd("enable") == "1")
        if s.duty_ns > s.period_ns:
            raise ValueError(f"pwm{ch}: duty_cycle {s.duty_ns} > period {s.period_ns} ns; "
                             "the kernel would reject this write (EINVAL)")
        return s

    def pulse_us(self, ch: int) -> float:
        """Pulse width the servo on channel ``ch`` receives, µs; 0 when off/limp."""
        s = self.state(ch)
        if s is None or not s.enabled or s.period_ns == 0:
            return 0.0
        return s.duty_ns / 1000.0

    def cleanup(self) -> None:
        if self._own:
            shutil.rmtree(self.root, ignore_errors=True)


# --- PCA9685 -----------------------------------------------------------------------------


class FakePCA9685Bus:
    """A PCA9685 at ``address`` behind ``read_byte_data``/``write_byte_data``.

    Power-on: MODE1 0x11 (asleep, ALLCALL), PRESCALE 0x1E. PRESCALE writes only take while
    asleep (datasheet 7.3.5). :meth:`pulse_us` decodes LEDn_ON/OFF into µs.
    """

    def __init__(self, address: int = 0x40, osc_hz: float = 25e6):
        self.address, self.osc_hz = address, osc_hz
        self.regs = bytearray(256)
        self.regs[0x00], self.regs[0xFE] = 0x11, 0x1E
        for n in range(16):
            self.regs[0x06 + 4 * n + 3] = 0x10  # full off
        self.writes: list[tuple[int, int]] = []

    def _check(self, addr: int) -> None:
        if addr != self.address:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")

    def read_byte_data(self, addr: int, reg: int) -> int:
        self._check(addr)
        return self.regs[reg]

    def write_byte_data(self, addr: int, reg: int, value: int) -> None:
        self._check(addr)
        self.writes.append((reg, value))
        if reg == 0xFE:
            if self.regs[0x00] & 0x10:
                self.regs[reg] = max(3, value)
            return
        if reg == 0x00:
            value &= ~0x80 & 0xFF  # RESTART self-clears
        self.regs[reg] = value

    @property
    def period_us(self) -> float:
        return 4096 * (self.regs[0xFE] + 1) / self.osc_hz * 1e6

    def pulse_us(self, n: int) -> float:
        if self.regs[0x00] & 0x10:
            return 0.0
        r = self.regs[0x06 + 4 * n: 0x06 + 4 * n + 4]
        if r[3] & 0x10:
            return 0.0
        on, off = r[0] | (r[1] & 0x0F) << 8, r[2] | (r[3] & 0x0F) << 8
        return ((off - on) % 4096) / 4096 * self.period_us


# --- MPU6050 -----------------------------------------------------------------------------

SampleSource = Callable[[float], tuple]

# Scale factors by AFS_SEL / FS_SEL; the register map below is written from the datasheet
# apart from the driver, and tests/test_mpu6050_spec.py pins these figures to it.
_ACCEL_LSB_PER_G = tuple(ACCEL_LSB_PER_G.values())
_GYRO_LSB_PER_DPS = tuple(GYRO_LSB_PER_DPS.values())


def at_rest(accel_mps2=(0.0, 0.0, G), gyro_rads=(0.0, 0.0, 0.0)) -> SampleSource:
    """A source for a sensor lying still (z up by default)."""
    a, g = np.asarray(accel_mps2, float), np.asarray(gyro_rads, float)
    return lambda t: (a, g)


class StreamSource:
    """A source fed sample by sample (e.g. by the simulator after each physics step):
    ``push(t_s, accel_mps2, gyro_rads)``; ``source(t)`` returns the latest sample at or
    before ``t`` (zero-order hold), or the rest value before the first."""

    def __init__(self, rest=(np.array([0.0, 0.0, G]), np.zeros(3)), keep: int = 4096):
        self._buf: deque = deque(maxlen=keep)
        self.rest = rest

    def push(self, t_s: float, accel_mps2, gyro_rads) -> None:
        self._buf.append((t_s, np.asarray(accel_mps2, float), np.asarray(gyro_rads, float)))

    def __call__(self, t_s: float):
        best = None
        for t, a, g in reversed(self._buf):
            if t <= t_s + 1e-12:
                best = (a, g)
                break
        return best if best is not None else (self._buf[0][1:] if self._buf else self.rest)


class FakeMPU6050Bus:
    """An MPU6050 at ``address`` behind ``read_byte_data``, ``write_byte_data`` and
    ``read_i2c_block_data``, sampling ``source`` at the configured rate.

    Time: call :meth:`advance_to` (an :class:`EmulatedClock` listener) so samples are
    taken at ``k / rate`` seconds; the FIFO (1024 bytes) fills with them.

    Faults (all raise ``OSError`` from the bus like a Linux I2C adapter):
        ``fail_next(n, err)``: the next ``n`` transfers fail with ``err`` (121 default).
        ``stuck = True``: every transfer times out (errno 110).
        ``who_am_i``: the value WHO_AM_I reads (0x68 for a genuine part).
        ``stop_after(n)``: after ``n`` more transfers the chip stops answering (121).
        ``halt_sampling = True``: the chip answers but takes no new samples.

    Args:
        source: ``source(t_s) -> (accel_mps2 (3,), gyro_rads (3,))``, true values.
        accel_noise_mps2, gyro_noise_rads: white noise std added per sample.
        gyro_bias_rads: constant gyro offset (what the bias calibration should find).
        rng: numpy Generator for the noise (seeded for reproducible runs).
    """

    def __init__(self, source: SampleSource | None = None, address: int = 0x68,
                 who_am_i: int = 0x68, accel_noise_mps2: float = 0.0,
                 gyro_noise_rads: float = 0.0, gyro_bias_rads=(0.0, 0.0, 0.0),
                 rng: np.random.Generator | None = None):
        self.source = source or at_rest()
        self.address, self.who_am_i = address, who_am_i
        self.accel_noise, self.gyro_noise = accel_noise_mps2, gyro_noise_rads
        self.gyro_bias = np.asarray(gyro_bias_rads, float)
        self.rng = rng or np.random.default_rng(0)
        self.t = 0.0
        self.stuck = False
        self.halt_sampling = False
        self._fail_next, self._fail_errno = 0, errno.EREMOTEIO
        self._stop_after: int | None = None
        self.transfers = 0
        self.writes: list[tuple[int, int]] = []
        self.samples_taken = 0
        self._power_on()

    # --- state --------------------------------------------------------------------------

    def _power_on(self) -> None:
        self.regs = bytearray(128)
        self.regs[0x6B] = 0x40  # asleep
        self.fifo = bytearray()
        self._reset_reads = 0
        self._last_fifo_byte = 0
        self._next_sample_t = self.t

    @property
    def asleep(self) -> bool:
        return bool(self.regs[0x6B] & 0x40)

    @property
    def sample_rate_hz(self) -> float:
        dlpf = self.regs[0x1A] & 0x07
        base = 8000.0 if dlpf in (0, 7) else 1000.0
        return base / (1 + self.regs[0x19])

    def fail_next(self, n: int, err: int = errno.EREMOTEIO) -> None:
        self._fail_next, self._fail_errno = n, err

    def stop_after(self, n: int) -> None:
        self._stop_after = n

    # --- time ---------------------------------------------------------------------------

    def advance_to(self, t_s: float) -> None:
        """Take every sample due up to ``t_s`` (s)."""
        while self._next_sample_t <= t_s + 1e-12:
            ts = self._next_sample_t
            if not self.asleep and not self.halt_sampling:
                self._sample(ts)
            self._next_sample_t = ts + 1.0 / self.sample_rate_hz
        self.t = max(self.t, t_s)

    def _encode(self, ts: float) -> bytes:
        a, g = self.source(ts)
        a = np.asarray(a, float) + self.accel_noise * self.rng.standard_normal(3)
        g = np.asarray(g, float) + self.gyro_bias + self.gyro_noise * self.rng.standard_normal(3)
        sa = _ACCEL_LSB_PER_G[(self.regs[0x1C] >> 3) & 3] / G
        sg = _GYRO_LSB_PER_DPS[(self.regs[0x1B] >> 3) & 3] * 180 / math.pi
        temp = (25.0 - 36.53) * 340
        words = np.concatenate([a * sa, [temp], g * sg])
        words = np.clip(np.round(np.nan_to_num(words)), -32768, 32767).astype(">i2")
        return words.tobytes()

    def _sample(self, ts: float) -> None:
        raw = self._encode(ts)
        self.regs[0x3B:0x49] = raw
        self.regs[0x3A] |= 0x01  # DATA_RDY
        self.samples_taken += 1
        en = self.regs[0x23]
        if not self.regs[0x6A] & 0x40 or not en:
            return
        frame = b""
        if en & 0x08:
            frame += raw[0:6]
        if en & 0x80:
            frame += raw[6:8]
        for bit, k in ((0x40, 8), (0x20, 10), (0x10, 12)):
            if en & bit:
                frame += raw[k:k + 2]
        self.fifo += frame
        if len(self.fifo) > 1024:  # oldest bytes are overwritten; flag the overflow
            del self.fifo[:len(self.fifo) - 1024]
            self.regs[0x3A] |= 0x10

    # --- bus ----------------------------------------------------------------------------

    def _transfer(self, addr: int) -> None:
        self.transfers += 1
        if self._stop_after is not None:
            if self._stop_after <= 0:
                raise OSError(errno.EREMOTEIO, "Remote I/O error")
            self._stop_after -= 1
        if self.stuck:
            raise TimeoutError(errno.ETIMEDOUT, "Connection timed out")
        if self._fail_next > 0:
            self._fail_next -= 1
            raise OSError(self._fail_errno, os.strerror(self._fail_errno))
        if addr != self.address:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")  # no ACK

    def _read_reg(self, reg: int) -> int:
        if reg == 0x75:
            return self.who_am_i
        if reg == 0x6B:
            v = self.regs[0x6B]
            if self._reset_reads > 0:
                self._reset_reads -= 1
                v |= 0x80
            return v
        if reg == 0x3A:
            v = self.regs[0x3A]
            self.regs[0x3A] = 0  # cleared on read
            return v
        if reg == 0x72:
            return len(self.fifo) >> 8
        if reg == 0x73:
            return len(self.fifo) & 0xFF
        if reg == 0x74:
            if self.fifo:
                self._last_fifo_byte = self.fifo.pop(0)
            return self._last_fifo_byte
        return self.regs[reg]

    def read_byte_data(self, addr: int, reg: int) -> int:
        self._transfer(addr)
        return self._read_reg(reg)

    def read_i2c_block_data(self, addr: int, reg: int, length: int) -> list[int]:
        self._transfer(addr)
        if not 1 <= length <= 32:
            raise OSError(errno.EINVAL, "block length must be 1..32")
        if reg == 0x74:  # the FIFO port does not auto-increment
            return [self._read_reg(0x74) for _ in range(length)]
        return [self._read_reg((reg + i) & 0x7F) for i in range(length)]

    def write_byte_data(self, addr: int, reg: int, value: int) -> None:
        self._transfer(addr)
        self.writes.append((reg, value))
        if reg == 0x6B and value & 0x80:
            self._power_on()
            self._reset_reads = 2  # reads as set for a moment, then self-clears
            return
        if reg == 0x6A:
            if value & 0x04:
                self.fifo.clear()
            value &= ~0x07 & 0xFF  # reset bits self-clear
        if reg == 0x6B and self.asleep and not value & 0x40:
            self._next_sample_t = self.t  # sampling resumes on wake
        if reg in (0x75, 0x72, 0x73, 0x3A) or 0x3B <= reg <= 0x48:
            return  # read-only
        self.regs[reg] = value & 0xFF
