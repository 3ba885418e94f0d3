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
    EDGE_AIM,
    EDGES,
    FAR_ENDS,
    HEADING,
    HOME,
    LINE_STROKES,
    SAME,
    TURN_FAR_ENDS,
    RootSearch,
    RootSearchStrategy,
    RootState,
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


# -- every run ends: a jump across the request, strokes that cannot be confirmed ------------
def along(u) -> float:
    """How far stroke ``u`` is along its line from home (every line of ``FAR_ENDS`` and
    ``TURN_FAR_ENDS`` ends at the box's top edge, so it is the larger servo's share)."""
    return float(np.max(np.asarray(u, dtype=float) - HOME) / 0.5)


def on_diagonal(t):
    """The stroke ``t`` along the box's diagonal from home (``along`` gives ``t`` back)."""
    return np.asarray(HOME) + t * 0.5


def cliff(u, at=0.7, below=2.0, above=6.0):
    """A robot that sticks, then slips: nothing up to ``DEAD``, then ``below`` cm up to
    ``at`` of the way along any line and ``above`` beyond, -0.5 deg per cm."""
    t = along(u)
    dx = 0.0 if t < DEAD else (below if t < at else above)
    return dx, -0.5 * dx


#: The most strokes a search can make with no confirmation (``search_on``): a line is
#: given up after ``LINE_STROKES``, and there are the lines, the edges and the longest far
#: end again unless every edge was searched (the crawl's; the turn has no edge).
NO_CONFIRM_BOUND = (len(FAR_ENDS) + max(len(EDGES), 1)) * LINE_STROKES
TURN_NO_CONFIRM_BOUND = (len(TURN_FAR_ENDS) + 1) * LINE_STROKES


def test_a_jump_across_the_request_on_every_line_ends_cannot_reach_saying_so():
    # 2 cm up to 0.7 of every line, 6 beyond: no stroke within 4 +- 0.5 (the search used
    # to halve the bracket around 0.7 until max_generations)
    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(cliff, search, n=NO_CONFIRM_BOUND)
    assert u is None and len(made) <= NO_CONFIRM_BOUND
    assert [k for k, _ in search.s.given_up] == ["jump"] * len(FAR_ENDS)
    why = search.why()
    assert why.startswith("its dx jumps across the requested 4 cm on the lines to (0.85, 1) "
                          "(from 2.00 to 6.00 cm, strokes ")
    assert "\n" not in why and "fell short" not in why  # every line jumped
    for v, _, _ in made[-3:]:  # each line gives up within SAME of the jump
        assert abs(along(v) - 0.7) < 2 * SAME


def test_one_stroke_each_side_of_a_jump_or_strokes_that_cross_twice_are_not_yet_one():
    search = RootSearch(4.0, 0.5, 5.0)
    search.s.points, search.s.t = [[0.795, 2.0, -1.0]], 0.8  # one short, one long
    assert search.measured([(6.0, -3.0)]) is not None and search.s.line == 0
    noisy = RootSearch(4.0, 0.5, 5.0)  # short, long, short, long: not one crossing
    noisy.s.points = [[0.79, 2.0, -1.0], [0.795, 6.0, -3.0], [0.80, 2.0, -1.0]]
    noisy.s.t = 0.803
    assert noisy.measured([(6.0, -3.0)]) is not None and not noisy.s.given_up


def test_a_jump_on_one_line_gives_way_to_the_next_that_holds_the_request():
    def robot(u):  # the first line jumps across 4 cm, the others rise smoothly
        on_first = abs(shoulder_share(u) - shoulder_share(FAR_ENDS[0])) < 1e-3
        return cliff(u) if on_first else ramp(u)

    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(robot, search)
    assert u is not None and search.s.line == 1 and abs(ramp(u)[0] - 4.0) <= 0.25
    assert len(search.s.given_up) == 1 and "jumps" in search.why()
    assert "the other lines fell short" in search.why()  # as it would read, had it ended


