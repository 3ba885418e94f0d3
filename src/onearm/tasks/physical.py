"""Physical tasks: learning from the motion the robot measures, not from given angles.

The robot's only feedback is its Outcome's *measured* fields (the IMU estimate:
``dx_cm``, ``dheading_deg``); the ground-truth fields are recorded, never learned from.

Each task turns the measured motion ``o`` into an error and a loss ``L(o)``; the learner
needs ``dL/dy = J^T dL/do`` at the network outputs ``y``, where ``J = do/dy`` is the
robot's response, unknown. :class:`ResponseModel` estimates J in one of three ways
(``gradient`` setting), each stroke it makes counted as a trial:

``model`` (default)
    An online forward model learned from the robot's own trials: a local linear fit of
    the measured motion against the outputs over the recent strokes near ``y``
    (Gaussian-weighted, ridge-regularized). When the recent strokes do not span both
    directions around ``y`` it makes one probe stroke along the direction it knows least;
    otherwise it needs no probe at all.
``fd``
    Forward finite differences: one probe per output, ``y + h e_k``.
``spsa``
    Simultaneous perturbation: one probe at ``y + h delta``, delta in {-1, 1}^n.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from onearm.config import RunConfig
from onearm.robots.base import Outcome
from onearm.tasks.response import ResponseModel

MEASURED = ("dx_cm", "dy_cm", "dheading_deg")
#: ``input_mode = "motion"``: generations in a row, each asking for another motion, that
#: must be within tolerance for the run to have converged.
MOTION_STREAK = 5
TRUE = ("true_dx_cm", "true_dy_cm", "true_dheading_deg")

#: A confirmed stroke's mean measured error (the stroke and its repeats), as a fraction of
#: the tolerance, on a component the task asks for (the crawl's distance, the turn's
#: heading). The estimate of a robot whose IMU is misaligned or mis-scaled (within the
#: datasheet's +-3 % and a 1 degree mounting error) is off by up to ~0.15 cm at 4 cm
#: (bench/population.py), so a stroke measured at the tolerance's edge may be outside it
#: in truth; aiming the mean inside half the tolerance leaves that margin.
TARGET_CENTRE = 0.5
#: The same on a component that is only a bound (the crawl's heading, "within 5 deg"): a
#: tenth of the tolerance (0.5 deg of 5) is the margin. The heading estimate is off by
#: 0.015-0.02 deg (p90, BENCHMARKS.md "The stroke estimator") and by 3 % of the turn with
#: a mis-scaled gyro (0.15 deg at 5 deg); half the tolerance, as for a target, would refuse
#: every stroke that turns more than 2.5 deg, which on the default build is most strokes
#: of 4 cm and more.
LIMIT_CENTRE = 0.9


class _PhysicalTask:
    """Shared parts: the response model, the measured and true columns, the streak of
    generations within tolerance (``streak`` of them in a row converge the run), state."""

    error_columns: tuple[str, ...] = ()
    fields: tuple[str, ...] = ()

    def __init__(self, gradient: str, probe_step: float, streak: int):
        self.response = ResponseModel(self.fields, gradient, probe_step)
        self.extra_columns = MEASURED + TRUE + ("probes", "confirms")
        self.streak_needed = int(streak)
        self.streak = 0  # generations in a row within tolerance (kept when streak_needed > 1)

    def within(self, error: np.ndarray) -> bool:
        """This stroke's error within tolerance on every component."""
        raise NotImplementedError

    def advance(self, outcome: Outcome, error: np.ndarray) -> None:
        if self.streak_needed > 1:
            self.streak = self.streak + 1 if self.within(error) else 0

    def converged(self, error: np.ndarray) -> bool:
        if self.streak_needed == 1:
            return self.within(error)
        return self.streak >= self.streak_needed

    def output_gradient(self, y, outcome, error, trial, rng) -> np.ndarray:
        o = self.response.motion(outcome)
        if not np.all(np.isfinite(o)):
            # the stroke could not be measured (the robot never came to rest): no update
            return np.zeros_like(np.asarray(y, dtype=float))
        jac = self.response.jacobian(y, outcome, trial, rng)
        return jac.T @ self.loss_gradient(o)

    def model_gradient(self, y, outcome: Outcome) -> np.ndarray:
        o = self.response.motion(outcome)
        jac = self.response.fitted(y) if np.all(np.isfinite(o)) else None
        return np.zeros(len(y)) if jac is None else jac.T @ self.loss_gradient(o)

    def loss_gradient(self, o: np.ndarray) -> np.ndarray:
        """dL/do at the measured motion ``o`` (the task's ``fields``)."""
        raise NotImplementedError

    def observe(self, y, outcome: Outcome) -> None:
        self.response.add(np.asarray(y, dtype=float), outcome)

    def row(self, outcome: Outcome, strokes: Mapping[str, int] = {}) -> dict[str, float]:
        r: dict[str, float] = {f: float(getattr(outcome, f)) for f in MEASURED + TRUE}
        r["probes"] = strokes.get("probe", 0)
        r["confirms"] = strokes.get("confirm", 0)
        return r

    def scaled_error(self, outcome: Outcome) -> np.ndarray | None:
        raise NotImplementedError

    def miss(self, outcome: Outcome) -> float | None:
        """inf: the stroke could not be measured."""
        s = self.scaled_error(outcome)
        if s is None:
            return None
        return float(np.max(np.abs(s))) - 1.0 if np.all(np.isfinite(s)) else math.inf

    def get_state(self) -> dict[str, Any]:
        state = {"response": self.response.get_state()}
        if self.streak_needed > 1:
            state["streak"] = self.streak
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        self.response.set_state(state["response"])
        self.streak = int(state.get("streak", 0))


