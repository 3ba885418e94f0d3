"""Exploration before learning (Latin-hypercube strokes, the best re-tested), the trust region that returns to the best network after a much worse stroke, and :class:`Reach` (a converged stroke is confirmed by repeats; a robot that cannot make the request is told so)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from onearm.learner.network import Network
from onearm.learner.optim import LevenbergMarquardt, Schedule
from onearm.tasks.base import Task


class TrustRegion:
    """Keeps the network of the best stroke so far. After a stroke worse than it by more
    than ``margin`` (loss units), the network goes back to it and the optimizer's step is
    halved; after a new best, the step grows back (x1.5, up to the configured one). Used by
    physical tasks, whose measured landscape has cliffs (a stroke a few degrees past the
    best one can push the robot backwards)."""

    def __init__(self, margin: float, min_scale: float = 1 / 16, stall: int = 10):
        self.margin, self.min_scale, self.stall = float(margin), min_scale, stall
        self.best_loss = math.inf
        self.best_params: list[float] | None = None
        self.last_improvement = 0

    def judge(self, loss: float, net: Network, opt, generation: int) -> bool:
        """True to update from this stroke as usual; False when the network went back."""
        if not math.isfinite(loss):
            return True
        if loss < self.best_loss:
            if loss < self.best_loss - self.margin / 5:
                self.last_improvement = generation
            self.best_loss, self.best_params = loss, net.get_params().tolist()
            opt.scale = min(1.0, opt.scale * 1.5)
            return True
        if loss > self.best_loss + self.margin and self.best_params is not None:
            net.set_params(np.asarray(self.best_params))
            opt.scale = max(self.min_scale, opt.scale / 2)
            return False
        return True

    def stalled(self, generation: int) -> bool:
        """No real improvement for ``stall`` generations: a local optimum."""
        return generation - self.last_improvement > self.stall

    def restart(self, loss: float, net: Network, generation: int) -> None:
        self.best_loss, self.best_params = loss, net.get_params().tolist()
        self.last_improvement = generation

    def get_state(self) -> dict[str, Any]:
        return {"best_loss": self.best_loss if math.isfinite(self.best_loss) else None,
                "best_params": self.best_params, "last_improvement": self.last_improvement}

    def set_state(self, state: dict[str, Any]) -> None:
        self.best_loss = math.inf if state["best_loss"] is None else state["best_loss"]
        self.best_params = state["best_params"]
        self.last_improvement = state["last_improvement"]



def _explore(n: int, k: int, task: Task, trial, rng: np.random.Generator,
             seen: list[tuple[np.ndarray, float]] | None = None
             ) -> tuple[np.ndarray | None, float]:
    """``n`` exploration strokes spread over the servo box (a seeded Latin hypercube: each
    of the ``k`` servos' ranges cut into ``n`` strata, one stroke in each), then the
    ``RETEST`` best once more; each a counted trial, shown to the task. Returns the
    outputs with the lowest mean loss, and that loss; every stroke's (outputs, loss) is
    appended to ``seen`` when given."""
    strata = np.stack([rng.permutation(n) for _ in range(k)], axis=1)
    ys = EXPLORE_MARGIN + (1 - 2 * EXPLORE_MARGIN) * (strata + rng.uniform(size=(n, k))) / n

    def loss_of(y):
        outcome = trial(y)
        task.observe(y, outcome)
        loss = task.loss(task.error(outcome))
        if seen is not None:
            seen.append((y, loss))
        return loss

    losses = [loss_of(y) for y in ys]
    ranked = [i for i in np.argsort(losses) if math.isfinite(losses[i])][:RETEST]
    if not ranked:
        return None, math.inf
    # some strokes (at a cliff of the landscape) are not repeatable: stroke the best ones
    # once more and keep the best on average
    again = {i: 0.5 * (losses[i] + loss_of(ys[i])) for i in ranked}
    i = min(again, key=lambda j: again[j] if math.isfinite(again[j]) else math.inf)
    return ys[i], again[i]



EXPLORE_MARGIN = 0.05  # keep exploration strokes off the sigmoids' flat ends



RETEST = 2  # best exploration strokes made a second time



def fit_outputs(net: Network, x: float, y_target: np.ndarray, tol: float = 1e-4,
                max_steps: int = 200) -> None:
    """Levenberg-Marquardt steps of the parameters (each output moving at most 0.1) until
    ``net.forward(x)`` is within ``tol`` of ``y_target`` (network units): the loss of the
    target-angles task, with no stroke."""

    lm = LevenbergMarquardt(Schedule(1.0), damping=1e-3, max_step=0.1)
    for step in range(1, max_steps + 1):
        dy = net.forward(x) - np.asarray(y_target)
        if np.max(np.abs(dy)) < tol:
            return
        lm.step(net, x, dy, step)



#: Re-explorations (after the trust region stalled) that found nothing better, after
#: which a physical task whose best stroke is still outside tolerance ends: the robot
#: cannot make the requested stroke (it is told so, with its best measured stroke).
REACH_RESTARTS = 2

#: A confirmed stroke's mean measured error (the stroke and its repeats), as a fraction
#: of the tolerance. The estimate of a robot whose IMU is misaligned or mis-scaled (within
#: the datasheet's +-3 % and a 1 degree mounting error) is off by up to ~0.15 cm at 4 cm
#: (bench/population.py), so a stroke measured at the tolerance's edge may be outside it
#: in truth; aiming the mean inside half the tolerance leaves that margin.
CENTRE = 0.5


class Reach:
    """Convergence in truth for physical tasks: confirmation and the cannot-reach check.

    * :meth:`confirm`: a stroke within tolerance is repeated ``n`` times (each a counted
      trial, shown to the task's response model); the run has converged only if every
      repeat's measured error is within tolerance too and their mean with the first
      reading is within ``CENTRE`` of it. One good reading of a stroke next to a cliff of
      the landscape, or a lucky estimate, is not a trained stroke.
    * :meth:`see` keeps the best measured stroke of the run (the smallest
      :meth:`Task.miss`); :meth:`cannot_reach` is true once ``REACH_RESTARTS``
      re-explorations found nothing better while that best stroke is outside tolerance.
    """

    def __init__(self) -> None:
        self.best_miss = math.inf
        self.best: dict[str, Any] | None = None
        self.failed_restarts = 0

    def see(self, task: Task, outcome) -> None:
        miss = task.miss(outcome) if hasattr(task, "miss") else None
        if miss is not None and miss < self.best_miss:
            self.best_miss = float(miss)
            self.best = {"angles_deg": [float(a) for a in outcome.angles_deg],
                         "dx_cm": float(outcome.dx_cm), "dy_cm": float(outcome.dy_cm),
                         "dheading_deg": float(outcome.dheading_deg)}

    @staticmethod
    def confirm(task: Task, y: np.ndarray, n: int, trial, first) -> tuple[bool, list[float]]:
        """Repeat stroke ``y`` through ``trial`` until ``n`` repeats were measured. True
        when every repeat is within tolerance and the mean error of ``first`` (the
        generation's own stroke) and the repeats is within ``CENTRE`` of the tolerance on
        every component; also the repeats' misses. Stops at the first measured repeat
        outside tolerance; an unmeasurable repeat (NaN: the robot never came to rest) is
        neither for nor against and is made again, at most ``n`` times."""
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
        return bool(np.all(np.abs(np.mean(errors, axis=0)) <= CENTRE)), misses

    def restart_failed(self) -> None:
        self.failed_restarts += 1

    def cannot_reach(self) -> bool:
        return self.failed_restarts >= REACH_RESTARTS and self.best_miss > 0

    def get_state(self) -> dict[str, Any]:
        return {"best_miss": self.best_miss if math.isfinite(self.best_miss) else None,
                "best": self.best, "failed_restarts": self.failed_restarts}

    def set_state(self, state: dict[str, Any] | None) -> None:
        if state:
            self.best_miss = math.inf if state["best_miss"] is None else state["best_miss"]
            self.best, self.failed_restarts = state["best"], state["failed_restarts"]
class LineSearch:
    """``--distance max``: a line search over the strokes, one stroke per generation. The
    best measured stroke is the incumbent; each generation the network is fitted by
    backpropagation (:func:`fit_outputs`) to the next stroke to try, which is the
    generation's stroke, so every trial measures a new stroke.

    The next stroke is one ``step`` (network output units, fractions of each servo's
    range) from the incumbent along a direction: the descent direction ``-dL/dy`` of a
    linear fit of the measured loss of the strokes around the incumbent (:meth:`gradient`;
    the task's response model while that fit cannot tell, a random direction while
    neither can) plus Gaussian noise of ``spread`` (relative to the gradient's unit
    length), without the components that push against a servo limit the incumbent sits
    on. Strokes are clipped to the servo box (``LINE_MARGIN`` inside it, where a sigmoid
    output is still reachable), so a step past an edge lands on it. A stroke better than
    the incumbent's mean becomes the incumbent,
    the step grows x ``GROW`` and the search goes on along the same line; a worse one
    shrinks the step x ``SHRINK`` and draws a new direction (a 1/5-like success rule: the
    step stays where about one stroke in four improves), within [``MIN_STEP``,
    ``MAX_STEP``]. After ``remeasure`` failures in a row the incumbent is made again and
    its loss becomes the mean of its measurements, so one lucky reading does not hold the
    search; after ``stall`` generations with no new incumbent one far stroke
    (``MAX_STEP``, a random direction) looks beyond a local optimum."""

    def __init__(self, step: float, spread: float = 0.3, remeasure: int = 5,
                 stall: int = 8):
        self.step = float(step)
        self.spread, self.remeasure, self.stall = float(spread), int(remeasure), int(stall)
        self.best_loss = math.inf  # mean of the incumbent's measurements, loss units
        self.best_y: list[float] | None = None
        self.n = 0  # measurements in that mean
        self.direction: list[float] | None = None  # the line being followed
        self.failures = 0  # strokes in a row that did not beat the incumbent
        self.since = 0  # generations since the last new incumbent
        self.ys: list[list[float]] = []  # the last MEMORY strokes: outputs, measured loss
        self.losses: list[float] = []

    def start(self, y: np.ndarray, loss: float, n: int,
              seen: list[tuple[np.ndarray, float]] = ()) -> None:
        """The incumbent after exploration: its outputs and mean loss of ``n`` strokes;
        ``seen``, the exploration's strokes (outputs, loss), for the gradient's fit."""
        self.best_y, self.best_loss, self.n = [float(v) for v in y], float(loss), int(n)
        for yy, ll in seen:
            if math.isfinite(ll):
                self.ys.append([float(v) for v in yy])
                self.losses.append(float(ll))
        del self.ys[:-MEMORY], self.losses[:-MEMORY]

    def generation(self, y: np.ndarray, loss: float, grad_y: np.ndarray, net: Network,
                   x: float, rng: np.random.Generator) -> None:
        """After the generation's stroke ``y`` (measured loss ``loss``; ``grad_y`` is the
        response model's dL/dy): judge it and fit the network to the next stroke."""
        y = np.asarray(y, dtype=float)
        if math.isfinite(loss):
            self.ys.append(y.tolist())
            self.losses.append(float(loss))
            del self.ys[:-MEMORY], self.losses[:-MEMORY]
        again = self.best_y is not None and np.max(np.abs(y - self.best_y)) <= 1e-3
        if self.best_y is None or (not again and math.isfinite(loss)
                                   and loss < self.best_loss):
            if self.best_y is not None:  # a better stroke: on along the same line
                self.step = min(MAX_STEP, self.step * GROW)
            self.best_y, self.best_loss, self.n = y.tolist(), float(loss), 1
            self.failures = self.since = 0
        elif again:  # the incumbent made again: its loss is the mean of its strokes
            if math.isfinite(loss):
                total = (0.0 if self.n == 0 else self.best_loss * self.n) + loss
                self.n += 1
                self.best_loss = total / self.n
            self.failures = 0
            self.since += 1
        else:  # worse: a shorter step, a new direction
            self.step = max(MIN_STEP, self.step * SHRINK)
            self.direction = None
            self.failures += 1
            self.since += 1
        self.propose(net, x, grad_y, rng)

    def propose(self, net: Network, x: float, grad_y: np.ndarray,
                rng: np.random.Generator) -> None:
        """Fit the network to the next stroke to try (after :meth:`start`, the first)."""
        jump = self.since > self.stall
        if jump:  # stuck on a local optimum: one far stroke, in a random direction
            self.step, self.direction, self.since = MAX_STEP, None, 0
        best = np.asarray(self.best_y)
        if self.failures >= self.remeasure:
            nxt = best
            self.failures = 0
        else:
            if self.direction is None:
                local = self.gradient()
                grad_y = grad_y if local is None else local
                norm = float(np.linalg.norm(grad_y))
                g = (-np.asarray(grad_y, dtype=float) / norm
                     if math.isfinite(norm) and norm > 0 else np.zeros(len(best)))
                self.direction = _into_box(best, (0 if jump else g), self.spread, rng)
            nxt = np.clip(best + self.step * np.asarray(self.direction),
                          LINE_MARGIN, 1 - LINE_MARGIN)
            if np.max(np.abs(nxt - best)) < 0.25 * self.step:  # the line left the box
                self.direction = _into_box(best, np.zeros(len(best)), 1.0, rng)
                nxt = np.clip(best + self.step * np.asarray(self.direction),
                              LINE_MARGIN, 1 - LINE_MARGIN)
        fit_outputs(net, x, nxt)

    def gradient(self) -> np.ndarray | None:
        """dL/dy at the incumbent from a linear fit of the measured loss of the strokes
        made around it (Gaussian weights of radius twice the step, so the fit sees the
        strokes the search is making); None while they do not span both directions."""
        if len(self.ys) <= len(self.best_y):
            return None
        Y = np.asarray(self.ys) - np.asarray(self.best_y)
        r = max(2 * self.step, 0.05)
        w = np.exp(-np.sum(Y ** 2, axis=1) / (2 * r * r))
        keep = w > 1e-3
        if keep.sum() <= Y.shape[1]:
            return None
        X = np.hstack([np.ones((int(keep.sum()), 1)), Y[keep]]) * np.sqrt(w[keep])[:, None]
        if np.linalg.svd(X[:, 1:], compute_uv=False)[-1] < 0.1 * r:
            return None
        coef = np.linalg.lstsq(X, np.asarray(self.losses)[keep] * np.sqrt(w[keep]),
                               rcond=None)[0]
        return coef[1:]

    def get_state(self) -> dict[str, Any]:
        return {"step": self.step, "n": self.n, "best_y": self.best_y,
                "best_loss": self.best_loss if math.isfinite(self.best_loss) else None,
                "direction": self.direction, "failures": self.failures, "since": self.since,
                "ys": self.ys, "losses": self.losses}

    def set_state(self, state: dict[str, Any]) -> None:
        self.step, self.n, self.best_y = float(state["step"]), int(state["n"]), state["best_y"]
        self.best_loss = math.inf if state["best_loss"] is None else float(state["best_loss"])
        self.direction = state.get("direction")
        self.failures, self.since = int(state.get("failures", 0)), int(state.get("since", 0))
        self.ys = [list(map(float, v)) for v in state.get("ys", [])]
        self.losses = [float(v) for v in state.get("losses", [])]


def _into_box(y: np.ndarray, g: np.ndarray, spread: float, rng: np.random.Generator
              ) -> list[float]:
    """A unit direction: ``g`` plus Gaussian noise of ``spread``, without the components
    that push against a servo limit ``y`` already sits on (a projected direction), so a
    stroke clipped to the box is a new stroke."""
    for _ in range(20):
        d = np.asarray(g, dtype=float) + rng.standard_normal(len(y)) * spread
        d[((y >= 1 - LINE_MARGIN - 1e-9) & (d > 0)) | ((y <= LINE_MARGIN + 1e-9) & (d < 0))] = 0
        if np.linalg.norm(d) > 1e-9:
            return (d / np.linalg.norm(d)).tolist()
    return (-np.sign(np.asarray(y) - 0.5) / math.sqrt(len(y))).tolist()  # into the box


GROW, SHRINK = 1.5, 1.5 ** -0.5
MIN_STEP, MAX_STEP = 0.005, 0.5
MEMORY = 16  # strokes the line search's own gradient fit remembers
#: Line-search strokes stay this far (network units) inside the servo box: 0.18 degrees on
#: 0..180, where a sigmoid output needs a pre-activation of about 6.9, which
#: :func:`fit_outputs` reaches in a few steps.
LINE_MARGIN = 0.001
