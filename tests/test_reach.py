"""onearm reach: reaching a point with the learned strokes, closed loop on the IMU."""

import json

import numpy as np
import pytest

from onearm.cli.main import main
from onearm.errors import BadInput
from onearm.reach import LearnedStroke, Pose, choose, plan, reach
from onearm.robots.base import Outcome

CRAWL = LearnedStroke([100.0, 165.0], 4.0, 0.0, 0.0)
TURN = LearnedStroke([118.0, 133.0], 3.4, -0.2, -3.6)


class StrokeRobot:
    """Moves exactly as each learned stroke was measured, plus seeded noise."""

    n_servos = 2
    limits_deg = np.array([[0.0, 180.0], [0.0, 180.0]])

    def __init__(self, noise=0.0, seed=0):
        self.rng, self.noise = np.random.default_rng(seed), noise

    def perform(self, angles):
        st = CRAWL if list(angles) == CRAWL.angles_deg else TURN
        n = self.rng.normal(0, self.noise, 3)
        return Outcome(angles_deg=np.asarray(angles), dx_cm=st.dx_cm + n[0],
                       dy_cm=st.dy_cm + n[1], dheading_deg=st.dheading_deg + n[2],
                       true_dx_cm=st.dx_cm, true_dy_cm=st.dy_cm,
                       true_dheading_deg=st.dheading_deg)


def test_pose_moves_in_its_own_frame():
    p = Pose(0, 0, 90).moved(2.0, 1.0, 10.0)
    assert (p.x, p.y, p.heading) == pytest.approx((-1.0, 2.0, 100.0))
    assert Pose().bearing((0, -5)) == pytest.approx(-90)


def test_straight_ahead_is_only_crawling():
    seq, d = plan(Pose(), (40.0, 0.0), 3.0, CRAWL, TURN, 50)
    assert seq == ["crawl"] * 10 and d < 3


def test_goal_to_the_right_turns_then_crawls_and_is_reached(tmp_path):
    r = reach(StrokeRobot(noise=0.05), (40.0, -25.0), 3.0, CRAWL, TURN, tmp_path / "r", 200, {})
    assert r["status"] == "reached" and r["true_distance_cm"] < 3.5
    rows = (tmp_path / "r" / "strokes.csv").read_text().splitlines()
    assert len(rows) == r["strokes"] + 1 and "turn" in rows[1] + rows[2] + rows[3]
    assert json.loads((tmp_path / "r" / "result.json").read_text())["status"] == "reached"


def test_goal_to_the_left_of_a_right_turning_robot_goes_round(tmp_path):
    r = reach(StrokeRobot(), (10.0, 20.0), 3.0, CRAWL, TURN, tmp_path / "r", 300, {})
    assert r["status"] == "reached" and r["strokes"] > 60  # a loop of the turning circle


def _plan_one_at_a_time(pose, goal, tolerance_cm, crawl, turn, max_strokes):
    """What :func:`plan` decides, every crawl^m turn^k crawl^n tried in turn (m, then k)."""
    from onearm.reach import _chains
    from onearm.robots.pose import compose, rotate

    goal = np.asarray(goal, dtype=float)
    crawls, turns = _chains(crawl, turn, max_strokes)
    k_max = len(turns) - 1
    start = np.array([pose.x, pose.y, np.radians(pose.heading)])
    best, best_len = ([], pose.distance(goal)), None
    for m in range(0, min(max_strokes, 20) + 1 if k_max else 1):
        for k in range(0, k_max + 1):
            b = compose(compose(start, crawls[m]), turns[k])
            d = np.hypot(*(b[:2] + rotate(b[2], crawls[:, :2]) - goal).T)
            total = m + k + np.arange(max_strokes + 1)
            ok = (d <= 0.8 * tolerance_cm) & (total <= max_strokes) & (total > 0)
            if ok.any():
                n = int(np.argmax(ok))
                if best_len is None or m + k + n < best_len:
                    best_len, best = m + k + n, (["crawl"] * m + ["turn"] * k + ["crawl"] * n,
                                                 float(d[n]))
            elif best_len is None:
                i = int(np.argmin(np.where(total <= max_strokes, d, np.inf)))
                if d[i] < best[1] - 0.05:
                    best = (["crawl"] * m + ["turn"] * k + ["crawl"] * i, float(d[i]))
    return best