class Crawl(_PhysicalTask):
    """Crawl straight: a required forward displacement per stroke, heading held.

    error = (required_dx_cm - measured dx, 0 - measured heading change). Converged when
    |error_dx| <= ``tolerance_cm`` and |heading change| <= ``heading_tolerance_deg``.
    Loss = 1/2 (e_dx / 1 cm)^2 + 1/2 (e_heading / heading_tolerance)^2.

    With ``required_dx_cm=None`` the robot crawls as far per stroke as it can: the loss is
    -dx / 1 cm + 1 per degree of heading change beyond ``heading_tolerance_deg`` (none
    within it), and the run has converged when, with the heading in
    tolerance, the best measured stroke has not improved by more than ``tolerance_cm``
    over the last ``patience`` generations.
    """

    name = "crawl"
    error_columns = ("error_dx_cm", "error_heading_deg")
    #: the confirmation's bound on the mean scaled error, per component (distance: a
    #: target; heading: a limit)
    centre = (TARGET_CENTRE, LIMIT_CENTRE)
    fields = ("dx_cm", "dheading_deg")
    request_field = "dx_cm"  # the motion the motion input mode asks for

    def __init__(self, required_dx_cm: float | None, tolerance_cm: float,
                 heading_tolerance_deg: float, gradient: str = RunConfig.gradient,
                 probe_step: float = RunConfig.probe_step, patience: int = RunConfig.patience,
                 streak: int = 1):
        super().__init__(gradient, probe_step, streak)
        self.required = None if required_dx_cm is None else float(required_dx_cm)
        self.tol, self.htol = float(tolerance_cm), float(heading_tolerance_deg)
        self.patience = patience
        self.history: list[float] = []  # measured dx of each generation's stroke ("max";
        # NaN where its heading is beyond the tolerance)

    def error(self, outcome: Outcome) -> np.ndarray:
        req = self.required
        return np.array([math.nan if req is None else req - outcome.dx_cm,
                         -float(outcome.dheading_deg)])

    def within(self, error: np.ndarray) -> bool:
        return bool(abs(error[0]) <= self.tol and abs(error[1]) <= self.htol)

    def advance(self, outcome: Outcome, error: np.ndarray) -> None:
        if self.required is None:  # only strokes within the heading count as a best
            dh = float(outcome.dheading_deg)
            self.history.append(float(outcome.dx_cm) if abs(dh) <= self.htol else math.nan)
        else:
            super().advance(outcome, error)

    def converged(self, error: np.ndarray) -> bool:
        """``--distance max``: the heading in tolerance and no improvement of the best
        stroke within the heading tolerance by more than the tolerance over the last
        ``patience`` generations (a longer stroke that turns too far is no best)."""
        if self.required is not None:
            return super().converged(error)
        h, p = np.asarray(self.history), self.patience
        if (not abs(error[1]) <= self.htol or len(h) <= p or not np.isfinite(h[-1])
                or np.all(np.isnan(h[:-p]))):
            return False
        best_before, best_recent = np.nanmax(h[:-p]), np.nanmax(h[-p:])
        return bool(best_recent - best_before < self.tol and h[-1] >= best_recent - self.tol)

    def set_request(self, dx_cm: float) -> None:
        """The motion input mode: this generation's required displacement, cm."""
        self.required = float(dx_cm)

    def scaled_error(self, outcome: Outcome) -> np.ndarray | None:
        if self.required is None:
            return None
        return np.array([(self.required - float(outcome.dx_cm)) / self.tol,
                         -float(outcome.dheading_deg) / self.htol])

    def get_state(self) -> dict[str, Any]:
        return {**super().get_state(), "history": self.history}

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        self.history = [float(v) for v in state["history"]]

    def loss(self, outcome: Outcome) -> float:
        """NaN when the stroke could not be measured."""
        dx, dh = float(outcome.dx_cm), float(outcome.dheading_deg)
        if self.required is None:
            return _max_loss(dx, dh, self.htol)
        return float(0.5 * (self.required - dx) ** 2 + 0.5 * (dh / self.htol) ** 2)

    def loss_gradient(self, o: np.ndarray) -> np.ndarray:
        dx, dh = o
        if self.required is None:
            return np.array([-1.0, HEADING_COST * np.sign(dh) * (abs(dh) > self.htol)])
        return np.array([-(self.required - dx), dh / self.htol ** 2])


