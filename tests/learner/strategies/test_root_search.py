"""The root search of ``crawl --distance D`` and ``turn --turn A``: lines from the home
stroke, a regula falsi on the measured dx (the crawl's heading held within the
confirmation's bound) or heading change (the turn's dx free), and ``cannot_reach`` once
no line can make the request."""

import math

import numpy as np
import pytest

from onearm.learner.strategies.base import Generation
from onearm.learner.strategies.root_search import (
    DEAD,
    DX,
    FAR_ENDS,
    HEADING,
    HOME,
    TURN_FAR_ENDS,
    RootSearch,
    RootSearchStrategy,
    line_far,
    request_of,
    shoulder_share,
)
from onearm.robots.base import Outcome
from onearm.tasks.physical import LIMIT_CENTRE, TARGET_CENTRE, Crawl, Turn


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


# -- the turn: the same search on the heading change ---------------------------------------
def turning(u, way=-1.0, per_cm=0.6, reach=9.0):
    """A robot that turns ``way`` (-1: clockwise, the default build) by ``per_cm`` deg per
    cm of :func:`ramp`'s dx, the same on every line."""
    dx, _ = ramp(u, reach)
    return dx, way * per_cm * dx


@pytest.mark.parametrize("way", [-1.0, 1.0])  # the default build and its mirror
@pytest.mark.parametrize("want", [2.0, 4.0])
def test_a_turn_is_held_in_a_few_strokes_along_the_turns_first_line(way, want):
    search = RootSearch(way * want, 0.5, None, quantity=HEADING)
    made, u = search_on(lambda u: turning(u, way), search)
    assert u is not None and abs(turning(u, way)[1] - way * want) <= TARGET_CENTRE * 0.5
    assert len(made) <= 4
    for v, _, _ in made:  # every stroke on the line from home to the diagonal's corner
        d = (np.asarray(v) - HOME) / (np.asarray(TURN_FAR_ENDS[0]) - HOME)
        assert d[0] == pytest.approx(d[1])


def test_the_turns_dx_is_free_however_far_the_stroke_goes():
    # a turn of 4 deg on a robot turning 0.3 deg per cm: a 13 cm stroke, aimed
    search = RootSearch(-4.0, 0.5, None, quantity=HEADING)
    assert search.aimed(13.3, -4.0) and not search.aimed(1.0, -4.4)
    made, u = search_on(lambda u: turning(u, per_cm=0.3, reach=14.0), search)
    assert u is not None and turning(u, per_cm=0.3, reach=14.0)[0] > 10


def test_a_turn_the_robot_turns_the_other_way_ends_after_each_far_end_and_the_best_again():
    # the default build asked to turn counter-clockwise: every stroke turns it clockwise
    def robot(u):  # more shoulder turns more per cm
        return ramp(u, 9.0, turn=0.6)

    search = RootSearch(4.0, 0.5, None, quantity=HEADING)
    made, u = search_on(robot, search)
    assert u is None and len(made) <= len(TURN_FAR_ENDS) + 2
    fars = [tuple(np.round(v, 3)) for v, _, _ in made]
    ends = [tuple(np.clip(f, 0.002, 0.998)) for f in TURN_FAR_ENDS]
    assert set(ends) <= set(fars)
    # made once more: the far end that turned least the wrong way (the closest to +4)
    assert fars[-1] == max(ends, key=lambda f: robot(f)[1]) == (0.7, 0.998)


def test_the_task_gives_the_quantity_and_the_bound():
    assert request_of(Crawl(4.0, 0.5, 5.0)) == (DX, 4.0, 0.5, 5.0)
    assert request_of(Turn(-4.0, 0.5)) == (HEADING, -4.0, 0.5, None)
    assert DX.far_ends == FAR_ENDS and HEADING.far_ends == TURN_FAR_ENDS
    with pytest.raises(ValueError, match="target"):
        request_of(type("T", (), {"name": "target"})())


def test_the_turns_first_stroke_is_its_lines_guess_for_the_request():
    s = RootSearch(-4.0, 0.5, None, quantity=HEADING)
    assert s.s.lines == [list(f) for f in TURN_FAR_ENDS] and DEAD < s.s.t < 1
    assert s.sign == -1.0 and s.D == 4.0  # taken the request's way
    assert np.allclose(line_far(np.asarray(HOME), at_home=TURN_FAR_ENDS[0]), TURN_FAR_ENDS[0])


def test_the_strategy_roots_a_turn_task_on_its_heading(make_run):
    task = Turn(-4.0, 0.5)
    strategy = RootSearchStrategy(from_network=False)
    run = make_run(task, strategies=[strategy])
    strategy.start(run, True)
    assert strategy.search.quantity is HEADING and strategy.search.htol is None
    assert np.allclose(run.net.forward(run.x), strategy.search.stroke(), atol=1e-4)
    far = Outcome(np.zeros(2), dx_cm=12.0, dy_cm=0.0, dheading_deg=-4.1)
    gen = Generation(1, run.x, {}, outcome=far, converged=True)
    strategy.judge(run, gen)
    assert gen.converged is True  # its dx is free: confirmed
    restored = RootSearchStrategy(from_network=False)
    restored.restore(strategy.state())
    restored.start(run, False)  # resumed: the request and quantity the task's
    assert restored.search.quantity is HEADING and restored.search.D == 4.0
