"""Register-level MPU6050 driver over an injected smbus2-like bus.

The bus needs ``read_byte_data(addr, reg)``, ``write_byte_data(addr, reg, value)`` and
``read_i2c_block_data(addr, reg, n)`` (``smbus2.SMBus(1)`` on a Pi; a
:class:`~onearm.hardware.fakes.FakeMPU6050Bus` in tests). Outputs are SI: acceleration
(specific force, what the accelerometer feels: +9.81 on z when lying flat) in m/s² and
angular rate in rad/s, both in the sensor frame.

I2C errors (``OSError`` 121 Remote I/O is common when the motors start; 5 EIO, 110
timeout) are retried with exponential backoff; after ``retries`` the driver raises a
:class:`~onearm.errors.HardwareError` with one clear line.
"""

from __future__ import annotations

import errno
import logging
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from onearm.errors import BadInput, HardwareError
from onearm.sensing.mpu6050_spec import (
    ACCEL_CONFIG,
    ACCEL_LSB_PER_G,
    ACCEL_RANGES_G,
    ACCEL_XOUT_H,
    ADDRESSES,
    CLK_PLL_XGYRO,
    CONFIG,
    FIFO_COUNT_H,
    FIFO_EN,
    FIFO_EN_ACCEL,
    FIFO_EN_XG,
    FIFO_EN_YG,
    FIFO_EN_ZG,
    FIFO_R_W,
    FIFO_SIZE,
    FS_SHIFT,
    GYRO_CONFIG,
    GYRO_LSB_PER_DPS,
    GYRO_RANGES_DPS,
    INT_FIFO_OFLOW,
    INT_STATUS,
    PWR_MGMT_1,
    PWR_RESET,
    PWR_SLEEP,
    SMPLRT_DIV,
    TEMP_LSB_PER_C,
    TEMP_OFFSET_C,
    USER_CTRL,
    USER_FIFO_EN,
    USER_FIFO_RESET,
    WHO_AM_I,
    WHO_AM_I_VALUE,
    G,
    gyro_output_rate_hz,
)

FIFO_EN_GYRO_ACCEL = FIFO_EN_XG | FIFO_EN_YG | FIFO_EN_ZG | FIFO_EN_ACCEL  # 12-byte frames
FRAME = 12

log = logging.getLogger(__name__)
RETRY_ERRNOS = {errno.EREMOTEIO, errno.EIO, errno.ETIMEDOUT, errno.EAGAIN}
BLOCK_MAX = 32  # the SMBus / smbus2 limit for one block read

KNOWN_IDS = {0x70: "an MPU6500", 0x71: "an MPU9250", 0x73: "an MPU9255",
             0x98: "a clone (e.g. 6500-compatible)", 0x00: "nothing (a bus reading 0)",
             0xFF: "nothing (a floating bus)"}


@dataclass
class Bias:
    """IMU bias measured at rest: gyro in rad/s, accel mean in m/s² (sensor frame)."""

    gyro_rads: np.ndarray
    accel_mean_mps2: np.ndarray


def decode(raw: bytes | list[int], n_axes: int) -> np.ndarray:
    """Big-endian two's-complement int16 words -> int array of shape (-1, n_axes)."""
    return np.frombuffer(bytes(raw), dtype=">i2").astype(np.int64).reshape(-1, n_axes)


