"""The task interface the generation loop uses, and the trial callback physical tasks make extra strokes through."""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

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

    def converged(self, error: np.ndarray) -> bool:
        """True when every component is within its tolerance."""
        ...

    def loss(self, error: np.ndarray) -> float:
        """Scalar the gradient descends (dimensionless)."""
        ...

    def output_gradient(self, y: np.ndarray, outcome: Outcome, error: np.ndarray,
                        trial: Trial, rng: np.random.Generator) -> np.ndarray:
        """dLoss/dy at the network outputs ``y`` of this generation."""
        ...

    def row(self, outcome: Outcome) -> dict[str, float]:
        """Values of ``extra_columns`` for this generation."""
        ...

    def observe(self, y: np.ndarray, outcome: Outcome) -> None:
        """A stroke made outside the generations (exploration), for the task to learn from."""
        ...

    def get_state(self) -> dict[str, Any]:
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        ...

