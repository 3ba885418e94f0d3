"""A one-line rule that a look at the landscape suggests: search along the servo box's
diagonal towards its corner, a 1-D root find of the measured dx.

On the simulated robots about three quarters of the box barely moves the robot, dx grows
towards the corner where both servos are at their highest (``bench/stroke_benchmark.py``'s
landscape), and heading barely varies. So the rule: strokes ``u(t) = a + t (1 - a)`` on
the line from ``a`` to the corner (1, 1) (or another ``far`` end; fractions of each
servo's range), first the far end (t = 1), then ``a`` (t = 0), then regula falsi (the Illinois variant) on
``measured dx - required_dx_cm`` over ``t`` in [``-1``, 1] (clipped to the box). ``a`` is
(``low``, ``low``), or a given ``start`` (the user's stroke). If even the corner falls
short, the corner is made again (the most this line gives). The incumbent is the stroke
of smallest measured miss.
"""

from __future__ import annotations

import math

import numpy as np

from onearm.baselines.common import (
    BudgetExhausted,
    StrokeRecord,
    recording,
    to_deg,
)
from onearm.robots.base import Robot


def illinois(g, lo: float, g_lo: float, hi: float, g_hi: float) -> None:
    """Regula falsi (the Illinois variant) for a root of ``g`` between ``lo`` and ``hi``
    (``g_lo = g(lo)`` < 0 < ``g_hi = g(hi)`` when they bracket it; if not, the secant point
    is clipped to [lo, hi]). Runs until ``g`` raises (each call is a stroke: the budget or
    a confirmation ends it)."""
    side = 0
    while True:
        t = hi if g_hi == g_lo else lo - g_lo * (hi - lo) / (g_hi - g_lo)
        t = float(np.clip(t, min(lo, hi), max(lo, hi)))
        gt = g(t)
        if gt > 0:
            hi, g_hi = t, gt
            if side == 1:
                g_lo /= 2.0
            side = 1
        else:
            lo, g_lo = t, gt
            if side == -1:
                g_hi /= 2.0
            side = -1


def run(robot: Robot, budget: int, rng: np.random.Generator, heading_tol_deg: float = 5.0,
        required_dx_cm: float = 4.0, low: float = 0.5, start=None,
        far=(1.0, 1.0)) -> list[StrokeRecord]:
    """The diagonal rule for at most ``budget`` strokes on ``robot``; every stroke's record.
    ``far`` is the line's far end (fractions; the corner by default, another point of
    the box's upper edges for a line the landscape of another build suggests). (``rng``
    and ``heading_tol_deg`` are unused: the rule has no draws.)"""
    rec = recording(robot, budget)
    a = np.full(2, float(low)) if start is None else np.asarray(start, dtype=float)
    b = np.asarray(far, dtype=float)
    best = [math.inf]

    def g(t: float) -> float:  # measured dx minus the request, cm (NaN: unmeasured)
        u = np.clip(a + t * (b - a), 0.0, 1.0)
        o = rec.perform(to_deg(rec, u))
        miss = float(o.dx_cm) - required_dx_cm
        if math.isfinite(miss) and abs(miss) < best[0]:
            best[0], rec.incumbent = abs(miss), to_deg(rec, u)
        return miss if math.isfinite(miss) else 0.0

    try:
        hi, g_hi = 1.0, g(1.0)
        while g_hi < 0:  # even the corner falls short: the most the line gives
            g_hi = g(1.0)
        lo, g_lo = 0.0, g(0.0)
        if g_lo > 0:
            lo, g_lo = -1.0, g(-1.0)
        illinois(g, lo, g_lo, hi, g_hi)
    except BudgetExhausted:
        pass
    return rec.records