def test_a_falling_jump_gives_the_line_up_too():
    # long up to 0.795 of the line, pushed backwards from 0.8 (the tip jams)
    search = RootSearch(4.0, 0.5, 5.0)
    search.s.points = [[0.79, 6.0, -3.0], [0.795, 6.0, -3.0], [0.803, -1.0, -0.5]]
    search.s.t = 0.8
    assert search.measured([(-1.0, -0.5)]) is not None and search.s.line == 1
    assert search.s.given_up == [["jump", "(0.85, 1) (from -1.00 to 6.00 cm, strokes "
                                          "0.005 of the line apart)"]]


def test_a_turn_that_jumps_across_the_request_names_the_heading_change():
    search = RootSearch(-4.0, 0.5, None, quantity=HEADING)
    made, u = search_on(lambda u: (cliff(u)[0], -cliff(u)[0]), search,
                        n=TURN_NO_CONFIRM_BOUND)
    assert u is None and len(made) <= TURN_NO_CONFIRM_BOUND
    assert search.why().startswith("its heading change jumps across the requested -4 deg "
                                   "on the lines to (1, 1) (from -2.00 to -6.00 deg")


def test_a_steep_but_smooth_line_is_not_a_jump():
    # convex, 40 cm per unit of the line at 4 cm (2 to 3 times the tuning robots'): 0.4
    # cm within SAME, less than the tolerance
    def steep(u):
        dx = 100.0 * max(0.0, along(u) - DEAD) ** 2
        return dx, -0.2 * dx

    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(steep, search)
    assert u is not None and not search.s.given_up and abs(steep(u)[0] - 4.0) <= 0.25


def test_strokes_that_never_come_to_rest_end_the_search_after_each_lines_strokes():
    # every stroke unmeasurable (the robot never came to rest): the same stroke again, at
    # most LINE_STROKES times a line (it used to be made again until max_generations)
    search = RootSearch(4.0, 0.5, 5.0)
    made = []
    for _ in range(NO_CONFIRM_BOUND + 1):
        made.append(search.stroke())
        if search.measured([(math.nan, math.nan)]) is None:
            break
    assert len(made) == len(FAR_ENDS) * LINE_STROKES  # no far end measured: none again
    assert search.why().startswith(f"{LINE_STROKES} strokes held none the confirmation "
                                   "passed on the lines to (0.85, 1) (12 unmeasurable)")


def test_the_new_state_is_written_only_when_it_is_needed_and_read_back():
    s = RootSearch(4.0, 0.5, 5.0)
    plain = s.s.to_json()
    assert set(plain) == {"lines", "line", "points", "far_dx", "far_twice", "t"}
    assert RootState.from_json(plain) == s.s  # records made before the fields
    s.measured([(math.nan, math.nan)])
    search_on(cliff, s, n=NO_CONFIRM_BOUND)
    d = s.s.to_json()
    assert d["given_up"][0][0] == "jump"
    assert RootState.from_json(d) == s.s


# -- the box's edge, after the lines ---------------------------------------------------------
def near_limit(u, turn=0.9):
    """A robot whose farthest strokes lie on the elbow's upper edge, as the simulated
    robots' do: dx rises with both servos (11 cm at the first line's far end (0.85, 1), 8
    at the second's (0.7, 1), 6.4 at the third's), the heading with dx and more with the
    shoulder: a request of 9.5 cm turns -4.8 deg on the first line and on the diagonal
    -5.6, too much for the confirmation, and -4.3 on the edge (shoulder 0.775)."""
    dx = 11.0 * max(0.0, u[1] - 0.45) / 0.55 * (u[0] - 0.3) / 0.55
    return dx, -0.5 * turn * dx * (u[0] / 0.775) ** 2


def test_a_request_every_line_misses_is_held_on_the_box_edge():
    search = RootSearch(9.5, 0.5, 5.0)
    made, u = search_on(near_limit, search)
    dx, dh = near_limit(u)
    assert u is not None and search._on_edge() and search.s.lines[-1] == [
        *EDGES[0][0], *EDGES[0][1]]
    assert abs(dx - 9.5) <= TARGET_CENTRE * 0.5 and abs(dh) <= LIMIT_CENTRE * 5.0
    assert u[1] == pytest.approx(0.998) and 0.7 < u[0] < 0.85  # between two far ends
    assert len(made) <= 12
    assert RootState.from_json(search.s.to_json()) == search.s  # its line in the records


