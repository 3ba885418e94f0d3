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
from typing import Any

import numpy as np

from onearm.robots.base import Outcome
from onearm.tasks.response import (
    ResponseModel,
)

MEASURED = ("dx_cm", "dy_cm", "dheading_deg")
#: ``input_mode = "motion"``: generations in a row, each asking for another motion, that
#: must be within tolerance for the run to have converged.
MOTION_STREAK = 5
TRUE = ("true_dx_cm", "true_dy_cm", "true_dheading_deg")


class _PhysicalTask:
    """Shared parts: the response model, the measured and true columns, state."""

    error_columns: tuple[str, ...] = ()
    fields: tuple[str, ...] = ()

    def __init__(self, gradient: str, probe_step: float):
        self.response = ResponseModel(self.fields, gradient, probe_step)
        self.extra_columns = MEASURED + TRUE + ("probes", "confirms")
        self._probes = 0
        self.streak_needed = 1  # MOTION_STREAK in the motion input mode
        self.streak = 0
        self.confirms = 0  # confirmation strokes of this generation (set by the loop)

    def _converged_streak(self, ok: bool) -> bool:
        """One generation's verdict; with ``streak_needed`` > 1, that many in a row."""
        if self.streak_needed == 1:
            return ok
        self.streak = self.streak + 1 if ok else 0
        return self.streak >= self.streak_needed

    def output_gradient(self, y, outcome, error, trial, rng) -> np.ndarray:
        counted = [0]

        def counting(yp):
            counted[0] += 1
            return trial(yp)

        o = self.response.motion(outcome)
        if not np.all(np.isfinite(o)):
            # the stroke could not be measured (the robot never came to rest): no update
            return np.zeros_like(np.asarray(y, dtype=float))
        jac = self.response.jacobian(y, outcome, counting, rng)
        self._probes = counted[0]
        return jac.T @ self.loss_gradient(o)

    def model_gradient(self, y, outcome: Outcome) -> np.ndarray:
        """dL/dy at ``y`` from the response model's fit over the strokes made (this one
        added), with no probe stroke; zeros when the fit cannot tell (see
        :meth:`ResponseModel.fitted`)."""
        self.observe(y, outcome)
        o = self.response.motion(outcome)
        jac = self.response.fitted(y) if np.all(np.isfinite(o)) else None
        return np.zeros(len(y)) if jac is None else jac.T @ self.loss_gradient(o)

    def observe(self, y, outcome: Outcome) -> None:
        self.response.add(np.asarray(y, dtype=float), outcome)

    def row(self, outcome: Outcome) -> dict[str, float]:
        r = {f: float(getattr(outcome, f)) for f in MEASURED + TRUE}
        r["probes"] = self._probes
        r["confirms"] = self.confirms
        self._probes = self.confirms = 0
        return r

    def scaled_error(self, outcome: Outcome) -> np.ndarray | None:
        """The measured stroke's error per component in units of its tolerance (NaN:
        unmeasurable); ``None`` when the task has no fixed request to confirm (``crawl``
        with ``required_dx_cm=None``)."""
        raise NotImplementedError

    def miss(self, outcome: Outcome) -> float | None:
        """How far the measured stroke lies outside the tolerance, in tolerances (<= 0:
        within it on every component; inf: unmeasurable); ``None`` as
        :meth:`scaled_error`."""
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
    fields = ("dx_cm", "dheading_deg")
    request_field = "dx_cm"  # the motion the motion input mode asks for

    def __init__(self, required_dx_cm: float | None, tolerance_cm: float,
                 heading_tolerance_deg: float, gradient: str = "model",
                 probe_step: float = 0.05, patience: int = 8):
        super().__init__(gradient, probe_step)
        self.required = None if required_dx_cm is None else float(required_dx_cm)
        self.tol, self.htol = float(tolerance_cm), float(heading_tolerance_deg)
        self.patience = patience
        self.history: list[float] = []  # measured dx of each generation's stroke ("most")
        self._last_dx = math.nan

    def error(self, outcome: Outcome) -> np.ndarray:
        req = self.required
        self._last_dx = float(outcome.dx_cm)
        return np.array([math.nan if req is None else req - outcome.dx_cm,
                         -float(outcome.dheading_deg)])

    def converged(self, error: np.ndarray) -> bool:
        heading_ok = abs(error[1]) <= self.htol
        if self.required is not None:
            return self._converged_streak(bool(abs(error[0]) <= self.tol and heading_ok))
        self.history.append(self._last_dx)  # called once per generation, by the loop
        h, p = np.asarray(self.history), self.patience
        if not heading_ok or len(h) <= p or not np.isfinite(h[-1]) or np.all(np.isnan(h[:-p])):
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

    def loss(self, error: np.ndarray) -> float:
        """Of the stroke whose :meth:`error` was computed last."""
        if self.required is None:
            return _max_loss(self._last_dx, -float(error[1]), self.htol)
        return float(0.5 * error[0] ** 2 + 0.5 * (error[1] / self.htol) ** 2)

    def stroke_loss(self, outcome: Outcome) -> float:
        """The loss of any stroke (a probe's, say) from its measured motion, leaving the
        generation's error alone; NaN when the stroke could not be measured."""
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
    fields = ("dheading_deg",)
    request_field = "dheading_deg"

    def __init__(self, turn_deg: float, tolerance_deg: float, gradient: str = "model",
                 probe_step: float = 0.05):
        super().__init__(gradient, probe_step)
        self.turn, self.tol = float(turn_deg), float(tolerance_deg)

    def error(self, outcome: Outcome) -> np.ndarray:
        return np.array([self.turn - float(outcome.dheading_deg)])

    def converged(self, error: np.ndarray) -> bool:
        return self._converged_streak(bool(abs(error[0]) <= self.tol))

    def set_request(self, turn_deg: float) -> None:
        """The motion input mode: this generation's required heading change, degrees."""
        self.turn = float(turn_deg)

    def scaled_error(self, outcome: Outcome) -> np.ndarray:
        return np.array([(self.turn - float(outcome.dheading_deg)) / self.tol])

    def loss(self, error: np.ndarray) -> float:
        return float(0.5 * error[0] ** 2)

    def loss_gradient(self, o: np.ndarray) -> np.ndarray:
        return np.array([-(self.turn - o[0])])
