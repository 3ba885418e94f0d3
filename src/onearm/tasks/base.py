"""What the generation loop asks of a task (:class:`Task`), what it also asks of a task the
robot's measured motion decides (:class:`PhysicalTask`), and the trial callback through
which a task makes extra strokes.

Queries (``error``, ``loss``, ``converged``, ``miss``, ``scaled_error``,
``model_gradient``) change nothing; a task's state changes only through the calls that say
so: ``advance`` (a generation was made), ``observe`` (a stroke was made),
``set_request`` (the motion input mode's request), ``output_gradient`` (its probes teach
the response model) and ``set_state``.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

from onearm.robots.base import Outcome

#: ``trial(y)`` performs one stroke for network outputs ``y`` (in (0, 1)) and returns its
#: Outcome. Supplied by the learner so that every stroke is counted and recorded.
Trial = Callable[[np.ndarray], Outcome]


@runtime_checkable
class Task(Protocol):
    """Interface the generation loop uses. ``error_columns`` name the error vector's
    components in generations.csv (with units); ``extra_columns`` are further task
    columns filled by :meth:`row`."""

    name: str
    error_columns: tuple[str, ...]
    extra_columns: tuple[str, ...]

    def error(self, outcome: Outcome) -> np.ndarray:
        """Required minus achieved, one entry per error column, in the column's units."""
        ...

    def loss(self, outcome: Outcome) -> float:
        """The stroke's loss, the scalar the gradient descends (dimensionless)."""
        ...

    def advance(self, outcome: Outcome, error: np.ndarray) -> None:
        """The generation's stroke was made with this ``error``: keep what
        :meth:`converged` judges over generations (a streak, a history)."""
        ...

    def converged(self, error: np.ndarray) -> bool:
        """Whether the run has converged with the generation just :meth:`advance`d:
        every component within its tolerance (over as many generations as the task
        needs)."""
        ...

    def miss(self, outcome: Outcome) -> float | None:
        """How far a stroke lies outside the tolerance, in tolerances (<= 0 within it);
        None when the task has no fixed request a stroke can be confirmed against."""
        ...

    def output_gradient(self, y: np.ndarray, outcome: Outcome, error: np.ndarray,
                        trial: Trial, rng: np.random.Generator) -> np.ndarray:
        """dLoss/dy at the network outputs ``y`` of this generation."""
        ...

    def row(self, outcome: Outcome, strokes: Mapping[str, int] = {}) -> dict[str, float]:
        """Values of ``extra_columns`` for this generation; ``strokes`` counts the
        generation's strokes by kind (``probe``, ``confirm``)."""
        ...

    def observe(self, y: np.ndarray, outcome: Outcome) -> None:
        """A stroke made outside the generations (exploration), for the task to learn from."""
        ...

    def get_state(self) -> dict[str, Any]:
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        ...


@runtime_checkable
class PhysicalTask(Task, Protocol):
    """A task the robot's measured motion decides (crawl, turn): also what the
    exploration, the confirmation, the line search and the motion input mode use."""

    request_field: str
    """The Outcome field the motion input mode asks for (``dx_cm``, ``dheading_deg``)."""

    centre: tuple[float, ...]
    """Per component of :meth:`scaled_error`: the bound on a confirmed stroke's mean
    scaled error (``tasks.physical.TARGET_CENTRE`` for a requested value,
    ``LIMIT_CENTRE`` for a bound)."""

    def set_request(self, value: float) -> None:
        """The motion input mode: this generation's requested motion, in the field's units."""
        ...

    def scaled_error(self, outcome: Outcome) -> np.ndarray | None:
        """A stroke's error per component in units of its tolerance; None as :meth:`miss`."""
        ...

    def model_gradient(self, y: np.ndarray, outcome: Outcome) -> np.ndarray:
        """dL/dy at ``y`` from the response model's fit over the strokes observed, with no
        probe stroke (zeros when the fit cannot tell)."""
        ...