def test_an_edge_that_turns_too_much_at_the_request_is_held_a_little_short():
    # 0.96 of the turn above: -4.6 deg at 9.5 cm on the edge, -4.4 at 9.35
    robot = lambda u: near_limit(u, turn=0.9 * 4.6 / 4.28)  # noqa: E731
    search = RootSearch(9.5, 0.5, 5.0)
    made, u = search_on(robot, search)
    dx, dh = robot(u)
    assert u is not None and search._on_edge()
    assert 9.5 - TARGET_CENTRE * 0.5 <= dx < 9.5 and abs(dh) <= LIMIT_CENTRE * 5.0
    assert search._aim() == pytest.approx(9.5 - EDGE_AIM * TARGET_CENTRE * 0.5)
    assert any(abs(p[1] - 9.5) <= 0.5 and abs(p[2]) > 4.5 for p in search.s.points)


def test_an_edge_too_short_for_the_request_is_not_searched_nor_kept():
    # what the far ends on the edge make (8 cm) is less than half of 30: no stroke there,
    # and the state's lines are the lines from home (a run's records as before the edge)
    search = RootSearch(30.0, 0.5, 5.0)
    made, u = search_on(ramp, search)
    assert u is None and search.s.lines == [list(f) for f in FAR_ENDS]
    assert len(made) == len(FAR_ENDS) + 1  # each far end, the longest again


def shoulder_limit(u):
    """A robot whose farthest strokes lie on the shoulder's upper edge below the third
    line's far end, as tuning robot 700017's do: 4.3 cm at the shoulder's limit and the
    elbow's 0.6, 2.8 cm at the third line's far end (1, 0.7), next to nothing on the
    elbow's upper edge; -0.5 deg per cm."""
    dx = 4.3 * min(1.0, max(0.0, (u[0] - 0.5) / 0.5)) ** 2 * math.exp(-((u[1] - 0.6) / 0.15) ** 2)
    return dx, -0.5 * dx


def test_a_request_on_the_shoulders_edge_is_held_there_after_the_elbows():
    search = RootSearch(4.0, 0.5, 5.0)
    made, u = search_on(shoulder_limit, search)
    dx, dh = shoulder_limit(u)
    assert u is not None and search.s.lines[-1] == [*EDGES[1][0], *EDGES[1][1]]
    assert abs(dx - 4.0) <= TARGET_CENTRE * 0.5 and abs(dh) <= LIMIT_CENTRE * 5.0
    assert u[0] == pytest.approx(0.998) and 0.5 < u[1] < 0.7  # below the third far end
    assert search.s.lines[-2] == [*EDGES[0][0], *EDGES[0][1]]  # the elbow's, searched first
    assert RootState.from_json(search.s.to_json()) == search.s


def test_with_every_edge_searched_the_far_end_is_not_made_again():
    # 5.4 cm: beyond the shoulder's edge (4.3 at most), but not beyond half of what the
    # lines' far ends make (2.8): both edges are searched, and then the search ends, the
    # longest far end not made once more (the bound of a run)
    search = RootSearch(5.4, 0.5, 5.0)
    made, u = search_on(shoulder_limit, search)
    assert u is None and not search.s.far_twice
    assert search.s.lines[len(FAR_ENDS):] == [[*a, *b] for a, b in EDGES]
    assert len(made) <= NO_CONFIRM_BOUND


def test_the_turn_has_no_edge():
    assert HEADING.edges == () and DX.edges == EDGES


# -- the same in the loop, with the confirmation's repeats ----------------------------------
class LineRobot:
    """A robot on a line's terms for the loop (servo angles / 180 deg are the strokes of
    :func:`ramp`): ``respond(t, again)`` gives (dx cm, heading deg) at ``t`` along the line,
    ``again`` when the stroke is the one just made (a confirmation's repeat)."""

    n_servos = 2
    limits_deg = np.array([[0.0, 180.0], [0.0, 180.0]])

    def __init__(self, respond):
        self.respond, self.last, self.strokes = respond, None, 0

    def perform(self, angles_deg):
        a = np.asarray(angles_deg, dtype=float)
        again = self.last is not None and np.allclose(a, self.last)
        self.last, self.strokes = a, self.strokes + 1
        dx, dh = self.respond(along(a / 180.0), again)
        return Outcome(a, dx_cm=dx, dy_cm=0.0, dheading_deg=dh, true_dx_cm=dx,
                       true_dy_cm=0.0, true_dheading_deg=dh)

    def get_state(self):
        return {"strokes": self.strokes}

    def set_state(self, state):
        pass

    def close(self):
        pass


