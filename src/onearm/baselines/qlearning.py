"""Tabular Q-learning in the style of the Berkeley CS188 crawler.

The CS188 crawler's state is its discretized (arm, hand) angles, its actions move one
joint one bin up or down, and its reward is the body's forward displacement. Here one
stroke of the robot is one Q-learning step:

* **state** ``s = (i, j)``: the commanded pose, shoulder bin ``i`` and elbow bin ``j`` of
  ``bins = (n_shoulder, n_elbow)`` evenly spaced angles over each servo's ``limits_deg``
  (ends included; CS188's crawler has 9 arm and 13 hand states, the default);
* **actions**: shoulder one bin down/up, elbow one bin down/up (those that stay in the
  grid), and ``stay``: our stroke is a whole cycle from home and back, so a good pose is
  worth repeating, which the CS188 arm does by cycling through its states;
* **step**: the action gives the next pose ``s'``; the robot performs the stroke at
  ``s'``; the reward is that stroke's :func:`~.common.measured_reward` (measured dx, cm,
  minus 1 cm per degree of measured heading change beyond the tolerance);
* **update**: ``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))``, with the
  CS188 crawler's settings ``alpha = 0.8``, ``gamma = 0.8``, epsilon-greedy with
  ``epsilon = 0.5`` (ties broken at random); ``Q`` starts at 0.
* **incumbent** (the stroke it would make if asked to crawl now): the pose whose
  ``stay`` value is highest (the pose worth repeating), the current one while Q is 0.

The first state is the bin nearest the home pose (shoulder 60, elbow 90 degrees on the
sim), which is also where the robot's arm rests; the first stroke is its first action.
"""

from __future__ import annotations

import numpy as np

from onearm.baselines.common import (
    BudgetExhausted,
    StrokeRecord,
    measured_reward,
    recording,
)
from onearm.robots.base import Robot

BINS = (9, 13)
ALPHA, GAMMA, EPSILON = 0.8, 0.8, 0.5
HOME_DEG = (60.0, 90.0)
#: (shoulder bin change, elbow bin change); index 0 is ``stay``.
ACTIONS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))


def run(robot: Robot, budget: int, rng: np.random.Generator, heading_tol_deg: float = 2.0,
        bins=BINS, alpha: float = ALPHA, gamma: float = GAMMA,
        epsilon: float = EPSILON) -> list[StrokeRecord]:
    """Q-learning for at most ``budget`` strokes on ``robot``; returns every stroke's record."""
    rec = recording(robot, budget)
    nb = (bins, bins) if isinstance(bins, int) else tuple(bins)
    grid = [np.linspace(lo, hi, n) for (lo, hi), n in zip(rec.limits_deg, nb)]
    q = np.zeros((nb[0], nb[1], len(ACTIONS)))
    s = tuple(int(np.argmin(np.abs(g - h))) for g, h in zip(grid, HOME_DEG))

    def inside(i, j):
        return 0 <= i < nb[0] and 0 <= j < nb[1]

    try:
        while True:
            allowed = [k for k, (di, dj) in enumerate(ACTIONS) if inside(s[0] + di, s[1] + dj)]
            if rng.random() < epsilon:
                a = int(rng.choice(allowed))
            else:
                vals = q[s[0], s[1], allowed]
                a = int(rng.choice([k for k, v in zip(allowed, vals) if v == vals.max()]))
            s2 = (s[0] + ACTIONS[a][0], s[1] + ACTIONS[a][1])
            o = rec.perform([grid[0][s2[0]], grid[1][s2[1]]])
            r = measured_reward(o, heading_tol_deg)
            r = r if np.isfinite(r) else -10.0  # a failed measurement: discourage, go on
            nxt = [k for k, (di, dj) in enumerate(ACTIONS) if inside(s2[0] + di, s2[1] + dj)]
            target = r + gamma * q[s2[0], s2[1], nxt].max()
            q[s[0], s[1], a] += alpha * (target - q[s[0], s[1], a])
            s = s2
            stay = q[:, :, 0]
            i, j = np.unravel_index(int(np.argmax(stay)), stay.shape) if stay.max() > 0 else s
            rec.incumbent = np.array([grid[0][i], grid[1][j]])
    except BudgetExhausted:
        pass
    return rec.records
