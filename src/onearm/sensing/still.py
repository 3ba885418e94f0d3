"""When a stroke has ended: the robot is still when the IMU's gyro RMS and accel variance are within the MPU6050's noise."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onearm.sensing.mpu6050_spec import G, MPU6050Config


@dataclass(frozen=True)
class StillRule:
    """"The robot is still" from IMU samples alone, as the real robot can tell it.

    Over the last ``window_s`` of samples (the estimator's rest segment):

    * gyro: RMS of ``|gyro - gyro_bias|`` <= ``gyro_k`` x the noise's RMS
      (``sqrt(3) * gyro_sigma_rads``), the bias taken from the stroke's start rest;
    * accel: summed per-axis variance <= ``accel_k`` x the noise's (``3 * accel_sigma^2``).

    The thresholds are multiples of the MPU6050's white noise per sample (from the
    datasheet densities, :meth:`for_imu`), so they scale with the sample rate. At rest
    both statistics read 1.0 +- ~0.1 (0.1 s windows at 200-500 Hz); a chassis still
    rolling at a few mm/s reads 5-100 (it pitches and chatters on its contacts).
    Pure numpy: the Pi uses it too.

    Attributes:
        accel_sigma_ms2, gyro_sigma_rads: white noise per sample, per axis.
        window_s: the span that must be still, s (the gait's ``rest_end_s``).
        gyro_k, accel_k: threshold multiples (see above).
    """

    accel_sigma_ms2: float
    gyro_sigma_rads: float
    window_s: float = 0.10
    gyro_k: float = 1.5
    accel_k: float = 2.0

    @classmethod
    def for_imu(cls, config: MPU6050Config | None = None, window_s: float = 0.10,
                **kw) -> "StillRule":
        """Thresholds from an MPU6050 configuration's noise densities and sample rate."""
        c = config or MPU6050Config()
        a = c.accel_noise_ug_rthz * 1e-6 * G * np.sqrt(c.sample_hz / 2)
        g = np.deg2rad(c.gyro_noise_dps_rthz) * np.sqrt(c.sample_hz / 2)
        # one LSB of quantization (uniform, variance LSB^2/12) adds to the white noise
        a = float(np.hypot(a, G / c.accel_lsb_per_g / np.sqrt(12)))
        g = float(np.hypot(g, np.deg2rad(1.0 / c.gyro_lsb_per_dps) / np.sqrt(12)))
        return cls(a, g, window_s, **kw)

    def stats(self, accel_ms2, gyro_rads, sample_hz: float, gyro_bias_rads=None
              ) -> tuple[float, float]:
        """(gyro RMS / its threshold, accel variance / its threshold) over the last
        window; both <= 1 means still. ``gyro_bias_rads`` None: the window's own mean
        (then only the gyro's spread is judged)."""
        n = max(2, int(round(self.window_s * sample_hz)))
        a = np.asarray(accel_ms2, dtype=float).reshape(-1, 3)
        w = np.asarray(gyro_rads, dtype=float).reshape(-1, 3)
        if len(a) < n or len(w) < n:
            return math.inf, math.inf
        a, w = a[-n:], w[-n:]
        b = w.mean(axis=0) if gyro_bias_rads is None else np.asarray(gyro_bias_rads, float)
        g_rms = float(np.sqrt(np.mean(np.sum((w - b) ** 2, axis=1))))
        a_var = float(np.sum(a.var(axis=0)))
        return (g_rms / (self.gyro_k * np.sqrt(3.0) * self.gyro_sigma_rads),
                a_var / (self.accel_k * 3.0 * self.accel_sigma_ms2 ** 2))

    def is_still(self, accel_ms2, gyro_rads, sample_hz: float, gyro_bias_rads=None) -> bool:
        """True if the last ``window_s`` of samples is still (see class doc)."""
        g, a = self.stats(accel_ms2, gyro_rads, sample_hz, gyro_bias_rads)
        return g <= 1.0 and a <= 1.0

    def stroke_is_still(self, accel_ms2, gyro_rads, sample_hz: float, rest_start_s: float
                        ) -> bool:
        """Still at the end of a stroke record, gyro bias from its start rest."""
        n0 = max(1, int(round(rest_start_s * sample_hz)))
        w = np.asarray(gyro_rads, dtype=float).reshape(-1, 3)
        if len(w) <= n0:
            return False
        return self.is_still(accel_ms2, w, sample_hz, w[:n0].mean(axis=0))