#: The most strokes a run of the search makes with --confirm 2: LINE_STROKES on a line,
#: and the last generation's stroke and its two repeats (at most four, an unmeasurable
#: repeat made again), over the lines, the edges and the longest far end again unless
#: every edge was searched: 96.
BOUND = (len(FAR_ENDS) + max(len(EDGES), 1)) * (LINE_STROKES + 2 * 2)


def loop_run(tmp_path, respond, generations=400):
    from onearm.angles import AngleMap
    from onearm.config import RunConfig
    from onearm.learner.loop import train

    cfg = RunConfig(task="crawl", required_dx_cm=4.0, max_generations=generations)
    robot = LineRobot(respond)
    res = train(cfg, tmp_path / "r", parts=(AngleMap((0.0, 0.0), (180.0, 180.0)), robot,
                                            Crawl(4.0, 0.5, 5.0)))
    assert res.trials == robot.strokes
    return res


def test_a_run_on_a_jump_ends_cannot_reach_within_the_bound_its_result_saying_why(tmp_path):
    res = loop_run(tmp_path, lambda t, again: cliff(on_diagonal(t)))
    assert res.status == "cannot_reach" and res.trials <= BOUND
    assert res.why.startswith("its dx jumps across the requested 4 cm on the lines to")
    import json

    assert json.loads((tmp_path / "r" / "result.json").read_text())["why"] == res.why
    from onearm.reports.run_report import report  # and the report says it too

    assert f"cannot reach after {res.generations} generations: {res.why}\n" in report(
        tmp_path / "r", plots=False)


def test_repeats_that_fail_the_stroke_over_and_over_end_within_the_bound(tmp_path):
    # the stroke slips by 1 cm when made again at once: every confirmation fails
    def respond(t, again):
        dx = ramp(on_diagonal(t))[0] + (1.0 if again else 0.0)
        return dx, -0.5 * dx

    res = loop_run(tmp_path, respond)
    assert res.status == "cannot_reach" and res.trials <= BOUND


def noisy(sigma, seed):
    """:func:`ramp` on the diagonal, its dx read with an error of ``sigma`` cm (normal,
    seeded ``seed``; the simulated robots' IMU: about 0.1 cm)."""
    rng = np.random.default_rng(seed)

    def respond(t, again):
        dx = ramp(on_diagonal(t))[0] + rng.normal(0.0, sigma)
        return dx, -0.5 * dx

    return respond


@pytest.mark.parametrize("seed", [3, 15, 19])
def test_readings_too_noisy_to_confirm_end_within_the_bound(tmp_path, seed):
    # dx read within 1 cm (twice the tolerance): a stroke confirmed by luck or not at all
    # (on these seeds the search without LINE_STROKES made 108, 122 and 159 strokes)
    res = loop_run(tmp_path, noisy(1.0, seed))
    assert res.status in ("converged", "cannot_reach") and res.trials <= BOUND


def test_a_line_read_four_times_as_noisily_as_the_sims_is_not_taken_for_a_jump(tmp_path):
    import json

    for seed in range(40):
        res = loop_run(tmp_path / str(seed), noisy(0.4, seed))
        assert res.status == "converged", seed
        last = json.loads((tmp_path / str(seed) / "r" / "networks.jsonl")
                          .read_text().splitlines()[-1])
        assert "jump" not in [k for k, _ in last["after"]["root"].get("given_up", [])]


class BoxRobot(LineRobot):
    """A robot on the box's terms: ``respond(u)`` of the stroke u = angles / 180 deg."""

    def perform(self, angles_deg):
        a = np.asarray(angles_deg, dtype=float)
        self.strokes += 1
        dx, dh = self.respond(a / 180.0)
        return Outcome(a, dx_cm=dx, dy_cm=0.0, dheading_deg=dh, true_dx_cm=dx,
                       true_dy_cm=0.0, true_dheading_deg=dh)


