"""The goal checks: before generation 1, a crawl distance, a turn or a motion range beyond
what the exploration strokes measured is refused (:class:`Unreachable`), so that no run is
started that cannot end well."""

from __future__ import annotations

import math

from onearm.errors import BadInput
from onearm.learner.strategies.base import Run, Strategy
from onearm.robots.base import Outcome

#: How much better than its best exploration stroke a run may hope to end: a goal beyond
#: REACH_FACTOR times the best measured motion (plus the tolerance) and beyond PLAUSIBLE is
#: refused (learning has ended at 1.7 times the best of 18 exploration strokes).
REACH_FACTOR = 4.0
#: Per stroke, more than any robot of this kind makes (the nominal SG90 robot's best stroke
#: crawls 10.3 cm; the default build turns up to 6 deg, the straight build 0.3 deg). On
#: the SG90 model the strokes that crawl far sit in one corner of the servo box, so 18
#: exploration strokes may see 0.1 cm on a robot that can make 10 cm: below these bounds
#: the goal is the learner's to try (a run that cannot make it ends ``cannot_reach``).
PLAUSIBLE = {"--distance": 20.0, "--turn": 45.0}
#: Exploration strokes needed before a goal is refused (fewer cannot tell what the robot does).
MIN_SEEN = 8


class Unreachable(BadInput):
    """The goal is beyond what the robot's exploration strokes measured it can do."""


def check_goal(flag: str, want: float, tolerance: float, outcomes: list[Outcome]) -> None:
    """Refuse ``want`` (``--distance`` cm or ``--turn`` degrees per stroke) when it is
    beyond what the exploration ``outcomes`` measured (raises :class:`Unreachable`)."""
    name, unit, field = {"--distance": ("moved", "cm", "dx_cm"),
                         "--turn": ("turned", "deg", "dheading_deg")}[flag]
    seen = [float(getattr(o, field)) for o in outcomes]
    seen = [v for v in seen if math.isfinite(v)]
    if not seen or abs(want) <= tolerance:
        return
    best = max(seen) if want > 0 else min(seen)
    reached = max(0.0, best * math.copysign(1.0, want))  # how far it went the wanted way
    limit = max(REACH_FACTOR * reached, PLAUSIBLE[flag])
    if abs(want) - tolerance <= limit or len(seen) < MIN_SEEN:
        return  # within reach, or too few strokes to tell
    ways = {"--distance": ("forward", "backward"),
            "--turn": ("counter-clockwise (+)", "clockwise (-)")}[flag]
    way, other_way = ways if want > 0 else ways[::-1]
    other = max(0.0, -min(seen)) if want > 0 else max(0.0, max(seen))
    beyond = f"goals beyond {limit + tolerance:.1f} {unit} are refused" + (
        f" ({REACH_FACTOR:g} times that plus the tolerance)"
        if REACH_FACTOR * reached >= PLAUSIBLE[flag] else "")
    if flag == "--distance":
        fix = "run --distance max to learn the most it can do, then ask for that or less"
    elif other > reached:
        fix = (f"they turned up to {other:.1f} {unit} {other_way}: ask for a turn that way "
               f"(a {'negative' if want > 0 else 'positive'} --turn) no larger than it can make")
    else:
        fix = "ask for a smaller --turn"
    raise Unreachable(f"{flag} {want:g} {unit} per stroke is beyond this robot: its "
                      f"{len(outcomes)} exploration strokes {name} at most {reached:.1f} {unit} "
                      f"{way}, and {beyond}; {fix}")


def check_range(field: str, lo: float, hi: float, outcomes: list[Outcome]) -> None:
    """The motion input mode: refuse a range [lo, hi] of ``field`` beyond what the
    exploration ``outcomes`` made (measured), by more than their spread: a few strokes
    spread over the servo box rarely hit the best one (on the simulator, 16 reach 0.9 to
    3.7 cm of its 4.6 by seed), so an unlucky exploration can refuse a range the robot
    could make: more ``--explore`` strokes then help."""
    m = [float(getattr(o, field)) for o in outcomes if math.isfinite(getattr(o, field))]
    if not m:
        return
    a, b = min(m), max(m)
    slack = b - a
    if lo < a - slack or hi > b + slack:
        unit = "cm" if field == "dx_cm" else "deg"
        flag = "--distance" if field == "dx_cm" else "--turn"
        raise Unreachable(f"motion range {lo:g}:{hi:g} {unit} is beyond what this robot's "
                          f"exploration strokes reached ({a:.1f} to {b:.1f} {unit}): give a "
                          f"range inside it, e.g. {flag} {max(lo, a):.1f}:{min(hi, b):.1f}")


def _explored(run: Run) -> list[Outcome] | None:
    """The exploration's strokes, when this process made one before generation 1."""
    if run.explored is None:
        return None
    return [o for kind, o in run.strokes if kind == "explore"]


class GoalCheck(Strategy):
    """After the exploration (an earlier strategy), before generation 1: refuse a
    ``--distance`` or ``--turn`` (``flag``) of ``want`` per stroke beyond what it
    measured (:func:`check_goal`)."""

    def __init__(self, flag: str, want: float, tolerance: float):
        self.flag, self.want, self.tolerance = flag, float(want), float(tolerance)

    def start(self, run: Run, fresh: bool) -> None:
        explored = _explored(run) if fresh else None
        if explored is not None:
            check_goal(self.flag, self.want, self.tolerance, explored)


class RangeCheck(Strategy):
    """The motion input mode's :class:`GoalCheck`: refuse a range [lo, hi] of the
    task's ``field`` beyond what the exploration made (:func:`check_range`)."""

    def __init__(self, field: str, lo: float, hi: float):
        self.field, self.lo, self.hi = field, float(lo), float(hi)

    def start(self, run: Run, fresh: bool) -> None:
        explored = _explored(run) if fresh else None
        if explored is not None:
            check_range(self.field, self.lo, self.hi, explored)
