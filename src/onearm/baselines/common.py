"""What the baselines share: the stroke record, a recording robot, the objectives (the
distance reward and the requested-stroke objective), the success rule of the crawl
benchmark and the confirmation rule of the requested-stroke benchmark."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import partial
from typing import Any, Callable

import numpy as np

from onearm.tasks.physical import Crawl
from onearm.robots.base import Outcome, Robot

#: cm of reward lost per degree of measured heading change beyond the tolerance.
HEADING_COST_CM_PER_DEG = 1.0


@dataclass
class StrokeRecord:
    """One stroke: what was commanded, what the robot measured, what really happened."""

    trial: int
    """1-based count of strokes made on this robot so far (probes included)."""
    shoulder_deg: float
    elbow_deg: float
    """Commanded angles, degrees (after clamping to the servo limits)."""
    dx_cm: float
    dheading_deg: float
    """Measured (IMU estimate): the only feedback a learner may use."""
    true_dx_cm: float
    true_dheading_deg: float
    """Ground truth (simulator), recorded for the benchmark, never learned from."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class BudgetExhausted(Exception):
    """Raised by :class:`RecordingRobot` when a stroke beyond its budget is asked for."""


class RecordingRobot:
    """Wraps a robot: counts and records every stroke; refuses strokes beyond ``budget``.

    Anything else (``limits_deg``, ``n_servos``, state, ``close``) is the wrapped robot's.

    A learner keeps ``incumbent`` (degrees) up to date: the stroke it would make if asked
    to crawl now. With ``check_every`` > 0, after every ``check_every``-th stroke the
    incumbent is made ``eval_strokes`` times and the robot is put back exactly as it was
    (its state, sensor noise included): the learner never sees those strokes, and
    ``checks`` holds (trial, [Outcome, ...]) for each checkpoint.
    """

    def __init__(self, robot: Robot, budget: int | None = None, check_every: int = 0,
                 eval_strokes: int = 2):
        self.robot = robot
        self.budget = budget
        self.records: list[StrokeRecord] = []
        self.n_servos = robot.n_servos
        self.limits_deg = np.asarray(robot.limits_deg, dtype=float)
        self.incumbent: np.ndarray | None = None
        self.check_every, self.eval_strokes = check_every, eval_strokes
        self.checks: list[tuple[int, list[Outcome]]] = []

    def _check(self) -> None:
        inc = self.incumbent
        if inc is None:  # no incumbent yet: the stroke just made
            r = self.records[-1]
            inc = np.array([r.shoulder_deg, r.elbow_deg])
        inc = np.clip(np.asarray(inc, dtype=float), self.limits_deg[:, 0],
                      self.limits_deg[:, 1])
        state = self.robot.get_state()
        outs = [self.robot.perform(inc) for _ in range(self.eval_strokes)]
        self.robot.set_state(state)
        self.checks.append((len(self.records), outs))

    @property
    def left(self) -> int | None:
        return None if self.budget is None else self.budget - len(self.records)

    def perform(self, angles_deg) -> Outcome:
        if self.budget is not None and len(self.records) >= self.budget:
            raise BudgetExhausted(f"budget of {self.budget} strokes used")
        cmd = np.clip(np.asarray(angles_deg, dtype=float), self.limits_deg[:, 0],
                      self.limits_deg[:, 1])
        o = self.robot.perform(cmd)
        self.records.append(StrokeRecord(
            len(self.records) + 1, float(cmd[0]), float(cmd[1]), float(o.dx_cm),
            float(o.dheading_deg), float(o.true_dx_cm), float(o.true_dheading_deg)))
        if self.check_every and len(self.records) % self.check_every == 0:
            self._check()
        return o

    def get_state(self) -> dict[str, Any]:
        return self.robot.get_state()

    def set_state(self, state: dict[str, Any]) -> None:
        self.robot.set_state(state)

    def close(self) -> None:
        self.robot.close()


def recording(robot: Robot, budget: int) -> RecordingRobot:
    """``robot`` itself if it already records (the benchmark's, with its checkpoints, or
    its :class:`Confirming` wrapper), else a new :class:`RecordingRobot` with ``budget``."""
    return (robot if isinstance(robot, (RecordingRobot, Confirming))
            else RecordingRobot(robot, budget))


def to_deg(rec: RecordingRobot, u) -> np.ndarray:
    """Fractions of each servo's range (clipped to [0, 1]) as angles, degrees."""
    lo, hi = rec.limits_deg[:, 0], rec.limits_deg[:, 1]
    return lo + (hi - lo) * np.clip(np.asarray(u, dtype=float), 0.0, 1.0)