def test_the_plan_is_the_one_of_trying_every_sequence_in_turn():
    rng = np.random.default_rng(7)
    for _ in range(40):
        crawl = LearnedStroke([1.0, 2.0], *rng.uniform([-1, -1, -5], [6, 1, 5]))
        turn = [None, LearnedStroke([2.0, 1.0], *rng.uniform([-1, -1, -30], [2, 1, 30]))][
            int(rng.random() < 0.8)]
        pose = Pose(*rng.uniform([-20, -30, -180], [40, 30, 180]))
        goal = tuple(rng.uniform([-50, -50], [80, 50]))
        tol, n = float(rng.choice([0.5, 2.0, 5.0])), int(rng.choice([0, 1, 3, 10, 40]))
        want = _plan_one_at_a_time(pose, goal, tol, crawl, turn, n)
        assert plan(pose, goal, tol, crawl, turn, n) == want  # to the bit


def test_without_a_turn_stroke_it_says_why(tmp_path):
    kind, why = choose(Pose(), (0.0, 30.0), 3.0, CRAWL, None, 100)
    assert kind == "stop" and "--turn DIR" in why
    with pytest.raises(BadInput, match="--turn DIR"):  # refused before any stroke
        reach(StrokeRobot(), (0.0, 30.0), 3.0, CRAWL, None, tmp_path / "r", 100, {})
    assert not (tmp_path / "r").exists()


def test_too_few_strokes_is_unreachable_with_the_reason(tmp_path):
    r = reach(StrokeRobot(), (200.0, 0.0), 3.0, CRAWL, TURN, tmp_path / "r", 10, {})
    assert r["status"] == "unreachable" and "--max-strokes" in r["why"]


def test_records_are_never_overwritten(tmp_path):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "keep").write_text("x")
    with pytest.raises(BadInput, match="not empty"):
        reach(StrokeRobot(), (10.0, 0.0), 3.0, CRAWL, TURN, tmp_path / "r", 10, {})


sim = pytest.mark.needs("mujoco", "sim")


@sim
@pytest.mark.slow  # ~160 strokes: two runs and the reach
def test_cli_reach_with_learned_sim_strokes(tmp_path, capsys):
    # the default build (the arm's plane turned 15 deg to the right) turns clockwise by up
    # to ~6 deg a stroke; no robot config: a goal off its heading, as a new user would
    assert main(["train", "--task", "crawl", "--quiet", "--out", str(tmp_path / "c")]) == 0
    assert main(["train", "--task", "turn", "--quiet", "--out", str(tmp_path / "t")]) == 0
    code = main(["reach", "--goal", "30", "-15", "--crawl", str(tmp_path / "c"), "--turn",
                 str(tmp_path / "t"), "--out", str(tmp_path / "g")])
    out = capsys.readouterr().out
    assert code == 0 and "reached" in out
    r = json.loads((tmp_path / "g" / "result.json").read_text())
    assert r["true_distance_cm"] < 8  # the IMU's dead reckoning drifts over ~100 strokes


@sim
def test_cli_reach_refuses_a_run_of_the_wrong_task(tmp_path, capsys):
    assert main(["train", "--quiet", "--out", str(tmp_path / "k")]) == 0  # target task
    code = main(["reach", "--goal", "30", "0", "--crawl", str(tmp_path / "k"),
                 "--out", str(tmp_path / "g")])
    err = capsys.readouterr().err
    assert code == 2 and "--task crawl" in err and err.count("\n") == 1


class FamilyRobot:
    """Forward by (elbow - 100) / 10 cm: the family angles_of(d) = [100, 100 + 10 d]."""

    n_servos = 2
    limits_deg = np.array([[0.0, 180.0], [0.0, 180.0]])

    def perform(self, angles):
        dx = (angles[1] - 100.0) / 10.0
        return Outcome(angles_deg=np.asarray(angles), dx_cm=dx, dy_cm=0.0, dheading_deg=0.0,
                       true_dx_cm=dx, true_dy_cm=0.0, true_dheading_deg=0.0)


def test_a_family_of_strokes_ends_on_the_goal(tmp_path):
    def angles_of(d):
        return [100.0, 100.0 + 10.0 * d]

    family = LearnedStroke(angles_of(4.0), 4.0, 0.0, 0.0, motion_range=[1.0, 4.0],
                           angles_of=angles_of)
    r = reach(FamilyRobot(), (10.0, 0.0), 0.5, family, None, tmp_path / "f", 20, {})
    assert r["status"] == "reached" and r["strokes"] == 3
    assert r["true_distance_cm"] < 1e-6  # three strokes of 10/3 cm, not 4 + 4 + 2
    rows = (tmp_path / "f" / "strokes.csv").read_text().splitlines()
    assert rows[0].endswith("requested_cm") and float(rows[1].split(",")[-1]) == 10 / 3
    # one stroke of the family's longest length only gets within a stroke
    one = LearnedStroke(angles_of(4.0), 4.0, 0.0, 0.0)
    r1 = reach(FamilyRobot(), (10.0, 0.0), 0.5, one, None, tmp_path / "one", 20, {})
    assert r1["status"] == "unreachable"
