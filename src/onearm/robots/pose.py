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
    """Pose ``b``, given in the frame of pose ``a``, in ``a``'s own frame: ``a`` then ``b``.
    ``b`` may be many poses, shape (k, 3): each composed with ``a``, shape (k, 3)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    b = np.asarray(b, dtype=float)
    x, y = b[..., 0], b[..., 1]
    return np.array([a[0] + c * x - s * y, a[1] + s * x + c * y, a[2] + b[..., 2]]).T


def relative(a, b) -> tuple[float, float, float]:
    """Pose ``b`` seen from pose ``a`` (the inverse of :func:`compose`): the forward and
    left displacement in ``a``'s frame and the heading change wrapped to [-pi, pi]."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(b[2] - a[2], 2 * math.pi)


def rotate(heading, xy) -> np.ndarray:
    """Points ``xy`` (shape (n, 2)) rotated by ``heading`` radians counter-clockwise; by
    each of many headings (shape (k,)): shape (k, n, 2). The cosines and sines are math's,
    one heading at a time, so that a heading rotates the same alone or among many."""
    h = np.asarray(heading, dtype=float)
    flat = h.ravel().tolist()
    c = np.array([math.cos(v) for v in flat]).reshape(h.shape)
    s = np.array([math.sin(v) for v in flat]).reshape(h.shape)
    return np.asarray(xy) @ np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)
