"""Convergence in truth for physical tasks: a stroke within tolerance is made again, and
the run has converged only if its repeats agree. One good reading of a stroke next to a
cliff of the landscape, or a lucky estimate, is not a trained stroke."""

from __future__ import annotations

import math

import numpy as np

from onearm.learner.strategies.base import Generation, Run, Strategy
from onearm.robots.base import Outcome
from onearm.tasks.base import PhysicalTask, Trial



def confirm(task: PhysicalTask, y: np.ndarray, n: int, trial: Trial, first: Outcome
            ) -> tuple[bool, list[float]]:
    """Repeat stroke ``y`` through ``trial`` until ``n`` repeats were measured (each shown
    to the task). True when every repeat is within tolerance and the mean error of
    ``first`` (the generation's own stroke) and the repeats is within ``task.centre`` of
    the tolerance on every component; also the repeats' misses. Stops at the first measured
    repeat outside tolerance; an unmeasurable repeat (NaN: the robot never came to rest)
    is neither for nor against and is made again, at most ``n`` times."""
    misses: list[float] = []
    errors = [task.scaled_error(first)]
    for _ in range(2 * n):
        if len(errors) == n + 1:
            break
        o = trial(y)
        task.observe(y, o)
        misses.append(float(task.miss(o)))
        if math.isinf(misses[-1]):
            continue
        if not misses[-1] <= 0:
            return False, misses
        errors.append(task.scaled_error(o))
    if len(errors) < n + 1:
        return False, misses
    return bool(np.all(np.abs(np.mean(errors, axis=0)) <= np.asarray(task.centre))), misses


class Confirmation(Strategy):
    """``--confirm N``: a generation the task judged converged is confirmed by ``n``
    repeats of its stroke (``confirm`` strokes) when the task has a fixed request."""

    def __init__(self, n: int):
        self.n = int(n)

    def judge(self, run: Run, gen: Generation) -> None:
        if gen.converged and run.task.miss(gen.outcome) is not None:
            gen.converged, _ = confirm(run.task, gen.y, self.n, run.trial("confirm"),
                                       gen.outcome)
