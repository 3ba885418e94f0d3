"""The robot's pose on the floor, (x, y, heading): composition and relative motion, once.

A pose is ``(x, y, heading)`` with heading in radians, counter-clockwise +, any length unit
(the simulator's metres, the planner's cm). A stroke's motion is a pose in the frame of the
chassis at the stroke's start (x forward, y left). Used by the planner
(:mod:`onearm.reach`) and by the robots that report the true motion of a stroke.
"""

from __future__ import annotations

import math

import numpy as np


def compose(a, b) -> np.ndarray:
    """Pose ``b``, given in the frame of pose ``a``, in ``a``'s own frame: ``a`` then ``b``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def relative(a, b) -> tuple[float, float, float]:
    """Pose ``b`` seen from pose ``a`` (the inverse of :func:`compose`): the forward and
    left displacement in ``a``'s frame and the heading change wrapped to [-pi, pi]."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(b[2] - a[2], 2 * math.pi)


def rotate(heading: float, xy) -> np.ndarray:
    """Points ``xy`` (shape (n, 2)) rotated by ``heading`` radians counter-clockwise."""
    c, s = math.cos(heading), math.sin(heading)
    return np.asarray(xy) @ np.array([[c, s], [-s, c]])