#: Where a user starts a local search: the arm raised well back and the elbow bent down
#: towards the floor, a stroke that pushes (not the centre of the box, where the tip
#: stays in the air and no stroke moves the robot), in fractions of each servo's range.
USER_START = (0.7, 0.8)


def measured_reward(outcome: Outcome, heading_tol_deg: float) -> float:
    """Reward of a stroke from its measurement only: measured dx (cm) minus
    ``HEADING_COST_CM_PER_DEG`` per degree of measured |heading change| beyond the
    tolerance. Non-finite measurements (a sensor fault) score -inf."""
    dx, dh = float(outcome.dx_cm), float(outcome.dheading_deg)
    if not (math.isfinite(dx) and math.isfinite(dh)):
        return -math.inf
    return dx - HEADING_COST_CM_PER_DEG * max(0.0, abs(dh) - heading_tol_deg)


def true_value(outcome: Outcome, heading_tol_deg: float) -> float:
    """:func:`measured_reward` of the ground truth: true dx (cm) minus 1 cm per degree of
    true |heading change| beyond the tolerance. The benchmark's quality of a stroke."""
    return float(outcome.true_dx_cm) - HEADING_COST_CM_PER_DEG * max(
        0.0, abs(float(outcome.true_dheading_deg)) - heading_tol_deg)


def success(r: StrokeRecord, threshold_cm: float, heading_tol_deg: float) -> bool:
    """The benchmark's rule, on ground truth: true dx >= threshold, |true heading| <= tol."""
    return r.true_dx_cm >= threshold_cm and abs(r.true_dheading_deg) <= heading_tol_deg


def trials_to_success(records: list[StrokeRecord], threshold_cm: float,
                      heading_tol_deg: float) -> int | None:
    """Trial number of the first successful stroke, or ``None`` if none succeeded."""
    for r in records:
        if success(r, threshold_cm, heading_tol_deg):
            return r.trial
    return None


#: ``run(robot, budget, rng, heading_tol_deg) -> list[StrokeRecord]``
Learner = Callable[[Robot, int, np.random.Generator, float], list[StrokeRecord]]


# -- objectives ------------------------------------------------------------------------
#: ``objective(outcome) -> float``, maximized: a stroke's score from its measurement only.
Objective = Callable[[Outcome], float]


def distance_objective(heading_tol_deg: float) -> Objective:
    """The crawl benchmark's objective (``--distance max``): :func:`measured_reward`."""
    return partial(measured_reward, heading_tol_deg=heading_tol_deg)


def stroke_reward(outcome: Outcome, required_dx_cm: float, heading_tol_deg: float) -> float:
    """Reward of a stroke asked to move ``required_dx_cm``: minus the measured miss
    |dx - required| (cm), minus ``HEADING_COST_CM_PER_DEG`` per degree of measured
    |heading change| beyond the tolerance; 0 is a perfect stroke. Non-finite
    measurements score -inf."""
    dx, dh = float(outcome.dx_cm), float(outcome.dheading_deg)
    if not (math.isfinite(dx) and math.isfinite(dh)):
        return -math.inf
    return -abs(dx - required_dx_cm) - HEADING_COST_CM_PER_DEG * max(0.0, abs(dh) - heading_tol_deg)


def stroke_objective(required_dx_cm: float, heading_tol_deg: float) -> Objective:
    """The requested-stroke objective: :func:`stroke_reward` for ``required_dx_cm``."""
    return partial(stroke_reward, required_dx_cm=float(required_dx_cm),
                   heading_tol_deg=float(heading_tol_deg))


def objective_of(objective: Objective | None, heading_tol_deg: float) -> Objective:
    """``objective``, or the distance objective when it is ``None`` (the baselines'
    default, as before the requested-stroke benchmark)."""
    return distance_objective(heading_tol_deg) if objective is None else objective


def start_of(start, rng: np.random.Generator) -> np.ndarray:
    """A local search's first stroke (fractions of each servo's range): ``start``, or a
    uniform draw from ``rng`` when it is ``None`` (a learner starting from nothing)."""
    return rng.uniform(0.0, 1.0, size=2) if start is None else np.asarray(start, dtype=float)


# -- the requested-stroke benchmark's confirmation rule --------------------------------
#: Repeats of a stroke measured within tolerance before it counts as learned (onearm's
#: ``--confirm`` default for physical tasks, ``onearm.config``'s ``confirm_strokes``).
CONFIRM_REPEATS = 2
#: The mean measured error of the stroke and its repeats must lie within these fractions
#: of the tolerance, distance and heading: onearm's own rule (its crawl task's ``centre``:
#: the distance a target, the heading a bound).
CONFIRM_CENTRE = Crawl.centre


