"""Tabular Q-learning in the style of the Berkeley CS188 crawler.

The CS188 crawler's state is its discretized (arm, hand) angles, its actions move one
joint one bin up or down, and its reward is the body's forward displacement. Here one
stroke of the robot is one Q-learning step:

* **state** ``s = (i, j)``: the commanded pose, shoulder bin ``i`` and elbow bin ``j`` of
  ``bins`` evenly spaced angles over each servo's ``limits_deg`` (ends included; the
  default 9 x 9 is 22.5 degrees apart);
* **actions**: shoulder one bin down/up, elbow one bin down/up (those that stay in the
  grid), and ``stay``: our stroke is a whole cycle from home and back, so a good pose is
  worth repeating, which the CS188 arm does by cycling through its states;
* **step**: the action gives the next pose ``s'``; the robot performs the stroke at
  ``s'``; the reward is that stroke's :func:`~.common.measured_reward` (measured dx, cm,
  minus 1 cm per degree of measured heading change beyond the tolerance);
* **update**: ``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))``, with the
  CS188 defaults ``alpha = 0.8``, ``gamma = 0.8``; epsilon-greedy with ``epsilon = 0.3``
  (ties broken at random); ``Q`` starts at 0.

The first state is the bin nearest the home pose (shoulder 60, elbow 90 degrees on the
sim), which is also where the robot's arm rests; the first stroke is its first action.
"""

from __future__ import annotations

import numpy as np

from onearm.baselines.common import (
    BudgetExhausted,
    RecordingRobot,
    StrokeRecord,
    measured_reward,
)
from onearm.robots.base import Robot

BINS = 9
ALPHA, GAMMA, EPSILON = 0.8, 0.8, 0.3
HOME_DEG = (60.0, 90.0)
#: (shoulder bin change, elbow bin change); index 0 is ``stay``.
ACTIONS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))


def run(robot: Robot, budget: int, rng: np.random.Generator, heading_tol_deg: float = 2.0,
        bins: int = BINS, alpha: float = ALPHA, gamma: float = GAMMA,
        epsilon: float = EPSILON) -> list[StrokeRecord]:
    """Q-learning for at most ``budget`` strokes on ``robot``; returns every stroke's record."""
    rec = RecordingRobot(robot, budget)
    grid = [np.linspace(lo, hi, bins) for lo, hi in rec.limits_deg]
    q = np.zeros((bins, bins, len(ACTIONS)))
    s = tuple(int(np.argmin(np.abs(g - h))) for g, h in zip(grid, HOME_DEG))
    try:
        while True:
            allowed = [k for k, (di, dj) in enumerate(ACTIONS)
                       if 0 <= s[0] + di < bins and 0 <= s[1] + dj < bins]
            if rng.random() < epsilon:
                a = int(rng.choice(allowed))
            else:
                vals = q[s[0], s[1], allowed]
                a = int(rng.choice([k for k, v in zip(allowed, vals) if v == vals.max()]))
            s2 = (s[0] + ACTIONS[a][0], s[1] + ACTIONS[a][1])
            o = rec.perform([grid[0][s2[0]], grid[1][s2[1]]])
            r = measured_reward(o, heading_tol_deg)
            r = r if np.isfinite(r) else -10.0  # a failed measurement: discourage, go on
            nxt = [k for k, (di, dj) in enumerate(ACTIONS)
                   if 0 <= s2[0] + di < bins and 0 <= s2[1] + dj < bins]
            target = r + gamma * q[s2[0], s2[1], nxt].max()
            q[s[0], s[1], a] += alpha * (target - q[s[0], s[1], a])
            s = s2
    except BudgetExhausted:
        pass
    return rec.records
