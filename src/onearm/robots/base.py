"""The Robot protocol and the Outcome of one stroke (one generation's trial).

The learner knows a robot only through this interface; robots know nothing of networks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

NAN = float("nan")


@dataclass
class Outcome:
    """What one stroke of the robot produced.

    Attributes:
        angles_deg: servo angles actually reached, degrees, one per servo.
        dx_cm: forward displacement over the stroke as the robot *measured* it (IMU
            estimate), in cm, along the body's heading at the start of the stroke.
        dy_cm: lateral displacement measured, cm, positive to the robot's left.
        dheading_deg: heading change measured, degrees, counter-clockwise positive.
        true_dx_cm, true_dy_cm, true_dheading_deg: the same from ground truth where the
            robot knows it (the physics simulator); NaN on the real robot.
        duration_s: simulated or wall time the stroke took, seconds.
        trace: optional per-stroke data for animation and diagnostics (JSON-able lists).
    """

    angles_deg: np.ndarray
    dx_cm: float = NAN
    dy_cm: float = NAN
    dheading_deg: float = NAN
    true_dx_cm: float = NAN
    true_dy_cm: float = NAN
    true_dheading_deg: float = NAN
    duration_s: float = 0.0
    trace: dict[str, Any] | None = field(default=None, repr=False)


@runtime_checkable
class Robot(Protocol):
    """A robot with ``n_servos`` servos that performs one stroke per call.

    ``limits_deg`` is an ``(n_servos, 2)`` array of the lowest and highest angle each
    servo can take, in degrees; robots clamp commanded angles into it.
    """

    n_servos: int
    limits_deg: np.ndarray

    def perform(self, angles_deg: np.ndarray) -> Outcome:
        """Move to ``angles_deg`` (degrees, one per servo) as one stroke; report it."""
        ...

    def get_state(self) -> dict[str, Any]:
        """JSON-able state to checkpoint, so a resumed run equals an uninterrupted one."""
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`."""
        ...

    def close(self) -> None:
        """Put the robot at rest and release it. Idempotent."""
        ...
