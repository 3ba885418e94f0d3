"""The root search of ``crawl --distance D``: lines from the home stroke, a regula falsi
on the measured dx, the heading held within the confirmation's bound, and
``cannot_reach`` once no line can make the request."""

import math

import numpy as np
import pytest

from onearm.learner.strategies.base import Generation
from onearm.learner.strategies.root_search import (
    DEAD,
    FAR_ENDS,
    HOME,
    RootSearch,
    RootSearchStrategy,
    line_far,
    shoulder_share,
)
from onearm.robots.base import Outcome
from onearm.tasks.physical import LIMIT_CENTRE, TARGET_CENTRE, Crawl


def ramp(u, reach=8.0, turn=0.5):
    """A robot on a line's terms: dx rises from 0 at DEAD of the way from home to the
    box's top edge, to ``reach`` cm there; heading -``turn`` deg per cm, scaled by the
    stroke's shoulder share (more shoulder turns more)."""
    d = np.asarray(u, dtype=float) - HOME
    t = float(np.max(d) / 0.5)
    dx = reach * max(0.0, t - DEAD) / (1 - DEAD)
    return dx, -turn * dx * shoulder_share(u) / 0.41


def search_on(robot, search, n=30):
    """Make the search's strokes on ``robot`` until it holds an aimed stroke or gives up:
    the strokes made, and the last one (None: cannot reach)."""
    u, made = search.stroke(), []
    for _ in range(n):
        dx, dh = robot(u)
        made.append((u, dx, dh))
        if search.aimed(dx, dh):
            return made, u
        u = search.measured([(dx, dh)])
        if u is None:
            return made, None
    raise AssertionError("the search neither held a stroke nor gave up")


@pytest.mark.parametrize("reach", [5.0, 8.0, 12.0])
@pytest.mark.parametrize("want", [2.0, 4.0])
def test_it_holds_the_request_in_a_few_strokes_along_its_first_line(reach, want):
    search = RootSearch(want, 0.5, 5.0)
    made, u = search_on(lambda u: ramp(u, reach), search)
    assert u is not None and abs(ramp(u, reach)[0] - want) <= TARGET_CENTRE * 0.5
    assert len(made) <= 4
    for v, _, _ in made:  # every stroke on the line from home to the first far end
        d = (np.asarray(v) - HOME) / (np.asarray(FAR_ENDS[0]) - HOME)
        assert d[0] == pytest.approx(d[1])


def test_the_first_stroke_from_nothing_is_the_first_lines_guess():
    s = RootSearch(4.0, 0.5, 5.0)
    assert s.s.line == 0 and DEAD < s.s.t < 1
    far = RootSearch(30.0, 0.5, 5.0)
    assert far.s.t == 1.0 and np.allclose(far.stroke(), FAR_ENDS[0], atol=0.003)


def test_a_given_first_stroke_is_the_first_stroke_and_its_line_runs_through_it():
    start = np.array([0.7, 0.8])
    s = RootSearch(4.0, 0.5, 5.0, start=start)
    assert np.allclose(s.stroke(), start)
    assert np.allclose(s.s.lines[0], line_far(start)) and s.s.lines[1:] == [
        list(f) for f in FAR_ENDS]
    assert max(line_far(start)) == pytest.approx(0.998)  # it leaves the box at its top


def test_a_request_beyond_every_line_ends_after_each_far_end_and_the_longest_again():
    search = RootSearch(30.0, 0.5, 5.0)
    # the far ends reach 8 cm, but the third 9
    made, u = search_on(lambda u: ramp(u, 9.0 if u[0] > 0.99 and u[1] < 0.8 else 8.0), search)
    assert u is None and len(made) == len(FAR_ENDS) + 1
    fars = [tuple(np.round(v, 3)) for v, _, _ in made]
    assert fars[:-1] == [tuple(np.clip(f, 0.002, 0.998)) for f in FAR_ENDS]
    assert fars[-1] == fars[2]  # the longest once more


def test_a_line_short_of_the_request_gives_way_to_the_next():
    def robot(u):  # the first line's far end makes 3 cm, every other line 8
        on_first = abs(shoulder_share(u) - shoulder_share(FAR_ENDS[0])) < 1e-3
        return ramp(u, 3.0 if on_first else 8.0)

    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(robot, search)
    assert u is not None and search.s.line == 1 and len(made) <= 5