class MPU6050:
    """An MPU6050 at ``address`` on ``bus``. Configures the chip on construction.

    Args:
        bus: smbus2-like bus (see module docstring).
        address: 0x68 (AD0 low) or 0x69 (AD0 high).
        accel_range_g: full scale, ±g: 2, 4, 8 or 16. Default 8: the arm's contacts jolt
            the chassis to about 3.5 g, which clips at ±2 g (measured in the simulator).
        gyro_range_dps: full scale, ±°/s: 250, 500, 1000 or 2000. Default 500: pitch rates
            reach about 330 °/s.
        dlpf: digital low-pass setting 0..6 (CONFIG bits 2:0; 3 = 44 Hz accel / 42 Hz gyro).
            0 (and 7) turn it off, which puts the gyro output rate at 8 kHz.
        sample_rate_hz: desired sample rate, Hz; SMPLRT_DIV = base/rate - 1 with base
            1 kHz (DLPF on) or 8 kHz (off). :attr:`sample_rate_hz` holds the rate obtained.
        retries: tries per I2C transfer before giving up.
        backoff_s: first retry delay, s; doubles each retry.
        sleep: ``sleep(dt_s)``; injectable so emulated time passes in tests.
    """

    def __init__(self, bus, address: int = 0x68, accel_range_g: int = 8,
                 gyro_range_dps: int = 500, dlpf: int = 3, sample_rate_hz: float = 200.0,
                 retries: int = 6, backoff_s: float = 0.001,
                 sleep: Callable[[float], None] = time.sleep):
        if address not in ADDRESSES:
            raise BadInput(f"MPU6050 address {address!r} is invalid: give 0x68 (AD0 low) "
                           "or 0x69 (AD0 high)")
        if accel_range_g not in ACCEL_RANGES_G:
            raise BadInput(f"accel range ±{accel_range_g} g is invalid: give 2, 4, 8 or 16")
        if gyro_range_dps not in GYRO_RANGES_DPS:
            raise BadInput(f"gyro range ±{gyro_range_dps} °/s is invalid: give 250, 500, "
                           "1000 or 2000")
        if isinstance(dlpf, bool) or dlpf not in range(8):
            raise BadInput(f"DLPF setting {dlpf!r} is invalid: give 0..6 (3 = 44 Hz)")
        base = gyro_output_rate_hz(dlpf)
        if not (isinstance(sample_rate_hz, (int, float)) and
                base / 256 <= sample_rate_hz <= base):
            raise BadInput(f"sample rate {sample_rate_hz!r} Hz is invalid: give "
                           f"{base / 256:g}..{base:g} Hz with DLPF {dlpf}")
        if not (isinstance(retries, int) and 1 <= retries <= 20):
            raise BadInput(f"retries {retries!r} is invalid: give 1..20")
        self.bus, self.address, self.retries = bus, address, retries
        self.backoff_s, self._sleep = float(backoff_s), sleep
        self.div = int(round(base / sample_rate_hz)) - 1
        self.sample_rate_hz = base / (1 + self.div)
        self.accel_range_g, self.gyro_range_dps, self.dlpf = accel_range_g, gyro_range_dps, dlpf
        self.accel_lsb_per_mps2 = ACCEL_LSB_PER_G[accel_range_g] / G
        self.gyro_lsb_per_rads = GYRO_LSB_PER_DPS[gyro_range_dps] * 180.0 / math.pi
        self.bias = Bias(np.zeros(3), np.array([0.0, 0.0, G]))
        self.retried = 0  #: count of I2C transfers that needed a retry
        self._setup()

    # --- I2C with retry --------------------------------------------------------------

    def _io(self, what: str, fn, *args):
        delay = self.backoff_s
        last: OSError | None = None
        tries = 0
        for attempt in range(self.retries):
            tries += 1
            try:
                return fn(self.address, *args)
            except OSError as exc:
                last = exc
                if exc.errno not in RETRY_ERRNOS and not isinstance(exc, TimeoutError):
                    break
                if attempt + 1 < self.retries:
                    self.retried += 1
                    log.info("MPU6050 at %#04x: %s failed (%s), retry %d of %d in %.3g s "
                             "(%d retries so far)", self.address, what,
                             errno.errorcode.get(exc.errno, exc.errno), attempt + 1,
                             self.retries - 1, delay, self.retried)
                    self._sleep(delay)
                    delay *= 2
        name = errno.errorcode.get(last.errno, str(last.errno)) if last.errno else "?"
        log.warning("MPU6050 at %#04x: %s failed after %d tries (%s)", self.address, what,
                  tries, name)
        raise HardwareError(
            f"MPU6050 at {self.address:#04x}: {what} failed after {tries} tr{'y' if tries == 1 else 'ies'} "
            f"({name}: {last.strerror or last}); check SDA/SCL wiring, 3.3 V, the common "
            "ground and that servo power does not sag the Pi") from last

    def _read(self, reg: int) -> int:
        return self._io(f"read of register {reg:#04x}", self.bus.read_byte_data, reg)

    def _write(self, reg: int, value: int) -> None:
        self._io(f"write of register {reg:#04x}", self.bus.write_byte_data, reg, value)

    def _block(self, reg: int, n: int) -> list[int]:
        return self._io(f"read of {n} bytes at {reg:#04x}",
                        self.bus.read_i2c_block_data, reg, n)

    # --- setup -------------------------------------------------------------------------

    def _setup(self) -> None:
        self._write(PWR_MGMT_1, PWR_RESET)
        for _ in range(100):  # reset takes ~1 ms; the bit self-clears when done
            self._sleep(0.001)
            if not self._read(PWR_MGMT_1) & PWR_RESET:
                break
        else:
            raise HardwareError(f"MPU6050 at {self.address:#04x}: reset bit (PWR_MGMT_1 "
                                "bit 7) never cleared: power-cycle the sensor")
        self._write(PWR_MGMT_1, CLK_PLL_XGYRO)  # wake, clock from the X gyro PLL
        who = self._read(WHO_AM_I)
        if who != WHO_AM_I_VALUE:
            what = KNOWN_IDS.get(who, "not an MPU6050")
            raise HardwareError(
                f"WHO_AM_I at address {self.address:#04x} reads {who:#04x}, expected 0x68: "
                f"this looks like {what}; check the sensor and the address (0x68 with AD0 "
                "low, 0x69 with AD0 high)")
        self._write(CONFIG, self.dlpf)
        self._write(SMPLRT_DIV, self.div)
        self._write(GYRO_CONFIG, GYRO_RANGES_DPS.index(self.gyro_range_dps) << FS_SHIFT)
        self._write(ACCEL_CONFIG, ACCEL_RANGES_G.index(self.accel_range_g) << FS_SHIFT)
        self._sleep(0.03)  # gyro PLL settling

    # --- reads -------------------------------------------------------------------------

    def _scale(self, words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        accel = words[:, 0:3] / self.accel_lsb_per_mps2
        gyro = words[:, 3:6] / self.gyro_lsb_per_rads
        return accel, gyro

    def read(self) -> tuple[np.ndarray, np.ndarray, float]:
        """One 14-byte burst: accel (3,) m/s², gyro (3,) rad/s, temperature °C."""
        w = decode(self._block(ACCEL_XOUT_H, 14), 7)
        accel, gyro = self._scale(w[:, [0, 1, 2, 4, 5, 6]])
        return accel[0], gyro[0], float(w[0, 3] / TEMP_LSB_PER_C + TEMP_OFFSET_C)

    def start_fifo(self) -> None:
        """Empty the FIFO and start filling it with accel+gyro frames at the sample rate."""
        self._write(FIFO_EN, 0)
        self._write(USER_CTRL, USER_FIFO_RESET)
        self._read(INT_STATUS)  # clears a stale overflow flag
        self._write(FIFO_EN, FIFO_EN_GYRO_ACCEL)
        self._write(USER_CTRL, USER_FIFO_EN)

    def stop_fifo(self) -> None:
        self._write(FIFO_EN, 0)
        self._write(USER_CTRL, USER_FIFO_RESET)

    def fifo_count(self) -> int:
        hi, lo = self._block(FIFO_COUNT_H, 2)
        return (hi << 8) | lo

    def read_fifo(self) -> tuple[np.ndarray, np.ndarray]:
        """Drain whole frames: accel (n, 3) m/s², gyro (n, 3) rad/s, evenly spaced at
        :attr:`sample_rate_hz`. Raises HardwareError if the FIFO overflowed (samples
        lost, so the spacing is no longer known)."""
        if self._read(INT_STATUS) & INT_FIFO_OFLOW:
            raise HardwareError(
                f"MPU6050 FIFO overflowed ({FIFO_SIZE} bytes) at {self.sample_rate_hz:g} "
                "Hz: samples were lost; read it more often or lower sample_rate_hz")
        n = self.fifo_count() // FRAME * FRAME
        raw = bytearray()
        while len(raw) < n:
            # a multiple of 12 at most 32 bytes: 24
            k = min(n - len(raw), BLOCK_MAX // FRAME * FRAME)
            raw += bytes(self._block(FIFO_R_W, k))
        if not raw:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return self._scale(decode(raw, 6))

    def calibrate_bias(self, n_samples: int = 200, gravity_tol: float = 0.08,
                       still_rads: float = 0.02) -> Bias:
        """Average ``n_samples`` at rest into :attr:`bias` and return it.

        Raises HardwareError if the accelerometer's mean magnitude differs from 1 g by more
        than ``gravity_tol`` (fraction), or the gyro spread exceeds ``still_rads`` (rad/s):
        the robot moved or the sensor is faulty.
        """
        self.start_fifo()
        acc, gyr = [], []
        got = 0
        for _ in range(10 * n_samples):
            self._sleep(min(0.05, 20 / self.sample_rate_hz))
            a, g = self.read_fifo()
            acc.append(a)
            gyr.append(g)
            got += len(a)
            if got >= n_samples:
                break
        self.stop_fifo()
        a, g = np.concatenate(acc), np.concatenate(gyr)
        if len(a) < n_samples:
            raise HardwareError(f"MPU6050 gave {len(a)} of {n_samples} samples for the bias "
                                "calibration: is it sampling? check the wiring")
        mag = float(np.linalg.norm(a.mean(axis=0)))
        if abs(mag / G - 1) > gravity_tol:
            raise HardwareError(f"accelerometer reads {mag:.2f} m/s² at rest, expected "
                                f"{G:.2f}: keep the robot still and check the sensor")
        if float(g.std(axis=0).max()) > still_rads:
            raise HardwareError("gyro is not still during the bias calibration: keep the "
                                "robot at rest and retry")
        self.bias = Bias(g.mean(axis=0), a.mean(axis=0))
        return self.bias

    def sleep_mode(self) -> None:
        """Put the chip to sleep (PWR_MGMT_1 bit 6); ignores bus errors (used on close)."""
        try:
            self.bus.write_byte_data(self.address, PWR_MGMT_1, PWR_SLEEP | CLK_PLL_XGYRO)
        except OSError:
            pass
