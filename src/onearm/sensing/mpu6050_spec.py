"""The MPU6050 as the datasheet specifies it: ranges, scale factors, noise; read by the simulated chip, the driver and the fake bus."""

from __future__ import annotations

from dataclasses import dataclass

from onearm.errors import BadInput

G = 9.80665  # m/s^2, standard gravity (the MPU6050 datasheet's g)



ACCEL_RANGES_G = (2, 4, 8, 16)



GYRO_RANGES_DPS = (250, 500, 1000, 2000)



@dataclass
class MPU6050Config:
    """How the chip is configured and how noisy it is.

    Attributes:
        sample_hz: output data rate, Hz (1 kHz / (1 + SMPLRT_DIV) with the DLPF on).
        accel_range_g: full scale, g (2, 4, 8 or 16); 8 by default (see module doc).
        gyro_range_dps: full scale, deg/s (250, 500, 1000 or 2000); 500 by default.
        accel_noise_ug_rthz: accel noise density, micro-g per sqrt(Hz) (datasheet 400).
        gyro_noise_dps_rthz: gyro noise density, deg/s per sqrt(Hz) (datasheet 0.005).
        accel_bias_mg: 1-sigma per-axis constant accel bias, mg (assumed, see module doc).
        gyro_bias_dps: 1-sigma per-axis constant gyro bias, deg/s (assumed).
    """

    sample_hz: float = 500.0
    accel_range_g: int = 8
    gyro_range_dps: int = 500
    accel_noise_ug_rthz: float = 400.0
    gyro_noise_dps_rthz: float = 0.005
    accel_bias_mg: float = 10.0
    gyro_bias_dps: float = 1.0

    def __post_init__(self) -> None:
        if self.accel_range_g not in ACCEL_RANGES_G:
            raise BadInput(f"accel_range_g={self.accel_range_g}: use one of {ACCEL_RANGES_G}")
        if self.gyro_range_dps not in GYRO_RANGES_DPS:
            raise BadInput(f"gyro_range_dps={self.gyro_range_dps}: use one of {GYRO_RANGES_DPS}")
        if not self.sample_hz > 0:
            raise BadInput(f"sample rate {self.sample_hz} Hz is invalid: give a positive rate "
                           "in Hz, e.g. sample_rate_hz = 200")

    @property
    def accel_lsb_per_g(self) -> float:
        return 32768.0 / self.accel_range_g  # 16384 at +-2 g, 4096 at +-8 g

    @property
    def gyro_lsb_per_dps(self) -> float:
        return 131.0 * 250.0 / self.gyro_range_dps  # 131 at +-250 deg/s

