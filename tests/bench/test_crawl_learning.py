"""bench/crawl_learning.py's rule rows (issue 17 item 5): the corner and edge rules are
learners with as many candidate settings as every tuned peer, appended so the random
streams of the earlier rows do not shift, and each runs from its rule's first stroke with
its fixed settings (on an analytic robot, no simulator)."""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import crawl_learning as cl  # noqa: E402  (bench/, not a package)
from fake_robots import FormulaRobot  # noqa: E402  (tests/)

#: The rows and their streams' order before the rule rows were added (their results stay
#: comparable only if these indices hold).
EARLIER = [
    "onearm, defaults", "onearm, tuned", "paper: H20 plain gd, no exploration (tuned lr)",
    "Bayesian optimization, Gaussian process (tuned)",
    "Bayesian optimization, optuna TPE (tuned)", "CMA-ES (tuned)", "(1+1)-ES (tuned)",
    "random search", "Q-learning, CS188 settings (9x13, eps 0.5, gamma 0.8, alpha 0.8)",
    "Q-learning (tuned)", "no-network control: 16 LHS + re-test + (1+1)-ES (tuned)",
    "onearm from the user's start, no exploration (tuned)"]


class SlopeRobot(FormulaRobot):
    """dx = 8 cm x (mean of the two angles' fractions of 0..180 deg), heading -3 deg x the
    shoulder's fraction; 1.2 s a stroke. Records every command it is given."""

    duration_s = 1.2

    def __init__(self):
        self.commands = []

    def motion(self, a):
        self.commands.append(a)
        return 8.0 * float(np.mean(a / 180.0)), -3.0 * float(a[0] / 180.0)


def test_the_rule_rows_have_as_many_candidates_as_every_tuned_peer():
    assert set(cl.RULES) <= set(cl.LEARNERS)
    peers = {len(c) for lb, (kind, _, c) in cl.LEARNERS.items()
             if c and kind != "onearm" and lb not in cl.RULES}
    assert peers == {4}
    for label, (kind, fixed, cands) in cl.RULES.items():
        assert kind == "oneplusone" and len(cands) == 4, label
        assert all(not set(c) & set(fixed) for c in cands), label  # candidates vary the rest


def test_the_earlier_rows_keep_their_streams():
    assert cl.STREAMS[:len(EARLIER)] == EARLIER
    assert cl.STREAMS[len(EARLIER):] == list(cl.RULES)
    assert sorted(cl.LEARNERS) == sorted(cl.STREAMS)


@pytest.mark.parametrize("label,cand,start", [
    ("corner rule: (180, 180) first, then (1+1)-ES (tuned)", {"sigma": 0.2}, (1.0, 1.0)),
    ("edge rule: elbow at 180 first, shoulder tuned, then (1+1)-ES", {"start": [0.75, 1.0]},
     (0.75, 1.0)),
    ("(1+1)-ES (tuned)", {"sigma": 0.1}, (0.7, 0.8)),  # an earlier row: still the user's start
])
def test_a_rule_row_runs_from_its_first_stroke_with_its_fixed_settings(monkeypatch, label,
                                                                        cand, start):
    robot = SlopeRobot()
    monkeypatch.setattr(cl, "make_robot", lambda robot_id: robot)
    r = cl.job((label, cand, 3, 10, 5, 1, 2.0, 0))
    assert r["strokes"] == 10 and r["checks"] == [5, 10] and r["status"] == "budget"
    assert np.all(np.isfinite(r["value"]))
    np.testing.assert_allclose(robot.commands[0], 180.0 * np.asarray(start))
    # the second stroke: the parent plus sigma x the row's own stream's first draw
    sigma = {**cl.LEARNERS[label][1], **cand}["sigma"]
    rng = np.random.default_rng([0, 3, cl.STREAMS.index(label)])
    child = np.clip(np.asarray(start) + sigma * rng.standard_normal(2), 0.0, 1.0)
    np.testing.assert_allclose(robot.commands[1], 180.0 * child)


def test_where_names_corner_edge_and_inside():
    lim = SlopeRobot.limits_deg
    assert cl.where(180.0, 180.0, lim) == "corner" and cl.where(0.0, 180.0, lim) == "corner"
    assert cl.where(165.0, 180.0, lim) == "edge" and cl.where(180.0, 105.0, lim) == "edge"
    assert cl.where(117.5, 175.0, lim) == "inside"


def test_max_objective_picks_the_bests_by_dx_by_speed_and_by_the_soft_quality():
    import max_objective as mo

    rows = [(180.0, 180.0, 9.5, -6.0, 1.2),   # farthest, beyond 5 deg: soft 8.5
            (160.0, 180.0, 8.0, -4.5, 1.2),   # farthest within 5 deg
            (120.0, 180.0, 6.0, -1.0, 0.6),   # fastest within 5 deg (10 cm/s)
            (90.0, 90.0, 0.0, 0.0, 0.5)]
    b = mo.bests(rows, 5.0)
    assert b["dx"] == rows[1] and b["speed"] == rows[2] and b["soft"] == rows[0]
    assert mo.soft(rows[0], 5.0) == pytest.approx(8.5) and mo.soft(rows[1], 5.0) == 8.0
    assert mo.bests(rows, 2.0)["dx"] == rows[2]


@pytest.mark.parametrize("label", ["onearm, defaults",
                                   "onearm from the user's start, no exploration (tuned)"])
def test_an_onearm_row_runs_its_generations_to_the_budget(monkeypatch, label):
    """onearm's rows end by the budget, not by an error of the benchmark's wrappers of its
    task (they once took one argument fewer than the loop gives, and every onearm run of
    the benchmark ended ``TypeError``)."""
    robot = SlopeRobot()
    monkeypatch.setattr(cl, "make_robot", lambda robot_id: robot)
    r = cl.job((label, {}, 3, 25, 5, 1, 2.0, 0))
    assert r["status"] == "budget" and r["strokes"] == 25 and len(r["checks"]) == 5
