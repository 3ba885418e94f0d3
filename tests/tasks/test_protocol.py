"""Tasks declare what the loop uses; their queries change nothing, ``advance`` does."""

import copy
import json
import math

import numpy as np
import pytest

from onearm.angles import AngleMap
from onearm.robots.base import Outcome
from onearm.tasks.base import PhysicalTask, Task
from onearm.tasks.physical import Crawl, Turn
from onearm.tasks.target import TargetAngles

AMAP = AngleMap((0.0, 0.0), (180.0, 180.0))


def stroke(dx, dh=0.0, angles=(90.0, 100.0)):
    return Outcome(np.array(angles), dx_cm=dx, dy_cm=0.1, dheading_deg=dh,
                   true_dx_cm=dx, true_dy_cm=0.1, true_dheading_deg=dh)


TASKS = [TargetAngles([90.0, 120.0], 1.0, AMAP), Crawl(4.0, 0.5, 5.0), Crawl(None, 0.5, 5.0),
         Turn(-2.0, 0.5), Crawl(4.0, 0.5, 5.0, streak=3)]


@pytest.mark.parametrize("task", TASKS, ids=lambda t: f"{t.name}")
def test_every_task_is_a_task_and_the_physical_ones_physical(task):
    assert isinstance(task, Task)
    assert isinstance(task, PhysicalTask) == (task.name != "target")


@pytest.mark.parametrize("task", TASKS, ids=lambda t: f"{t.name}")
def test_queries_change_nothing(task):
    o = stroke(3.8, 1.0)
    task.observe(np.array([0.4, 0.5]), stroke(2.0))
    state = json.dumps(task.get_state())
    first = (task.error(o).tolist(), task.loss(o), task.converged(task.error(o)), task.miss(o))
    again = (task.error(o).tolist(), task.loss(o), task.converged(task.error(o)), task.miss(o))
    assert json.dumps(first) == json.dumps(again)
    assert json.dumps(task.get_state()) == state
    if isinstance(task, PhysicalTask):
        g = task.model_gradient(np.array([0.4, 0.5]), o)
        assert np.array_equal(g, task.model_gradient(np.array([0.4, 0.5]), o))
        assert json.dumps(task.get_state()) == state


def test_distance_max_converges_from_what_advance_kept():
    task = Crawl(None, 0.5, 5.0, patience=3)
    dxs = [1.0, 2.0, 3.0, 3.2, 3.1, 3.3]
    verdicts = []
    for dx in dxs:
        o = stroke(dx)
        task.advance(o, task.error(o))
        verdicts.append(task.converged(task.error(o)))
    # after 3 generations within 0.5 cm of the best before them, the last near the best
    assert verdicts == [False, False, False, False, False, True]
    assert task.get_state()["history"] == dxs
    turned = stroke(3.3, 6.0)  # the heading out of tolerance: never converged
    assert not task.converged(task.error(turned))


def test_the_motion_streak_counts_generations_in_a_row_within_tolerance():
    task = Crawl(4.0, 0.5, 5.0, streak=3)
    out = []
    for dx in (4.0, 4.1, 5.0, 4.0, 3.9, 4.2):
        o = stroke(dx)
        task.advance(o, task.error(o))
        out.append(task.converged(task.error(o)))
    assert out == [False, False, False, False, False, True]
    other = copy.deepcopy(task)
    other.set_state(json.loads(json.dumps(task.get_state())))
    assert other.streak == 3


def test_row_counts_the_generation_s_probes_and_confirms_from_the_loop():
    r = Crawl(4.0, 0.5, 5.0).row(stroke(4.0), {"main": 1, "probe": 2, "confirm": 1})
    assert r["probes"] == 2 and r["confirms"] == 1 and r["dx_cm"] == 4.0
    assert Turn(-2.0, 0.5).row(stroke(1.0))["probes"] == 0


def test_the_loss_of_a_stroke():
    assert Crawl(4.0, 0.5, 2.0).loss(stroke(3.0, 1.0)) == pytest.approx(0.5 + 0.5 * 0.25)
    assert Crawl(None, 0.1, 2.0).loss(stroke(3.0, 1.9)) == -3.0
    assert Crawl(None, 0.1, 2.0).loss(stroke(3.0, -4.0)) == pytest.approx(-1.0)
    assert Turn(-2.0, 0.5).loss(stroke(0.0, -1.0)) == 0.5


def test_distance_max_takes_no_stroke_that_turns_too_far_as_its_best():
    # the 9 cm strokes turn 6 deg: beyond the 5 deg, so the best is the 3.3 cm one and the
    # run converges on it (before, the turning 9 cm held the best out of reach forever)
    task = Crawl(None, 0.5, 5.0, patience=3)
    verdicts = []
    for dx, dh in [(3.0, -1.0), (9.0, -6.0), (3.3, -1.2), (9.1, -6.1), (3.2, -1.1),
                   (3.3, -1.2)]:
        o = stroke(dx, dh)
        task.advance(o, task.error(o))
        verdicts.append(task.converged(task.error(o)))
    history = task.get_state()["history"]
    assert [math.isnan(v) for v in history] == [False, True, False, True, False, False]
    assert verdicts[-1] is True
