"""A model of the MPU6050 as onearm configures it, fed by the simulator's true values.

MuJoCo's ``accelerometer`` and ``gyro`` sensors on the ``imu`` site give the true specific
force (m/s^2, gravity included: +9.81 on z at rest) and angular velocity (rad/s) in the
sensor frame. :class:`MPU6050Model` turns them into what the chip reports:

* full-scale range: accel +-2/4/8/16 g, gyro +-250/500/1000/2000 deg/s (datasheet
  register map 4.4/4.5). The chip's power-on default +-2 g / +-250 deg/s saturates on
  this robot: contact jolts reach 3.5 g (z) and the chassis pitches at up to 330 deg/s
  (150 random strokes, 2 ms samples), and a clipped sample ruins the double integral
  (up to 1.8 cm of error on good strokes). So the default here is +-8 g / +-500 deg/s,
  whose 1-LSB steps (2.4 mg, 0.015 deg/s) are still well below the noise;
* 16-bit two's complement: 16384 LSB/g at +-2 g, 131 LSB/(deg/s) at +-250 deg/s (datasheet
  table 6.1/6.2; 4096 and 65.5 at +-8 g / +-500 deg/s), rounding and saturation at
  -32768..32767;
* white noise from the datasheet noise densities, accel 400 ug/sqrt(Hz), gyro
  0.005 deg/s/sqrt(Hz), over an equivalent noise bandwidth of half the sample rate
  (a DLPF set near Nyquist);
* a constant bias per run (drawn once from the run's generator). The datasheet's
  zero-g tolerances (+-50 mg x/y, +-80 mg z) and gyro zero-rate tolerance (+-20 deg/s)
  are for uncalibrated parts; after the usual rest calibration the residual is much
  smaller, so the defaults are 1-sigma 10 mg and 1 deg/s (stated assumptions, not
  datasheet values). The estimator removes the gyro bias at rest; the accel bias sits
  inside the rest gravity vector and is subtracted with it.

All randomness comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from onearm.sensing.mpu6050_spec import (
    G,
    MPU6050Config,
)


class MPU6050Model:
    """Turns true accel (m/s^2) and gyro (rad/s) samples into MPU6050 counts and back.

    Args:
        rng: the run's generator; the constant biases are drawn from it at construction
            and every noise sample after.
        config: chip configuration and noise figures.
    """

    def __init__(self, rng: np.random.Generator, config: MPU6050Config | None = None):
        self.config = config or MPU6050Config()
        self.rng = rng
        c = self.config
        self.accel_bias_ms2 = rng.normal(0.0, c.accel_bias_mg * 1e-3 * G, 3)
        self.gyro_bias_rads = rng.normal(0.0, np.deg2rad(c.gyro_bias_dps), 3)

    # -- noise per sample -----------------------------------------------------------
    @property
    def accel_sigma_ms2(self) -> float:
        c = self.config
        return c.accel_noise_ug_rthz * 1e-6 * G * np.sqrt(c.sample_hz / 2)

    @property
    def gyro_sigma_rads(self) -> float:
        c = self.config
        return np.deg2rad(c.gyro_noise_dps_rthz) * np.sqrt(c.sample_hz / 2)

    def counts(self, accel_ms2, gyro_rads) -> tuple[np.ndarray, np.ndarray]:
        """Raw register values (int16, shape (n, 3) each) for true samples ``(n, 3)``."""
        a = np.asarray(accel_ms2, dtype=float).reshape(-1, 3)
        w = np.asarray(gyro_rads, dtype=float).reshape(-1, 3)
        a = a + self.accel_bias_ms2 + self.rng.normal(0.0, self.accel_sigma_ms2, a.shape)
        w = w + self.gyro_bias_rads + self.rng.normal(0.0, self.gyro_sigma_rads, w.shape)
        c = self.config
        ac = np.clip(np.rint(a / G * c.accel_lsb_per_g), -32768, 32767).astype(np.int16)
        wc = np.clip(np.rint(np.rad2deg(w) * c.gyro_lsb_per_dps), -32768, 32767).astype(np.int16)
        return ac, wc

    def to_si(self, accel_counts, gyro_counts) -> tuple[np.ndarray, np.ndarray]:
        """Counts -> accel in m/s^2 and gyro in rad/s, as the Pi's driver converts them."""
        c = self.config
        a = np.asarray(accel_counts, dtype=float) / c.accel_lsb_per_g * G
        w = np.deg2rad(np.asarray(gyro_counts, dtype=float) / c.gyro_lsb_per_dps)
        return a, w

    def measure(self, accel_ms2, gyro_rads) -> tuple[np.ndarray, np.ndarray]:
        """True samples -> what the Pi reads, in SI units (noisy, biased, quantized)."""
        return self.to_si(*self.counts(accel_ms2, gyro_rads))

    # -- checkpoint -----------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        return {"accel_bias_ms2": self.accel_bias_ms2.tolist(),
                "gyro_bias_rads": self.gyro_bias_rads.tolist()}

    def set_state(self, state: dict[str, Any]) -> None:
        self.accel_bias_ms2 = np.asarray(state["accel_bias_ms2"], dtype=float)
        self.gyro_bias_rads = np.asarray(state["gyro_bias_rads"], dtype=float)