@dataclass(frozen=True)
class StrokeGoal:
    """The requested stroke: ``dx_cm`` forward within ``tol_cm``, heading change within
    ``heading_tol_deg``."""

    dx_cm: float
    tol_cm: float = 0.5
    heading_tol_deg: float = 5.0

    def scaled(self, dx_cm: float, dheading_deg: float) -> np.ndarray:
        """The error of a reading per component in tolerances (NaN if unmeasured)."""
        return np.array([(self.dx_cm - dx_cm) / self.tol_cm, -dheading_deg / self.heading_tol_deg])

    def within(self, dx_cm: float, dheading_deg: float) -> bool:
        """Whether a reading (measured or true) lies within tolerance on both components."""
        s = self.scaled(dx_cm, dheading_deg)
        return bool(np.all(np.isfinite(s)) and np.all(np.abs(s) <= 1.0))


def confirmed(goal: StrokeGoal, readings, repeats: int = CONFIRM_REPEATS) -> bool:
    """The one confirmation rule of the requested-stroke benchmark, for every learner (it
    is onearm's own, ``onearm.learner.strategies.confirm.confirm``): ``readings`` are the
    measured (dx_cm, dheading_deg) of one stroke and its repeats, in order; true when
    there are ``repeats + 1`` of them, each within tolerance, and their mean error is
    within ``CONFIRM_CENTRE`` of the tolerance on each component (distance, heading)."""
    readings = [(float(dx), float(dh)) for dx, dh in readings]
    if len(readings) != repeats + 1 or not all(goal.within(*r) for r in readings):
        return False
    mean = np.mean([goal.scaled(*r) for r in readings], axis=0)
    return bool(np.all(np.abs(mean) <= np.asarray(CONFIRM_CENTRE)))


class Converged(Exception):
    """Raised by :class:`Confirming` once a stroke is confirmed: the run has converged."""

    def __init__(self, angles_deg: np.ndarray, strokes: int):
        super().__init__(f"converged after {strokes} strokes at {np.round(angles_deg, 2)} deg")
        self.angles_deg, self.strokes = np.asarray(angles_deg, dtype=float), int(strokes)


class Confirming:
    """Wraps a robot (a :class:`RecordingRobot`, which counts strokes against the budget)
    and applies :func:`confirmed` to the stream of strokes: raises :class:`Converged` as
    soon as the last ``repeats + 1`` strokes are one command and pass the rule.

    With ``repeat=True`` (the peers, which have no confirmation of their own) every
    stroke measured within tolerance is made again at once, up to ``repeats`` times,
    stopping at the first repeat outside tolerance (each a counted stroke; the learner
    is told only the first reading). With ``repeat=False`` (onearm, whose loop makes its
    own repeats) the stream is only judged. ``seconds`` sums every stroke's
    ``duration_s`` (the robot time).
    """

    def __init__(self, robot, goal: StrokeGoal, repeat: bool, repeats: int = CONFIRM_REPEATS):
        self.robot, self.goal, self.repeat, self.repeats = robot, goal, repeat, repeats
        self.n_servos = robot.n_servos
        self.limits_deg = np.asarray(robot.limits_deg, dtype=float)
        self.tail: list[tuple[np.ndarray, float, float]] = []  # (command, dx, dheading)
        self.seconds = 0.0
        self.strokes = 0

    def __getattr__(self, name):  # incumbent, records, get_state, ...: the wrapped robot's
        return getattr(self.robot, name)

    def __setattr__(self, name, value):
        if name == "incumbent":  # the learners set it on the robot they were given
            setattr(self.robot, name, value)
        else:
            super().__setattr__(name, value)

    def _stroke(self, command: np.ndarray) -> Outcome:
        o = self.robot.perform(command)
        self.strokes += 1
        self.seconds += float(o.duration_s)
        same = bool(self.tail) and np.allclose(self.tail[-1][0], command, atol=1e-9, rtol=0)
        self.tail = (self.tail if same else []) + [(command, float(o.dx_cm), float(o.dheading_deg))]
        if len(self.tail) >= self.repeats + 1 and confirmed(
                self.goal, [(dx, dh) for _, dx, dh in self.tail[-(self.repeats + 1):]],
                self.repeats):
            raise Converged(command, self.strokes)
        return o

    def perform(self, angles_deg) -> Outcome:
        command = np.clip(np.asarray(angles_deg, dtype=float), self.limits_deg[:, 0],
                          self.limits_deg[:, 1])
        first = self._stroke(command)
        if self.repeat and self.goal.within(first.dx_cm, first.dheading_deg):
            for _ in range(self.repeats):
                o = self._stroke(command)
                if not self.goal.within(o.dx_cm, o.dheading_deg):
                    break
        return first