#: ``--distance max``: loss per degree of heading change beyond the tolerance, cm/degree.
HEADING_COST = 1.0


def _max_loss(dx: float, dh: float, htol: float) -> float:
    """``--distance max``: -dx / 1 cm + HEADING_COST per degree of |heading change| beyond
    the tolerance (none within it: a stroke in tolerance is judged by its distance only)."""
    return float(-dx + HEADING_COST * max(0.0, abs(dh) - htol))


class Turn(_PhysicalTask):
    """Turn: a required heading change per stroke, degrees (CCW +); the stroke may also
    move the robot forward (the simulated one's turn strokes do, about 3.4 cm).

    error = required - measured heading change; converged when |error| <= tolerance.
    Loss = 1/2 (error / 1 degree)^2. The strokes a robot can make bound the turns it can
    learn: when the required turn is out of reach the run ends unconverged and the
    records show the closest stroke found.
    """

    name = "turn"
    error_columns = ("error_heading_deg",)
    centre = (TARGET_CENTRE,)
    fields = ("dheading_deg",)
    request_field = "dheading_deg"

    def __init__(self, turn_deg: float, tolerance_deg: float,
                 gradient: str = RunConfig.gradient, probe_step: float = RunConfig.probe_step,
                 streak: int = 1):
        super().__init__(gradient, probe_step, streak)
        self.turn, self.tol = float(turn_deg), float(tolerance_deg)

    def error(self, outcome: Outcome) -> np.ndarray:
        return np.array([self.turn - float(outcome.dheading_deg)])

    def within(self, error: np.ndarray) -> bool:
        return bool(abs(error[0]) <= self.tol)

    def set_request(self, turn_deg: float) -> None:
        """The motion input mode: this generation's required heading change, degrees."""
        self.turn = float(turn_deg)

    def scaled_error(self, outcome: Outcome) -> np.ndarray:
        return np.array([(self.turn - float(outcome.dheading_deg)) / self.tol])

    def loss(self, outcome: Outcome) -> float:
        return float(0.5 * (self.turn - float(outcome.dheading_deg)) ** 2)

    def loss_gradient(self, o: np.ndarray) -> np.ndarray:
        return np.array([-(self.turn - o[0])])


#: Per physical task, its error columns' confirmation bounds (its ``centre``), for the
#: reports that say why a stroke in the band did not end a run.
CENTRES: dict[str, dict[str, float]] = {
    t.name: dict(zip(t.error_columns, t.centre)) for t in (Crawl, Turn)}
