"""The requested-stroke benchmark's objective and confirmation rule, on a cheap fake robot
(no simulator): a plane of dx over the servo box, with optional scripted readings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fake_robots import FormulaRobot
from onearm.baselines import LEARNERS
from onearm.baselines.common import (
    CONFIRM_CENTRE,
    BudgetExhausted,
    Confirming,
    Converged,
    RecordingRobot,
    StrokeGoal,
    confirmed,
    distance_objective,
    measured_reward,
    stroke_objective,
    stroke_reward,
)
from onearm.robots.base import Outcome

GOAL = StrokeGoal(4.0, 0.5, 5.0)


class PlaneRobot(FormulaRobot):
    """dx = 8 cm x (mean of the two angles' fractions of 0..180 deg), heading 0; each
    stroke 1.5 s. ``readings`` (a list of dx values) replaces the next measurements."""

    duration_s = 1.5

    def __init__(self, readings=()):
        self.readings = list(readings)
        self.calls = 0

    def motion(self, a):
        self.calls += 1
        dx = 8.0 * float(np.mean(a / 180.0))
        if self.readings:
            dx = self.readings.pop(0)
        return dx, 0.0


def _o(dx, dh=0.0):
    return Outcome(np.zeros(2), dx_cm=dx, dheading_deg=dh)


def test_stroke_reward_is_minus_the_miss_and_the_heading_beyond_tolerance():
    assert stroke_reward(_o(4.0), 4.0, 5.0) == 0.0
    assert stroke_reward(_o(3.2), 4.0, 5.0) == pytest.approx(-0.8)
    assert stroke_reward(_o(4.5, 7.0), 4.0, 5.0) == pytest.approx(-0.5 - 2.0)
    assert stroke_reward(_o(4.0, -4.0), 4.0, 5.0) == 0.0
    assert stroke_reward(_o(math.nan), 4.0, 5.0) == -math.inf
    f = stroke_objective(4.0, 5.0)
    assert f(_o(5.0)) == pytest.approx(-1.0) and f(_o(3.0)) == f(_o(5.0))


def test_distance_objective_is_the_measured_reward():
    f = distance_objective(2.0)
    for o in (_o(3.0, 1.0), _o(6.0, -4.0), _o(math.nan)):
        assert f(o) == measured_reward(o, 2.0)


def test_confirmation_rule():
    assert confirmed(GOAL, [(4.1, 0.0), (3.9, 1.0), (4.2, -1.0)])
    assert not confirmed(GOAL, [(4.1, 0.0), (3.9, 0.0)])  # too few repeats
    assert not confirmed(GOAL, [(4.1, 0.0), (4.6, 0.0), (4.0, 0.0)])  # a repeat outside
    # each within tolerance, their mean beyond half of it: a stroke at the edge
    edge = 4.0 + 0.5 * (CONFIRM_CENTRE[0] + 0.2)
    assert GOAL.within(edge, 0.0) and not confirmed(GOAL, [(edge, 0.0)] * 3)
    # the heading is a bound: kept within 4.5 of its 5 deg (CONFIRM_CENTRE[1]), not 2.5
    assert confirmed(GOAL, [(4.0, -4.0)] * 3)
    assert not confirmed(GOAL, [(4.0, -4.7)] * 3)
    assert not confirmed(GOAL, [(4.0, 0.0), (math.nan, 0.0), (4.0, 0.0)])


def test_peers_strokes_within_tolerance_are_repeated_and_confirmed():
    rec = RecordingRobot(PlaneRobot(), budget=20)
    conf = Confirming(rec, GOAL, repeat=True)
    o = conf.perform([45.0, 45.0])  # dx 2: outside, no repeat
    assert o.dx_cm == pytest.approx(2.0) and conf.strokes == 1
    with pytest.raises(Converged) as c:
        conf.perform([90.0, 90.0])  # dx 4: repeated twice, then converged
    assert c.value.strokes == 4 and len(rec.records) == 4
    assert np.allclose(c.value.angles_deg, [90.0, 90.0])
    assert conf.seconds == pytest.approx(4 * 1.5)


def test_a_failed_repeat_ends_the_confirmation_and_the_learner_sees_the_first_reading():
    rec = RecordingRobot(PlaneRobot(readings=[4.2, 4.7, 4.0]), budget=20)
    conf = Confirming(rec, GOAL, repeat=True)
    o = conf.perform([90.0, 90.0])
    assert o.dx_cm == pytest.approx(4.2)
    assert conf.strokes == 2  # the first repeat was outside: no second
    with pytest.raises(Converged):  # the same stroke again: 4.0, then two more (4 each)
        conf.perform([90.0, 90.0])
    assert conf.strokes == 5


def test_a_learner_with_its_own_repeats_is_only_judged():
    rec = RecordingRobot(PlaneRobot(), budget=20)
    conf = Confirming(rec, GOAL, repeat=False)
    conf.perform([90.0, 90.0])
    conf.perform([90.0, 90.0])
    with pytest.raises(Converged) as c:
        conf.perform([90.0, 90.0])
    assert c.value.strokes == 3


def test_repeats_count_against_the_budget():
    rec = RecordingRobot(PlaneRobot(), budget=2)
    conf = Confirming(rec, GOAL, repeat=True)
    with pytest.raises(BudgetExhausted):
        conf.perform([90.0, 90.0])
    assert len(rec.records) == 2


@pytest.mark.parametrize("name", ["oneplusone", "grid", "diagonal", "control"])
@pytest.mark.parametrize("start", [None, (0.7, 0.8)])
def test_peers_converge_on_the_plane_with_the_stroke_objective(name, start):
    rec = RecordingRobot(PlaneRobot(), budget=100)
    conf = Confirming(rec, GOAL, repeat=True)
    kw = ({"required_dx_cm": GOAL.dx_cm} if name == "diagonal" else
          {"objective": stroke_objective(GOAL.dx_cm, GOAL.heading_tol_deg)})
    with pytest.raises(Converged) as c:
        LEARNERS[name](conf, 100, np.random.default_rng(1), 5.0, start=start, **kw)
    assert abs(8.0 * np.mean(c.value.angles_deg / 180.0) - 4.0) <= 0.25
    if name == "diagonal":  # the corner, the low end (4 cm from nothing; from the user's
        # stroke, 6 cm, so t = -1 next, 4 cm), then the two repeats
        assert c.value.strokes == (4 if start is None else 5)


def test_from_nothing_the_local_search_starts_at_a_drawn_stroke():
    firsts = []
    for seed in (1, 2):
        rec = RecordingRobot(PlaneRobot(), budget=1)
        LEARNERS["oneplusone"](rec, 1, np.random.default_rng(seed), 5.0, start=None)
        firsts.append([rec.records[0].shoulder_deg, rec.records[0].elbow_deg])
    assert not np.allclose(firsts[0], firsts[1])
