"""The root search of ``crawl --distance D`` and ``turn --turn A`` (the default for both):
a 1-D search of one measured quantity (the crawl's dx, the turn's heading change) along a
line of strokes from the home stroke, the network fitted to each stroke it proposes, lines
changed when one cannot make the request (too short, or, for the crawl, turning more than
the heading tolerance), ``cannot_reach`` once none can.

On the simulated robots a stroke's forward distance grows along any line from the home
stroke (both servos at mid-range, where the tip stays in the air) towards the servo box's
upper edges, and its heading change grows with it (about -0.5 deg per cm on the default
build, +0.5 on its mirror): the requested stroke is where the line crosses the contour of
the request, a root of ``g(t) = q(t) - R`` with ``q`` the quantity (:class:`Quantity`)
taken the request's way (``|A|`` and ``sign(A) * heading`` for a turn). Strokes less than
``DEAD`` along a line barely move the robot, so ``(DEAD, -R)`` stands for a short stroke
not made, until a measured one replaces it.

When every line from home misses the request (short of it, or turning more than the
heading tolerance at it), the crawl searches the servo box's edges (:data:`EDGES`: the
elbow's upper edge, where most robots' farthest strokes within the heading tolerance lie,
then the shoulder's, where the others' do) from the far ends measured on each, before it
gives up: a request near the robot's limit.

Every run of the search ends. A line is given up when its far end is short of the
request, when it turns too much at the request (the crawl), when its quantity jumps across
the request (:meth:`RootSearch._jump`: strokes short and long of it, each beyond the
tolerance, less than ``SAME`` apart along the line, where the tip sticks, then slips, so
no stroke of the line is within tolerance), or after ``LINE_STROKES`` strokes on it,
measured or not, confirmation repeats included (its readings scatter too much for a
confirmation to pass, or a stroke's repeats fail it over and over). A line's strokes stop
at ``LINE_STROKES`` but for the last generation's, which a confirmation of ``n`` repeats
makes up to ``1 + 2 n`` strokes long (an unmeasurable repeat is made again); with L lines
and E edges, and the longest far end made once more after them unless every edge was
searched, a run of the search makes at most ``(L + max(E, 1)) (LINE_STROKES + 2 n)``
strokes: 96 for the crawl, with its four lines, two edges and ``--confirm 2`` (112 with
``--init-network``'s line through its stroke; 80 for the turn, which has no edge), then
ends converged or
``cannot_reach``, :meth:`RootSearch.why` saying why when a jump or ``LINE_STROKES`` gave
a line up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from onearm.learner.strategies.base import Generation, Run, Strategy
from onearm.learner.strategies.fit import fit_outputs
from onearm.robots.base import Outcome
from onearm.tasks.physical import LIMIT_CENTRE, TARGET_CENTRE

#: The home stroke (fractions of each servo's range): the tip in the air, no motion.
HOME = (0.5, 0.5)
#: The far ends of the lines tried, in order (fractions of each servo's range). On the
#: tuning robots' landscape the heading change per cm grows with the shoulder's share of a
#: line (:func:`shoulder_share`): about -0.5 deg/cm on the first line, which reaches 3 to
#: 9 cm, -0.43 on the second (more elbow, 2.5 to 5.4 cm), -0.7 on the third (shoulder
#: first, long and smooth), -0.6 on the box's diagonal (a cliff near its corner on some).
FAR_ENDS = ((0.85, 1.0), (0.7, 1.0), (1.0, 0.7), (1.0, 1.0))
#: The turn's lines, the diagonal first: at a heading change of 4 deg it turns the robot
#: more per cm than the first crawl line (0.72 deg/cm against 0.60 on the nominal default
#: build, 0.61-0.63 against 0.53-0.55 on variants 1 and 3), whose strokes the crawl makes
#: (0.56 deg/cm at 4 cm): ``onearm reach`` steers by the difference of the two.
TURN_FAR_ENDS = ((1.0, 1.0), (0.85, 1.0), (1.0, 0.7), (0.7, 1.0))
#: The crawl's segments along the box's edges, searched after its lines, in order (origin,
#: end, fractions of each servo's range). The elbow's upper edge from the second line's
#: far end to the corner, through the first line's: on most tuning robots a robot's
#: farthest stroke within the heading tolerance lies there (the shoulder at 0.8 to 1.0 of
#: its range), and a request near the robot's limit that every line from home misses,
#: short or turning too much at it, is often within the tolerance there (tuning robot
#: 700003: 8.4 cm, -4.4 deg at the shoulder's 0.8, where its first line turned -4.6 deg).
#: Then the shoulder's upper edge from mid-elbow to the corner, through the third line's
#: far end: on the others the farthest strokes lie there, below that far end (tuning
#: robot 700017: 3.8 cm at the elbow's 0.63, its third line's far end 0.8 cm, the corner
#: and the first line's far end backwards).
EDGES = (((0.7, 1.0), (1.0, 1.0)), ((1.0, 0.5), (1.0, 1.0)))
#: Where an edge's search aims once a stroke on it within the request's tolerance turned
#: too much: this fraction of the confirmation's centre (``TARGET_CENTRE`` of the
#: tolerance) short of the request, where the stroke turns less and its mean can still
#: pass. A request near a robot's limit lies where the heading nears its bound: at 0.9 of
#: its farthest stroke within 5 deg the heading is about the confirmation's 4.5 deg.
EDGE_AIM = 0.6
#: An edge is given up, its strokes all short (or all long) of the request, once the gaps
#: next to its longest stroke (its shortest) are no wider than this (a fraction of it;
#: 0.125 of the elbow's upper edge is 6.75 deg of the shoulder).
EDGE_GAP = 0.125
#: An edge is given up when the longest stroke known (its own, and the far end of every
#: line measured) makes less than this fraction of the request: the robot cannot make it
#: (a request of 30 cm where the lines make 8).
EDGE_REACH = 0.5
#: Fraction of a line from home below which a stroke barely moves the robot (the tuning
#: robots' landscape: dx < 0.3 cm there on every line of ``FAR_ENDS``).
DEAD = 0.45
#: The forward distance of a line's far end on a typical robot, cm: the first stroke from
#: nothing is where a straight rise from ``DEAD`` to it would give the request.
TYPICAL_FAR_CM = 8.5
#: The same for the heading change on the turn's first line (``TURN_FAR_ENDS``), degrees
#: (either way): the median over the nominal default build (4.9; its mirror 5.0) and
#: tuning robots 700000..700007 (3.6 to 6.5 deg, one of them turned back to +5.4 past a
#: cliff near the corner, left out).
TYPICAL_FAR_DEG = 4.8
#: Strokes less than this apart along a line (fractions of it) count as one stroke made
#: again: the secant needs two strokes farther apart than the IMU's noise.
SAME = 0.01
#: Strokes made on one line (search strokes and confirmation repeats, measured or not)
#: after which the line is given up. On variants 1-10 (``--distance`` 4 and 3) and 11-40
#: (2, 5 and 7) a line held its stroke within 7 strokes (at most 4 readings before the
#: generation that converged); with dx read 2.5 times as noisily as the simulated IMU
#: (0.25 cm) 2 runs of 40 used a line up and converged on the next one (the tests' noisy
#: line robot).
LINE_STROKES = 12
#: Strokes on each side of a jump across the request (:meth:`RootSearch._jump`) before the
#: line is given up for it.
JUMP_STROKES = 2
#: Strokes stay this far (network units) inside the servo box, where a sigmoid output is
#: still reachable by :func:`fit_outputs` in a few steps.
MARGIN = 0.002


@dataclass(frozen=True)
class Quantity:
    """What a root search roots on: component ``index`` of a reading (dx cm, heading
    deg), the far ends of the lines it tries, in order (fractions of each servo's range),
    and how much of it a typical robot makes at the first one (``typical_far``, the
    quantity's unit), which places the first stroke from nothing; ``label`` and ``unit``
    name it in the reason a run gives up; ``edges``: segments along the servo box's edges
    (origin, end) searched once every line from home has been given up (``EDGES``)."""

    name: str
    index: int
    far_ends: tuple[tuple[float, float], ...]
    typical_far: float
    label: str
    unit: str
    edges: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()


#: The crawl's forward distance, cm.
DX = Quantity("dx_cm", 0, FAR_ENDS, TYPICAL_FAR_CM, "dx", "cm", EDGES)
#: The turn's heading change, degrees (counter-clockwise +).
HEADING = Quantity("dheading_deg", 1, TURN_FAR_ENDS, TYPICAL_FAR_DEG, "heading change",
                   "deg")


def shoulder_share(far) -> float:
    """The shoulder's share of a line's swing from home to ``far``: the larger, the more
    a stroke of the line turns the robot per cm."""
    d = np.abs(np.asarray(far, dtype=float) - np.asarray(HOME))
    return float(d[0] / max(float(d.sum()), 1e-9))


def line_far(start: np.ndarray, home: np.ndarray = np.asarray(HOME),
             at_home=FAR_ENDS[0]) -> np.ndarray:
    """Where the ray from ``home`` through ``start`` leaves the box (less ``MARGIN``):
    the far end of the line through a given first stroke (``at_home`` for a stroke at
    home, which gives no direction)."""
    d = np.asarray(start, dtype=float) - home
    if np.max(np.abs(d)) < 1e-6:
        return np.asarray(at_home)
    hi = np.where(d > 0, (1 - MARGIN - home) / np.where(d > 0, d, 1), np.inf)
    lo = np.where(d < 0, (MARGIN - home) / np.where(d < 0, d, 1), np.inf)
    s = float(np.min(np.minimum(hi, lo)))
    return home + s * d


@dataclass
class RootState:
    """The root search's state: the lines (their far ends; an edge of :data:`EDGES`, once
    it is searched, as its two ends, four values), the current one, the
    strokes measured on it ((t, dx cm, heading deg), repeats as further entries), the
    far ends' measured quantity (``far_dx``: the mean ``q`` of :class:`RootSearch`, the
    request's way; the crawl's dx, cm), and the stroke proposed (t); the current line's
    unmeasurable strokes (``unmeasured``, repeats included), and the lines given up by a
    jump or by ``LINE_STROKES`` (``given_up``: [``jump`` or ``strokes``, the line and
    what was measured on it] each). The last two are
    written only when they are not empty, so the records of runs that never need them
    are as they were before them."""

    lines: list[list[float]]
    line: int = 0
    points: list[list[float]] = field(default_factory=list)
    far_dx: list[float | None] = field(default_factory=list)
    far_twice: bool = False
    t: float = 1.0
    unmeasured: int = 0
    given_up: list[list[str]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        d = {"lines": self.lines, "line": self.line, "points": self.points,
             "far_dx": self.far_dx, "far_twice": self.far_twice, "t": self.t}
        if self.unmeasured:
            d["unmeasured"] = self.unmeasured
        if self.given_up:
            d["given_up"] = list(self.given_up)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "RootState":
        return cls([list(map(float, v)) for v in d["lines"]], int(d["line"]),
                   [list(map(float, v)) for v in d["points"]],
                   [None if v is None else float(v) for v in d["far_dx"]],
                   bool(d["far_twice"]), float(d["t"]), int(d.get("unmeasured", 0)),
                   [[str(k), str(w)] for k, w in d.get("given_up", [])])


class RootSearch:
    """The search itself, with no robot: :meth:`stroke` is the stroke to make (fractions
    of each servo's range), :meth:`measured` takes its reading(s) and chooses the next;
    ``None`` from :meth:`measured` means no line can make the request.

    The request is ``required`` of the ``quantity`` (cm for :data:`DX`, degrees for
    :data:`HEADING`), within ``tol``; ``bound_tol`` bounds the other component (the
    crawl's heading, degrees; None: it is free, as the turn's dx). Readings are taken the
    request's way: ``q = sign(required) * reading[quantity.index]``, ``R = |required|``.

    On a line ``u(t) = home + t (far - home)``, t in [0, 1], the next t is a false-position
    (regula falsi) step on the mean measured ``g = q - R`` of each stroke once strokes on
    both sides of the request are known, moved a tenth of the bracket off a t already
    measured, else a secant through the two nearest ones (``(DEAD, -R)`` standing for an
    unmade short stroke), clipped to the line. A line is given up when its far end is
    measured short of the request (it is the most the line gives; after the last line and
    the quantity's edges, unless every edge was searched, the longest far end measured
    short is made once more before the search gives up), or,
    with a bound, when a stroke within the request's tolerance has the other component
    beyond ``LIMIT_CENTRE`` of ``bound_tol`` (a confirmed stroke's mean must be within
    it: the next line of a smaller shoulder share, which turns less per cm), or when its
    quantity jumps across the request (:meth:`_jump`), or after ``LINE_STROKES`` strokes
    on it; the next line starts at the same t. After the lines from home, an edge of the
    box (``quantity.edges``) from the far ends measured on it (:meth:`_next_line`,
    :meth:`_edge_t`): there the far end's rule does not hold, and a stroke that turns too
    much lowers the aim (:meth:`_aim`) unless it is short of the confirmation's centre.
    :meth:`why` says why the search gave up, when a jump or ``LINE_STROKES`` had a part
    in it."""

    def __init__(self, required: float, tol: float, bound_tol: float | None,
                 start: np.ndarray | None = None, quantity: Quantity = DX):
        self.quantity = quantity
        self.ask(required, tol, bound_tol)
        lines = [list(map(float, f)) for f in quantity.far_ends]
        if start is None:
            t = DEAD + (1 - DEAD) * min(1.0, self.D / quantity.typical_far)
        else:  # the line through the given first stroke, then the default ones
            far = line_far(np.asarray(start, dtype=float), at_home=quantity.far_ends[0])
            lines = [far.tolist()] + lines
            t = float(np.linalg.norm(np.asarray(start) - HOME) /
                      max(np.linalg.norm(far - np.asarray(HOME)), 1e-9))
        self.s = RootState(lines, 0, [], [None] * len(lines), False, float(t))

    def ask(self, required: float, tol: float, bound_tol: float | None) -> None:
        """The request (see the class): ``R = |required|``, its sign, the tolerances."""
        self.sign = -1.0 if required < 0 else 1.0
        self.D, self.tol = abs(float(required)), float(tol)
        self.htol = None if bound_tol is None else float(bound_tol)

    def _q(self, reading) -> float:
        """A reading's (dx, heading) quantity, the request's way."""
        return self.sign * float(reading[self.quantity.index])

    def _bounded(self, reading) -> float:
        """A reading's other component, the one ``bound_tol`` bounds."""
        return float(reading[1 - self.quantity.index])

    def aimed(self, dx_cm: float, dheading_deg: float) -> bool:
        """Whether a reading is within the confirmation's bounds (``TARGET_CENTRE`` of
        the request's tolerance, and ``LIMIT_CENTRE`` of the bound's if there is one),
        where the mean of a confirmed stroke's readings must be."""
        r = (dx_cm, dheading_deg)
        return bool(abs(self._q(r) - self.D) <= TARGET_CENTRE * self.tol
                    and (self.htol is None
                         or abs(self._bounded(r)) <= LIMIT_CENTRE * self.htol))

    def stroke(self, t: float | None = None) -> np.ndarray:
        """The stroke at ``t`` (default: the one proposed) on the current line."""
        t = self.s.t if t is None else t
        home, far = self._ends()
        return np.clip(home + t * (far - home), MARGIN, 1 - MARGIN)

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        """The current line's origin and far end: home and its far end, or an edge's two
        ends (a line of four values, :data:`EDGES`)."""
        v = self.s.lines[self.s.line]
        return ((np.asarray(v[:2]), np.asarray(v[2:])) if len(v) == 4
                else (np.asarray(HOME), np.asarray(v)))

    def _on_edge(self) -> bool:
        """Whether the current line is a segment of the box's edge (not from home)."""
        return len(self.s.lines[self.s.line]) == 4

    def _aim(self) -> float:
        """The quantity the search roots on the current line: the request, or on an edge
        on which a stroke within its tolerance turned too much, ``EDGE_AIM`` of the
        confirmation's centre short of it (where the edge turns less)."""
        if self._on_edge() and self.htol is not None and any(
                abs(self._q(p[1:]) - self.D) <= self.tol
                and abs(self._bounded(p[1:])) > LIMIT_CENTRE * self.htol
                for p in self.s.points):  # any reading, a repeat's too: the confirmation
            return self.D - EDGE_AIM * TARGET_CENTRE * self.tol  # needs them all within
        return self.D

    def _anchors(self, aim: float | None = None) -> list[tuple[float, float, float]]:
        """On an edge: (t, g, nan) of every far end measured on an earlier line whose
        stroke is one of the edge's (both clipped ``MARGIN`` inside the box, as strokes
        are made: a far end of ``line_far`` lies ``MARGIN`` inside), its mean ``g``
        standing for a stroke made there (``aim``: :meth:`_aim`, when the caller has
        it); [] on a line from home."""
        if not self._on_edge():
            return []
        o, f = self._ends()
        aim, out = self._aim() if aim is None else aim, []
        for k, q in enumerate(self.s.far_dx):
            if q is None or k == self.s.line or len(self.s.lines[k]) == 4:
                continue
            end = np.asarray(self.s.lines[k], dtype=float)
            made = np.clip(end, MARGIN, 1 - MARGIN)
            for p in (end, made):  # on the edge as given, else as made
                t = float(np.clip(np.dot(p - o, f - o) / np.dot(f - o, f - o), 0.0, 1.0))
                if np.linalg.norm(self.stroke(t) - made) < 1e-6:
                    out.append((t, q - aim, math.nan))
                    break
        return out

    def _curve(self) -> list[tuple[float, float, float]]:
        """The current line's strokes: (t, mean g, mean bounded component), strokes less
        than ``SAME`` apart along the line taken as one."""
        groups: list[list[list[float]]] = []
        for p in sorted(self.s.points):
            if groups and p[0] - groups[-1][0][0] < SAME:
                groups[-1].append(p)
            else:
                groups.append([p])
        aim = self._aim()
        made = [(float(np.mean([p[0] for p in g])),
                 float(np.mean([self._q(p[1:]) for p in g])) - aim,
                 float(np.mean([self._bounded(p[1:]) for p in g]))) for g in groups]
        return sorted(made + [a for a in self._anchors(aim)
                              if all(abs(a[0] - m[0]) >= SAME for m in made)])

    def measured(self, readings: list[tuple[float, float]]) -> np.ndarray | None:
        """The measured (dx cm, heading deg) of the stroke proposed (and its repeats):
        the next stroke, or None when no line can make the request."""
        t = self.s.t
        ok = [(dx, dh) for dx, dh in readings if math.isfinite(dx) and math.isfinite(dh)]
        self.s.unmeasured += len(readings) - len(ok)
        if not ok:  # unmeasurable: the same stroke again, within the line's strokes
            used = self._used_up()
            return self._give_up("strokes", used) if used else self.stroke()
        for dx, dh in ok:
            self.s.points.append([t, float(dx), float(dh)])
        q = float(np.mean([self._q(r) for r in ok]))
        other = float(np.mean([self._bounded(r) for r in ok]))
        if t >= 1 - 1e-9:
            self.s.far_dx[self.s.line] = q
        if (self.htol is not None and abs(q - self.D) <= self.tol
                and abs(other) > LIMIT_CENTRE * self.htol
                and (not self._on_edge() or q < self.D - TARGET_CENTRE * self.tol)):
            # this line turns too much at this distance for a confirmed stroke: one
            # that turns less per cm (on an edge, shorter strokes of it, unless this
            # one is already short of the centre)
            return self._next_line(turns_less=True)
        if t >= 1 - 1e-9 and q < self.D - TARGET_CENTRE * self.tol and not self._on_edge():
            return self._next_line()  # the most this line gives is short of a confirmed stroke
        jump, used = self._jump(), self._used_up()
        if jump or used:
            return self._give_up("jump" if jump else "strokes", jump or used)
        t = self._next_t()
        if t is None:  # an edge whose strokes all fall short (or long) of the request
            return self._next_line()
        self.s.t = t
        return self.stroke()

    def _far(self) -> str:
        """The current line, by its far end (fractions of each servo's range)."""
        v = self.s.lines[self.s.line]
        ends = ["(" + ", ".join(f"{x:g}" for x in v[i:i + 2]) + ")" for i in range(0, len(v), 2)]
        return ends[0] if len(ends) == 1 else f"{ends[1]} along the box's edge from {ends[0]}"

    def _jump(self) -> str:
        """Why the current line is given up if its quantity jumps across the request; ""
        otherwise. A jump: a stroke short of the request and one long of it (the mean of
        each one's readings beyond the tolerance, either side) less than ``SAME`` apart
        along the line, so no stroke between them is a new one; with another short and
        another long stroke within ``SAME`` of them, and the line's strokes crossing the
        request once there (every one on the short side short, every one on the long side
        long, either way round). The regula falsi puts several strokes there when the
        line jumps; a noisy line's strokes near the request rarely fall so (a line whose
        readings scatter by 0.4 cm, against 0.1 on the simulated robots, never did in 40
        runs, ``tests/learner/strategies/test_root_search.py``)."""
        by_t: dict[float, list[float]] = {}
        for p in self.s.points:
            by_t.setdefault(p[0], []).append(self._q(p[1:]))
        made = [(t, float(np.mean(v))) for t, v in by_t.items()]
        short = [m for m in made if m[1] < self.D - self.tol]
        long_ = [m for m in made if m[1] > self.D + self.tol]

        def seen(a, b) -> bool:  # another short and another long one about them
            lo, hi = min(a[0], b[0]) - SAME, max(a[0], b[0]) + SAME
            return all(sum(lo < m[0] < hi for m in side) >= JUMP_STROKES
                       for side in (short, long_))

        pairs = [(abs(b[0] - a[0]), a, b) for a in short for b in long_
                 if abs(b[0] - a[0]) < SAME and seen(a, b)
                 and self._one_crossing(made, a[0], b[0])]
        if not pairs:
            return ""
        apart, (_, qa), (_, qb) = min(pairs)
        u = self.quantity.unit
        return (f"{self._far()} (from {self.sign * qa:.2f} to {self.sign * qb:.2f} {u}, "
                f"strokes {apart:.3f} of the line apart)")

    def _one_crossing(self, made: list[tuple[float, float]], ta: float, tb: float) -> bool:
        """Whether the strokes ``made`` (t, mean q) cross the request once, between ``ta``
        (short) and ``tb`` (long): every stroke on ``ta``'s side short, every one on
        ``tb``'s side long."""
        up = tb > ta
        for t, q in made:
            if (t <= ta if up else t >= ta) and q >= self.D:
                return False
            if (t >= tb if up else t <= tb) and q < self.D:
                return False
        return True

    def _used_up(self) -> str:
        """Why the current line is given up once it has had ``LINE_STROKES`` strokes
        (readings kept and unmeasurable strokes); "" before."""
        if len(self.s.points) + self.s.unmeasured < LINE_STROKES:
            return ""
        return self._far() + (f" ({self.s.unmeasured} unmeasurable)" if self.s.unmeasured
                              else "")

    def _give_up(self, kind: str, why: str) -> np.ndarray | None:
        """Give the current line up (``kind`` ``jump`` or ``strokes``, ``why`` the line
        and what was measured on it, kept for :meth:`why`): the next line's stroke, or
        None (see :meth:`_next_line`)."""
        self.s.given_up.append([kind, why])
        return self._next_line()

    def why(self) -> str:
        """Why the search gave up, when a jump or ``LINE_STROKES`` gave a line up, in one
        line: those lines, and that the others could not make the request either; ""
        otherwise (each line was short or turned too much)."""
        if not self.s.given_up:
            return ""

        def on(kind: str) -> str:
            lines = [w for k, w in self.s.given_up if k == kind]
            return f"on the line{'s' if len(lines) > 1 else ''} to {', '.join(lines)}"

        kinds = {k for k, _ in self.s.given_up}
        q = self.quantity
        parts = ([f"its {q.label} jumps across the requested {self.sign * self.D:g} "
                  f"{q.unit} {on('jump')}"] if "jump" in kinds else []) + (
            [f"{LINE_STROKES} strokes held none the confirmation passed {on('strokes')}"]
            if "strokes" in kinds else [])
        if len(self.s.given_up) < len(self.s.lines):
            parts.append("the other lines fell short of it or turned too much")
        return "; ".join(parts)

    def _next_line(self, turns_less: bool = False) -> np.ndarray | None:
        """Give the current line up: the next line from home (with ``turns_less``, the
        next of a smaller shoulder share) at the same t; after the last, the quantity's
        next edge not yet searched (:data:`EDGES`), when far ends measured on the lines
        lie on it and do not tell it cannot make the request (:meth:`_edge_t`); then, if
        some edge was not searched, the longest far end measured short once more; None
        when that was done (or, with ``turns_less`` or when no far end was short, at once:
        the lines turned too much)."""
        if self.s.far_twice:
            return None
        later = []
        if not self._on_edge():
            share = shoulder_share(self.s.lines[self.s.line])
            later = [k for k in range(self.s.line + 1, len(self.s.lines))
                     if len(self.s.lines[k]) == 2
                     and (not turns_less or shoulder_share(self.s.lines[k]) < share - 1e-9)]
        if later:
            self.s.line = later[0]
            self.s.points, self.s.unmeasured = [], 0
            self.s.t = float(np.clip(self.s.t, DEAD, 1.0))
            return self.stroke()
        edges = [[*map(float, e[0]), *map(float, e[1])] for e in self.quantity.edges]
        for edge in [e for e in edges if e not in self.s.lines]:
            # every line from home given up: the box's next edge, from its far ends
            back = (self.s.line, self.s.points, self.s.unmeasured, self.s.t)
            self.s.lines.append(edge)
            self.s.far_dx.append(None)
            self.s.line, self.s.points, self.s.unmeasured = len(self.s.lines) - 1, [], 0
            t = self._next_t() if self._anchors() else None
            if t is not None:
                self.s.t = t
                return self.stroke()
            # nothing measured on it, or what was tells it cannot make the request: not
            # searched, and the state as it was (its records as if it did not exist)
            self.s.lines.pop()
            self.s.far_dx.pop()
            self.s.line, self.s.points, self.s.unmeasured, self.s.t = back
        if turns_less or (edges and all(e in self.s.lines for e in edges)):
            return None  # (every edge searched: the far end again would pass the bound)
        short = [(v, k) for k, v in enumerate(self.s.far_dx)
                 if v is not None and v < self.D - TARGET_CENTRE * self.tol]
        if not short:
            return None
        self.s.far_twice = True
        self.s.line, self.s.points, self.s.t = max(short)[1], [], 1.0
        self.s.unmeasured = 0
        return self.stroke()

    def _next_t(self) -> float | None:
        """The next t on the current line (None: give the edge up, :meth:`_edge_t`)."""
        curve = self._curve()
        neg = [(t, g) for t, g, _ in curve if g < 0]
        pos = [(t, g) for t, g, _ in curve if g >= 0]
        if self._on_edge() and not (neg and pos):
            return self._edge_t(neg, pos)
        if neg and pos:  # bracketed: between the highest short and the lowest long below it
            hi = min(pos)
            below = [p for p in neg if p[0] < hi[0]]
            lo = max(below) if below else max(neg)
            return self._secant(lo, hi, lo[0], hi[0])
        if pos:  # every stroke long: below them, down to DEAD, where nothing moves
            pts = sorted(pos)[:2]
            dead = DEAD if pts[0][0] > DEAD + SAME else 0.0  # long at DEAD: no dead zone
            a, b = (((dead, -self.D), pts[0]) if len(pts) == 1 or pts[1][1] <= pts[0][1]
                    else (pts[0], pts[1]))
            return self._secant(a, b, dead, pts[0][0])
        # every stroke short: beyond them, up to the far end (at once if the line's dx
        # falls: a cliff or a peak is between)
        pts = sorted(neg)[-2:]
        if len(pts) == 2 and pts[1][1] <= pts[0][1]:
            return 1.0
        a, b = ((DEAD, -self.D), pts[-1]) if len(pts) == 1 else (pts[0], pts[1])
        if b[1] <= a[1]:
            return 1.0
        return self._secant(a, b, pts[-1][0], 1.0)

    def _edge_t(self, neg, pos) -> float | None:
        """The next t on an edge while no strokes on both sides of the request are known
        (an edge has no dead zone and need not rise): the middle of the wider gap next to
        the longest stroke known, of the one towards the corner when they are as wide (dx
        rises towards it), or, when all are long, the middle of the gap below the shortest
        (towards the origin), the edge's ends bounding the gaps;
        None (give the edge up) once both gaps are ``EDGE_GAP`` wide or less, or when the
        longest stroke known, on the edge or at any line's far end, is short of
        ``EDGE_REACH`` of the request. Something is known: an edge is
        searched only from far ends measured on it (:meth:`_next_line`)."""
        known = neg or pos
        if not known:
            return 0.5
        best = max(neg, key=lambda p: (p[1], p[0])) if neg else min(pos, key=lambda p: p[1])
        if neg and max([best[1] + self._aim()] + [q for q in self.s.far_dx if q is not None]
                       ) < EDGE_REACH * self.D:  # the longest known, here or at a far end
            return None
        ts = sorted({0.0, 1.0, *(t for t, _ in known)})
        k = ts.index(best[0])
        sides = [(ts[k - 1] if k else None, best[0])]
        if neg:
            sides.append((best[0], ts[k + 1] if k + 1 < len(ts) else None))
        gaps = [(a, b) for a, b in sides
                if a is not None and b is not None and b - a > EDGE_GAP + 1e-9]
        if not gaps:
            return None
        a, b = max(gaps, key=lambda ab: (round(ab[1] - ab[0], 9), ab[0]))
        return 0.5 * (a + b)

    def _secant(self, a, b, lo: float, hi: float) -> float:
        """The secant of points ``a``, ``b`` (t, g) through g = 0, within [lo, hi]; a
        point already measured is nudged by a tenth of the interval (Illinois-like)."""
        (ta, ga), (tb, gb) = a, b
        t = tb if gb == ga else ta - ga * (tb - ta) / (gb - ga)
        lo, hi = min(lo, hi), max(lo, hi)
        t = float(np.clip(t, lo, hi))
        if any(abs(t - p[0]) < 1e-6 for p in self.s.points) and hi > lo:
            t = float(np.clip(t + 0.1 * (hi - lo) * (1 if t < (lo + hi) / 2 else -1), lo, hi))
        return t


def request_of(task) -> tuple[Quantity, float, float, float | None]:
    """What a root search of ``task`` roots on, and its request: (quantity, required,
    tolerance, bound's tolerance or None). A crawl with a required distance: dx, cm,
    its heading bounded; a turn: the heading change, degrees, its dx free."""
    if task.name == "crawl":
        return DX, float(task.required), float(task.tol), float(task.htol)
    if task.name == "turn":
        return HEADING, float(task.turn), float(task.tol), None
    raise ValueError(f"the root search has no quantity for task {task.name!r}")


class RootSearchStrategy(Strategy):
    """``--root-search`` (crawl with a fixed ``--distance``, turn with a ``--turn``
    beyond its tolerance; the default for both): the stroke of each generation is the
    network's output, fitted by backpropagation (:func:`fit_outputs`) to the stroke the
    :class:`RootSearch` proposes from the measured strokes; the optimizer makes no step.
    The task gives the quantity the search roots on (:func:`request_of`). A network
    given by ``--init-network`` (the simulator's prior) makes the first stroke, and the
    first line runs through it; from nothing, the first stroke is the first line's guess
    for the request. When no line can make the request the run ends ``cannot_reach``.
    With ``confirming`` (``--confirm N``, N > 0) a stroke within tolerance ends the search
    only if its reading is aimed (see :meth:`RootSearch.aimed`), since only such a stroke
    can pass the confirmation; with ``--confirm 0`` the task's tolerance alone ends it."""

    key = "root"
    State = RootState

    def __init__(self, from_network: bool, confirming: bool = True):
        self.from_network = from_network
        self.confirming = confirming
        self.search: RootSearch | None = None
        self.readings: list[tuple[float, float]] = []

    def start(self, run: Run, fresh: bool) -> None:
        start = run.net.forward(run.x) if self.from_network else None
        quantity, required, tol, bound = request_of(run.task)  # see loop.root_searches
        if self.search is None:
            self.search = RootSearch(required, tol, bound, start=start, quantity=quantity)
        else:  # restored: its state from the records, its request the task's
            self.search.quantity = quantity
            self.search.ask(required, tol, bound)
        if fresh and start is None:
            fit_outputs(run.net, run.x, self.search.stroke())

    def before(self, run: Run, g: int) -> None:
        self.readings = []

    def judge(self, run: Run, gen: Generation) -> None:
        # confirm only a stroke whose reading could pass the confirmation (its mean within
        # the task's centre): one more search stroke costs less than two repeats
        if self.confirming and gen.converged and not self.search.aimed(
                gen.outcome.dx_cm, gen.outcome.dheading_deg):
            gen.converged = False

    def saw(self, run: Run, outcome: Outcome) -> None:
        self.readings.append((float(outcome.dx_cm), float(outcome.dheading_deg)))

    def update(self, run: Run, gen: Generation) -> bool:
        nxt = self.search.measured(self.readings)
        if nxt is None:
            gen.cannot_reach = True
            gen.why = self.search.why()
        else:
            fit_outputs(run.net, run.x, nxt)
        return True

    def state(self) -> RootState:
        return self.search.s

    def restore(self, state: RootState | None) -> None:
        if state is not None:
            self.search = RootSearch(1.0, 1.0, 1.0)  # its request is the task's, at start
            self.search.s = state
