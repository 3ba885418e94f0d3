"""Device layer of the real robot: PWM outputs, servos, the MPU6050, and their fakes.

Every device takes what it talks to by injection (a sysfs root, an SMBus-like bus, a
clock), so the same code runs on a Raspberry Pi and, through :mod:`onearm.hardware.fakes`,
on a laptop at the byte and pulse level. Nothing here touches hardware at import time.

May import errors and sensing (the MPU6050 specification); ``calibration`` also uses the
learner's atomic file writes. smbus2 and gpiozero are imported where a device opens.
"""

from __future__ import annotations

import time


class SystemClock:
    """Wall clock: ``now()`` in seconds (monotonic) and ``sleep(dt_s)``.

    The emulated clock in :mod:`onearm.hardware.fakes` has the same two methods and
    advances the emulated devices (and the simulator) instead of waiting.
    """

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt_s: float) -> None:
        if dt_s > 0:
            time.sleep(dt_s)
