"""CMA-ES (Hansen's ``cma`` package) over the two servo angles.

Search space: (shoulder, elbow) normalized to [0, 1] over ``robot.limits_deg``, bounded
there (``cma``'s ``bounds`` option). Start: the centre of the box, step size
``sigma0 = 0.25`` (a quarter of each servo's range), the default population for n = 2
(6 strokes per generation). Objective, minimized: ``-measured_reward`` (measured dx minus
the heading penalty; see :func:`~.common.measured_reward`); every evaluation is one
stroke, counted. ``cma`` is seeded from the run's generator (option ``seed``), so a seed
gives the same strokes. When the budget ends in the middle of a generation the partial
generation is not told.
"""

from __future__ import annotations

import numpy as np

from onearm.baselines.common import (
    BudgetExhausted,
    RecordingRobot,
    StrokeRecord,
    measured_reward,
)
from onearm.errors import require
from onearm.robots.base import Robot

SIGMA0 = 0.25


def run(robot: Robot, budget: int, rng: np.random.Generator,
        heading_tol_deg: float = 2.0, sigma0: float = SIGMA0) -> list[StrokeRecord]:
    """CMA-ES for at most ``budget`` strokes on ``robot``; returns every stroke's record."""
    cma = require("cma", "baselines")
    rec = RecordingRobot(robot, budget)
    lo, hi = rec.limits_deg[:, 0], rec.limits_deg[:, 1]
    es = cma.CMAEvolutionStrategy(
        [0.5, 0.5], sigma0,
        {"bounds": [0.0, 1.0], "seed": int(rng.integers(1, 2**31 - 1)), "verbose": -9,
         "tolfun": 0.0, "tolflatfitness": 10**9, "tolx": 0.0, "tolstagnation": 10**9,
         "maxfevals": budget})
    try:
        while True:
            xs = es.ask()
            fs = []
            for x in xs:
                u = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
                fs.append(-measured_reward(rec.perform(lo + (hi - lo) * u), heading_tol_deg))
            es.tell(xs, fs)
            if es.stop() and not es.stop().keys() <= {"maxfevals"}:
                # converged (sigma collapsed): restart around the best seen, as IPOP would
                es = cma.CMAEvolutionStrategy(
                    list(es.result.xbest), sigma0,
                    {"bounds": [0.0, 1.0], "seed": int(rng.integers(1, 2**31 - 1)),
                     "verbose": -9, "maxfevals": budget})
    except BudgetExhausted:
        pass
    return rec.records
