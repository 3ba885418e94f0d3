"""How one generation's two servo angles become one stroke of the arm.

A stroke starts and ends in the model's ``home`` pose (keyframe in ``assets/onearm.xml``:
shoulder servo 120 deg, elbow servo 30 deg, tip up). With commanded angles
(shoulder S, elbow E), servo by servo:

1. ``rest``   hold home: the IMU's rest segment (gyro bias, gravity).
2. ``swing``  shoulder to S, elbow still folded (tip in the air for most S).
3. ``plant``  elbow to E: the tip comes down onto the ground (if E reaches it).
4. ``pull``   shoulder back to home with the elbow held at E: a planted tip drags the
              body forward (S < home) or pushes it back (S > home).
5. ``lift``   elbow back to home: tip up.
6. ``settle`` hold home until the robot is at rest: the IMU's second rest segment.

Each phase lasts as long as the slowest servo needs at its rated speed (paper Table 1:
0.10 s/60 deg) plus ``settle_s`` for the servo to arrive, open loop, as the Pi does it
(hobby servos report no position). The arm is home at every stroke's end, so the next
stroke does not depend on where the last one left the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Stroke:
    """Timing of a stroke, seconds."""

    rest_start_s: float = 0.10
    settle_s: float = 0.06
    rest_end_s: float = 0.10
    settle_end_s: float = 0.10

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
