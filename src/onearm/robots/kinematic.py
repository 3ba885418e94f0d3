"""The paper's simulated robot (section 3): servos reach the commanded angles exactly."""

from __future__ import annotations

from typing import Any

import numpy as np

from onearm.robots.base import Outcome


class KinematicRobot:
    """Sets each servo to the commanded angle, clamped to ``limits_deg``; no dynamics.

    Args:
        limits_deg: ``(n_servos, 2)`` lowest and highest angle per servo, degrees. The
            paper's tables need the ``paper-tables`` range, so the default admits any
            angle the angle map can produce.
    """

    def __init__(self, limits_deg=((-np.inf, np.inf), (-np.inf, np.inf))):
        self.limits_deg = np.asarray(limits_deg, dtype=float)
        self.n_servos = len(self.limits_deg)
        self.angles_deg = np.full(self.n_servos, np.nan)

    def perform(self, angles_deg) -> Outcome:
        a = np.clip(np.asarray(angles_deg, dtype=float), self.limits_deg[:, 0], self.limits_deg[:, 1])
        self.angles_deg = a
        return Outcome(angles_deg=a.copy())

    def get_state(self) -> dict[str, Any]:
        return {}

    def set_state(self, state: dict[str, Any]) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
