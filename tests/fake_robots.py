"""Analytic robots for tests that need no simulator: two servos of 0..180 deg, each stroke's
motion a formula of its two angles, no state to save (``tests/`` is on the path: ``import
fake_robots``)."""

import numpy as np

from onearm.robots.base import Outcome


class FormulaRobot:
    """A robot whose stroke ``a`` (degrees) moves it ``motion(a)`` = (dx cm, heading change
    deg), measured as it is true, in ``duration_s`` seconds; subclasses give ``motion``."""

    n_servos = 2
    limits_deg = np.array([[0.0, 180.0], [0.0, 180.0]])
    duration_s = 1.0

    def motion(self, a: np.ndarray) -> tuple[float, float]:
        raise NotImplementedError

    def perform(self, angles_deg) -> Outcome:
        a = np.asarray(angles_deg, dtype=float)
        dx, dh = self.motion(a)
        return Outcome(a, dx_cm=dx, dy_cm=0.0, dheading_deg=dh, true_dx_cm=dx,
                       true_dy_cm=0.0, true_dheading_deg=dh, duration_s=self.duration_s)

    def get_state(self):
        return {}

    def set_state(self, state):
        pass

    def close(self):
        pass
