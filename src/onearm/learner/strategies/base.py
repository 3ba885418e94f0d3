"""The strategy interface and what the generation loop shares with its strategies: the
run (:class:`Run`: the robot, the task, the network, its optimizer, the generator, the
strokes) and the generation in the making (:class:`Generation`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from onearm.angles import AngleMap
from onearm.learner.network import Network
from onearm.learner.optim import GradientDescent
from onearm.robots.base import Outcome, Robot
from onearm.tasks.base import Task, Trial


@dataclass
class Generation:
    """One generation as the flow chart computes it, filled in order."""

    g: int
    """The generation's number, from 1."""
    x: float
    """The input value."""
    network: dict[str, Any]
    """The network that made the stroke (before this generation's update)."""
    y: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The network's outputs, in (0, 1)."""
    outcome: Outcome | None = None
    error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loss: float = math.nan
    lr: float = math.nan
    converged: bool = False
    cannot_reach: bool = False
    """The robot cannot make the request: the run ends (see ``best_stroke``)."""
    why: str = ""
    """With ``cannot_reach``, a strategy's reason beyond the best stroke, if it has one."""


@dataclass
class Explored:
    """What an exploration found: the best outputs (None if no stroke could be measured)
    and their mean loss, and every stroke's (outputs, loss)."""

    best: np.ndarray | None
    loss: float
    seen: list[tuple[np.ndarray, float]]


@dataclass
class Run:
    """What the generations of one run share. ``strokes`` and ``measured`` hold the
    current generation's strokes (generation 1's also the first exploration's)."""

    amap: AngleMap
    robot: Robot
    task: Task
    net: Network
    opt: GradientDescent
    """The optimizer (any of ``onearm.learner.optim``): ``step``, ``schedule``, ``scale``."""
    rng: np.random.Generator
    x: float
    trials: int = 0
    strategies: list["Strategy"] = field(default_factory=list)
    explored: Explored | None = None
    """The exploration before generation 1, if one was made in this process."""
    strokes: list[tuple[str, Outcome]] = field(default_factory=list)
    measured: list[dict[str, Any]] = field(default_factory=list)

    def stroke(self, y: np.ndarray, kind: str) -> Outcome:
        """One counted stroke for outputs ``y``: ``main`` (the generation's), ``explore``,
        ``confirm`` or ``probe``; recorded, and shown to every strategy."""
        self.trials += 1
        command = self.amap.denormalize(y)
        outcome = self.robot.perform(command)
        self.strokes.append((kind, outcome))
        self.measured.append({"kind": kind, "command_deg": json_floats(command),
                              "measured": json_floats([outcome.dx_cm, outcome.dy_cm,
                                                       outcome.dheading_deg])})
        for s in self.strategies:
            s.saw(self, outcome)
        return outcome

    def trial(self, kind: str) -> Trial:
        """``trial(y)``: a stroke of ``kind``, for the task and the strategies."""
        return lambda y: self.stroke(y, kind)

    def counts(self) -> dict[str, int]:
        """This generation's strokes by kind."""
        out: dict[str, int] = {}
        for m in self.measured:
            out[m["kind"]] = out.get(m["kind"], 0) + 1
        return out


class Strategy:
    """A part of the learner beyond the flow chart. Every hook does nothing unless a
    strategy overrides it; the loop calls them in the order of ``Run.strategies``.

    ``key`` names the strategy's state in a record's ``after`` (None: it has none);
    ``State`` is its typed state, with ``to_json`` and ``from_json``.
    """

    key: ClassVar[str | None] = None
    State: ClassVar[Any] = None

    def start(self, run: Run, fresh: bool) -> None:
        """Before this process's first generation: generation 1 (``fresh``) or the one
        after the last recorded (a resumed run, its state restored)."""

    def before(self, run: Run, g: int) -> None:
        """Generation ``g`` begins, before the feedforward."""

    def saw(self, run: Run, outcome: Outcome) -> None:
        """A stroke was made (any kind)."""

    def judge(self, run: Run, gen: Generation) -> None:
        """After the task's verdict: may overturn ``gen.converged``."""

    def update(self, run: Run, gen: Generation) -> bool:
        """An unconverged generation's update instead of the gradient step: True when
        this strategy made it (or decided there is none)."""
        return False

    def end(self, run: Run) -> bool:
        """The run reached max_generations: True when the strategy changed the network,
        which is then the one saved."""
        return False

    def state(self) -> Any:
        """The typed state to record after each generation."""
        return None

    def restore(self, state: Any) -> None:
        """Go on from a :meth:`state` (None: the records hold none, keep the start)."""


def json_floats(values) -> list[float | None]:
    """Floats for JSON: NaN (no required value, an unmeasurable stroke) as null."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def finite_or_none(v: float) -> float | None:
    """A float for JSON: inf and NaN as null."""
    return float(v) if math.isfinite(v) else None


def inf_if_none(v: float | None) -> float:
    """:func:`finite_or_none` back: null as inf."""
    return math.inf if v is None else float(v)
