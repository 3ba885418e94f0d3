"""How one generation's two servo angles become one stroke of the arm.

A stroke starts and ends in the model's ``home`` pose (keyframe in ``assets/onearm.xml``:
shoulder servo 60 deg, arm raised; elbow servo 90 deg, forearm in line; tip up). With
commanded angles (shoulder S, elbow E), servo by servo:

1. ``rest``   hold home: the IMU's rest segment (gyro bias, gravity).
2. ``lower``  shoulder to S, elbow straight: for large S the tip lands ahead.
3. ``sweep``  elbow to E: a planted tip drags the body forward (E > 90) or, if the
              tip is down and E < 90, pushes it back.
4. ``raise``  shoulder back to home: the tip comes up.
5. ``return`` elbow back to home, in the air.
6. ``settle`` hold home until the robot is at rest: the IMU's second rest segment.
              At least ``settle_end_s + rest_end_s``; then, in steps of ``check_s``,
              until the IMU says the robot has been still for the last ``rest_end_s``
              (:class:`onearm.sensing.estimate.StillRule`), for at most ``max_settle_s`` in all
              (:meth:`Stroke.wait_still`). A robot still rolling after that gives an
              unmeasurable stroke: its measured fields are NaN.

Each phase lasts as long as the slowest servo needs at its rated speed (paper Table 1:
0.10 s/60 deg) plus ``settle_s`` for the servo to arrive, open loop, as the Pi does it
(hobby servos report no position). The arm is home at every stroke's end, so the next
stroke does not depend on where the last one left the arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from onearm.errors import BadInput


@dataclass(frozen=True)
class Stroke:
    """Timing of a stroke, seconds."""

    rest_start_s: float = 0.10
    settle_s: float = 0.06
    rest_end_s: float = 0.10
    settle_end_s: float = 0.10
    max_settle_s: float = 2.0
    check_s: float = 0.02

    def __post_init__(self) -> None:

        for name in ("rest_start_s", "settle_s", "rest_end_s", "settle_end_s", "max_settle_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise BadInput(f"[stroke] {name} = {v!r} is invalid: give seconds >= 0")
        if not (isinstance(self.check_s, (int, float)) and 0 < self.check_s <= 1):
            raise BadInput(f"[stroke] check_s = {self.check_s!r} is invalid: give seconds in "
                           "(0, 1], e.g. 0.02")

    def wait_still(self, still: Callable[[], bool], hold: Callable[[float], None]) -> bool:
        """After :meth:`phases`: keep holding home until ``still()`` (the IMU record so far
        ends still) or the settle phase has lasted ``max_settle_s``. ``hold(dt_s)``
        holds the home pose for ``dt_s`` while recording. Returns whether the robot
        ended still; both robots (sim and Pi) end their strokes with this."""
        waited = self.settle_end_s + self.rest_end_s  # the settle phase already held
        while not still():
            if waited >= self.max_settle_s - 1e-9:
                return False
            dt = min(self.check_s, self.max_settle_s - waited)
            hold(dt)
            waited += dt
        return True

    def phases(self, home_deg, cmd_deg, speed_dps: float):
        """Yield ``(name, servo targets in degrees, duration_s)`` for one stroke."""
        home = np.asarray(home_deg, dtype=float)
        cmd = np.asarray(cmd_deg, dtype=float)
        poses = [
            ("lower", np.array([cmd[0], home[1]])),
            ("sweep", np.array([cmd[0], cmd[1]])),
            ("raise", np.array([home[0], cmd[1]])),
            ("return", home.copy()),
        ]
        yield "rest", home.copy(), self.rest_start_s
        prev = home
        for name, pose in poses:
            move = float(np.max(np.abs(pose - prev))) / speed_dps
            yield name, pose, move + self.settle_s
            prev = pose
        # the robot must be still for the whole final rest segment the estimator uses
        yield "settle", home.copy(), self.settle_end_s + self.rest_end_s