@pytest.mark.parametrize("stop_at", [None, 8])
def test_the_loop_holds_a_request_near_the_limit_on_the_edge_and_resumes_there(
        tmp_path, stop_at):
    # 9.5 cm on near_limit: every line misses it; the run ends converged on the elbow's
    # upper edge, and a run stopped on the edge and resumed ends the same
    from onearm.angles import AngleMap
    from onearm.config import RunConfig
    from onearm.learner.loop import train

    def run(generations, resume=False):
        cfg = RunConfig(task="crawl", required_dx_cm=9.5, max_generations=generations)
        return train(None if resume else cfg, tmp_path / "r", resume=resume,
                     extend={"max_generations": 200} if resume else None,
                     parts=(AngleMap((0.0, 0.0), (180.0, 180.0)), BoxRobot(near_limit),
                            Crawl(9.5, 0.5, 5.0)))

    if stop_at:  # stopped once the lines were given up: the next stroke the edge's
        import json

        first = run(stop_at)
        last = json.loads((tmp_path / "r" / "networks.jsonl").read_text().splitlines()[-1])
        assert first.status != "converged" and last["after"]["root"]["lines"][-1] == [
            *EDGES[0][0], *EDGES[0][1]]
    res = run(200, resume=bool(stop_at))
    assert res.status == "converged" and res.trials <= BOUND
    u = np.asarray(res.angles_deg) / 180.0
    dx, dh = near_limit(u)
    assert u[1] > 0.99 and abs(dx - 9.5) <= 0.25 and abs(dh) <= 4.5
    assert res.trials == 11  # 8 strokes on the lines, one on the edge, its 2 repeats


def test_an_edge_is_searched_beside_its_longest_stroke_until_the_gaps_are_narrow():
    search = RootSearch(9.5, 0.5, 5.0)
    search.s.lines.append([*EDGES[0][0], *EDGES[0][1]])
    search.s.far_dx.append(None)
    search.s.line = len(search.s.lines) - 1
    t = search._edge_t
    assert t([(0.0, -3.0), (0.5, -1.0), (1.0, -2.0)], []) == 0.75  # a peak: towards the corner
    assert t([(0.0, -3.0), (0.5, -1.0), (0.75, -2.0), (1.0, -2.5)], []) == 0.25
    assert t([(0.5, -1.0), (0.75, -0.7), (0.875, -0.6), (1.0, -0.5)], []) is None
    assert t([(0.0, -4.0)], []) == 0.5 and t([(0.0, -5.0)], []) is None  # 4.5 < 9.5 / 2
    search.s.far_dx[1] = 5.0  # but a line's far end made 5 cm, half of the request
    assert t([(0.0, -5.0)], []) == 0.5
    assert t([], [(0.5, 1.0), (1.0, 2.0)]) == 0.25  # all long: towards the origin
    assert t([], [(0.0, 1.0), (1.0, 2.0)]) is None  # long at the origin: none shorter


def test_a_far_end_through_a_given_stroke_is_an_anchor_of_the_edge_it_lies_on():
    # --init-network's line leaves the box MARGIN inside its top edge: its far end is a
    # stroke of the elbow's upper edge, and counts as one made there
    search = RootSearch(9.5, 0.5, 5.0, start=np.array([0.8, 0.9]))
    far = search.s.lines[0]
    assert far[1] == pytest.approx(0.998)
    search.s.far_dx = [9.0, None, None, None, None]
    search.s.lines.append([*EDGES[0][0], *EDGES[0][1]])
    search.s.far_dx.append(None)
    search.s.line = len(search.s.lines) - 1
    (t, g, _), = search._anchors()
    assert np.allclose(search.stroke(t), far) and g == pytest.approx(-0.5)


def test_an_edge_not_searched_leaves_the_state_as_it_was():
    # every line turns too much at 9.5 cm and no far end lies on the edge measured: the
    # edge is not searched, and the last line's strokes stay in the state (its record)
    search = RootSearch(9.5, 0.5, 5.0)
    u = search.stroke()
    while u is not None:
        u = search.measured([ramp(u, 10.0, turn=1.5)])
    assert search.s.points and search.s.lines == [list(f) for f in FAR_ENDS]