def test_a_line_that_turns_too_much_gives_way_to_one_with_less_shoulder():
    # 4 cm on the first line turns about 4 * 1.2 = 4.8 deg: beyond the confirmation's
    # bound on a heading (LIMIT_CENTRE of the 5 deg tolerance)
    search = RootSearch(4.0, 0.5, 5.0)
    assert abs(ramp(search.stroke(), 8.0, turn=1.2)[1]) < 5.0
    made, u = search_on(lambda u: ramp(u, 8.0, turn=1.2), search)
    assert u is not None
    assert shoulder_share(search.s.lines[search.s.line]) < shoulder_share(FAR_ENDS[0])
    assert abs(ramp(u, 8.0, turn=1.2)[1]) <= LIMIT_CENTRE * 5.0


def test_a_heading_inside_the_bound_is_kept_though_beyond_half_the_tolerance():
    # 4 cm on the first line turns about 3.2 deg: more than half the 5 deg, within 4.5
    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(lambda u: ramp(u, 8.0, turn=0.8), search)
    assert u is not None and search.s.line == 0
    assert 2.5 < abs(ramp(u, 8.0, turn=0.8)[1]) <= LIMIT_CENTRE * 5.0


def test_when_every_line_turns_too_much_it_gives_up():
    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(lambda u: (ramp(u)[0], -4.8), search)
    assert u is None and len(made) <= 8


def test_an_unmeasurable_stroke_is_made_again():
    search = RootSearch(4.0, 0.5, 5.0)
    first = search.stroke()
    assert np.allclose(search.measured([(math.nan, math.nan)]), first)
    assert search.s.points == []


def test_strokes_at_the_dead_zones_edge_that_go_too_far_search_below_it():
    # no dead zone: dx = 10 t - 2 cm along the line, 1 cm at t = 0.3, below DEAD
    search = RootSearch(1.0, 0.2, 5.0)
    made, u = search_on(lambda u: (10 * np.max(np.asarray(u) - HOME) / 0.5 - 2.0, -0.5),
                        search)
    assert u is not None and np.max(np.asarray(u) - HOME) / 0.5 < DEAD


# -- the strategy in the loop's terms ------------------------------------------------------
def test_the_strategy_fits_the_network_to_each_proposed_stroke(make_run, BowlRobot):
    task = Crawl(4.0, 0.5, 5.0)
    strategy = RootSearchStrategy(from_network=False)
    run = make_run(task, strategies=[strategy])
    strategy.start(run, True)
    assert np.allclose(run.net.forward(run.x), strategy.search.stroke(), atol=1e-4)
    strategy.before(run, 1)
    y = run.net.forward(run.x)
    gen = Generation(1, run.x, run.net.to_dict(), y=y, outcome=run.stroke(y, "main"))
    gen.loss = task.loss(gen.outcome)
    assert strategy.update(run, gen)  # it makes the update: no gradient step
    assert np.allclose(run.net.forward(run.x), strategy.search.stroke(), atol=1e-4)
    assert len(strategy.search.s.points) == 1


def test_a_network_given_makes_the_first_stroke(make_run):
    task = Crawl(4.0, 0.5, 5.0)
    strategy = RootSearchStrategy(from_network=True)
    run = make_run(task, strategies=[strategy])
    before = run.net.get_params().copy()
    strategy.start(run, True)
    assert np.array_equal(run.net.get_params(), before)
    assert np.allclose(strategy.search.stroke(), run.net.forward(run.x), atol=1e-6)


def test_a_stroke_within_tolerance_but_not_aimed_is_searched_on_not_confirmed(make_run):
    task = Crawl(4.0, 0.5, 5.0)
    strategy = RootSearchStrategy(from_network=False)
    run = make_run(task, strategies=[strategy])
    strategy.start(run, True)
    near = Outcome(np.zeros(2), dx_cm=4.4, dy_cm=0.0, dheading_deg=-1.0)
    aimed = Outcome(np.zeros(2), dx_cm=4.1, dy_cm=0.0, dheading_deg=-1.0)
    turning = Outcome(np.zeros(2), dx_cm=4.0, dy_cm=0.0, dheading_deg=-4.7)
    for o, keep in ((near, False), (aimed, True), (turning, False)):
        gen = Generation(1, run.x, {}, outcome=o, converged=True)
        strategy.judge(run, gen)
        assert gen.converged is keep


def test_without_confirmation_the_tolerance_alone_ends_the_search(make_run):
    # --confirm 0: no repeat will judge the stroke, so one within tolerance ends the run
    task = Crawl(4.0, 0.5, 5.0)
    strategy = RootSearchStrategy(from_network=False, confirming=False)
    run = make_run(task, strategies=[strategy])
    strategy.start(run, True)
    near = Outcome(np.zeros(2), dx_cm=4.4, dy_cm=0.0, dheading_deg=-4.7)
    gen = Generation(1, run.x, {}, outcome=near, converged=True)
    strategy.judge(run, gen)
    assert gen.converged is True
