"""Physical tasks: learning from measured motion, gradient estimators, trial counting."""

import dataclasses
import json
import math

import numpy as np
import pytest

from onearm.config import RunConfig
from onearm.angles import AngleMap
from onearm.learner.loop import train
from onearm.records import read_rows
from onearm.robots.base import Outcome
from onearm.tasks.physical import Crawl, Turn
from onearm.tasks.response import ResponseModel


class AnalyticRobot:
    """A smooth stand-in with a known response: dx peaks at (140, 150) deg, heading
    changes linearly with the shoulder. Measured = truth + seeded noise."""

    n_servos = 2
    limits_deg = np.array([[0.0, 180.0], [0.0, 180.0]])

    def __init__(self, noise=0.0, seed=0):
        self.noise, self.rng = noise, np.random.default_rng(seed)
        self.strokes = 0

    @staticmethod
    def truth(a):
        s, e = a
        dx = 4.0 - 4.0 * ((s - 140) / 60) ** 2 - 3.0 * ((e - 150) / 70) ** 2
        return dx, 0.03 * (s - 140)

    def perform(self, angles_deg):
        self.strokes += 1
        a = np.clip(np.asarray(angles_deg, float), 0, 180)
        dx, dh = self.truth(a)
        n = self.rng.normal(0, self.noise, 2)
        return Outcome(angles_deg=a, dx_cm=dx + n[0], dy_cm=0.0, dheading_deg=dh + n[1],
                       true_dx_cm=dx, true_dy_cm=0.0, true_dheading_deg=dh, duration_s=1.0)

    def get_state(self):
        return {"rng": self.rng.bit_generator.state, "strokes": self.strokes}

    def set_state(self, state):
        self.rng.bit_generator.state = state["rng"]
        self.strokes = state["strokes"]

    def close(self):
        pass


AMAP = AngleMap((0.0, 0.0), (180.0, 180.0))


def true_jacobian(y):
    eps = 1e-6
    cols = []
    for k in range(2):
        yp = np.array(y, float)
        yp[k] += eps
        cols.append((np.array(AnalyticRobot.truth(AMAP.denormalize(yp)))
                     - np.array(AnalyticRobot.truth(AMAP.denormalize(y)))) / eps)
    return np.stack(cols, axis=1)


def trial_of(robot):
    calls = []

    def trial(y):
        calls.append(y)
        return robot.perform(AMAP.denormalize(y))
    return trial, calls


@pytest.mark.parametrize("method, probes", [("fd", 2), ("spsa", 1)])
def test_probe_estimators_count_their_strokes(method, probes):
    robot = AnalyticRobot()
    rm = ResponseModel(("dx_cm", "dheading_deg"), method, probe_step=0.01)
    y = np.array([0.5, 0.6])
    trial, calls = trial_of(robot)
    jac = rm.jacobian(y, robot.perform(AMAP.denormalize(y)), trial, np.random.default_rng(0))
    assert len(calls) == probes
    if method == "fd":
        assert np.allclose(jac, true_jacobian(y), rtol=0.05, atol=0.05)


def test_online_model_learns_the_response_and_stops_probing():
    robot = AnalyticRobot(noise=0.02)
    rm = ResponseModel(("dx_cm", "dheading_deg"), "model", probe_step=0.03)
    rng = np.random.default_rng(1)
    trial, calls = trial_of(robot)
    y = np.array([0.5, 0.6])
    for k in range(8):  # the learner moves a little each generation
        y = y + 0.01 * np.array([1, -1])
        jac = rm.jacobian(y, robot.perform(AMAP.denormalize(y)), trial, rng)
    first = len(calls)
    for k in range(5):
        y = y + 0.01 * np.array([1, 0.5])
        jac = rm.jacobian(y, robot.perform(AMAP.denormalize(y)), trial, rng)
    assert len(calls) - first <= 2, "it keeps probing where it already knows the response"
    want = true_jacobian(y)
    cos = jac[0] @ want[0] / np.linalg.norm(jac[0]) / np.linalg.norm(want[0])
    assert cos > 0.95  # the direction that increases dx
    assert np.linalg.norm(jac - want) < 0.35 * np.linalg.norm(want)


def test_flat_response_widens_the_probe():
    class Flat(AnalyticRobot):
        @staticmethod
        def truth(a):
            return (0.0, 0.0)

    rm = ResponseModel(("dx_cm", "dheading_deg"), "model", probe_step=0.05)
    robot = Flat(noise=0.01)
    trial, calls = trial_of(robot)
    y = np.array([0.4, 0.4])
    for _ in range(4):
        rm.jacobian(y, robot.perform(AMAP.denormalize(y)), trial, np.random.default_rng(0))
    assert rm.scale > 1


def crawl_config(**kw):
    """The crawl task's defaults (as on the CLI), heading within 2 degrees."""
    d = dict(task="crawl", heading_tolerance_deg=2.0, seed=0, max_generations=150)
    d.update(kw)
    return RunConfig.from_dict(d)


@pytest.mark.parametrize("root_search, explored", [
    (True, 0),  # the root search (the default) strokes its first guess at once
    (False, 16 + 2)])  # the Latin hypercube, then its two best once more
def test_crawl_on_a_known_response_converges_and_counts_every_stroke(tmp_path, root_search,
                                                                     explored):
    robot = AnalyticRobot(noise=0.05)
    task = Crawl(3.0, 0.3, 2.0)
    res = train(crawl_config(root_search=root_search), tmp_path / "r",
                parts=(AMAP, robot, task))
    rows = read_rows(tmp_path / "r")
    assert res.status == "converged"
    assert res.trials == robot.strokes == int(rows[-1]["trials"])
    assert sum(int(r["probes"]) + int(r["confirms"]) for r in rows) + len(rows) + explored \
        == robot.strokes  # confirmation repeats are counted strokes too
    assert abs(float(rows[-1]["true_dx_cm"]) - 3.0) < 0.5


def test_crawl_as_far_as_possible_climbs_to_the_peak(tmp_path):
    robot = AnalyticRobot(noise=0.05)
    task = Crawl(None, 0.1, 2.0)
    train(crawl_config(required_dx_cm="max", max_generations=80), tmp_path / "r",
          parts=(AMAP, robot, task))
    rows = read_rows(tmp_path / "r")
    best = max(float(r["true_dx_cm"]) for r in rows)
    assert best > 3.6  # the peak is 4.0 cm
    assert all(r["error_dx_cm"] == "" for r in rows)  # no required distance


def test_turn_task(tmp_path):
    # the gradient learner (--no-root-search): this robot's heading does not grow along
    # lines from the home stroke, the root search's premise
    robot = AnalyticRobot(noise=0.02)
    task = Turn(-1.5, 0.2)
    res = train(crawl_config(task="turn", explore_strokes=0, root_search=False), tmp_path / "r",
                parts=(AMAP, robot, task))
    assert res.status == "converged"
    assert abs(res.error[0]) <= 0.2


def test_unmeasurable_stroke_skips_the_update(tmp_path):
    class Unmeasurable(AnalyticRobot):
        def perform(self, angles_deg):
            out = super().perform(angles_deg)
            if self.strokes % 3 == 0:
                out = dataclasses.replace(out, dx_cm=math.nan, dy_cm=math.nan,
                                          dheading_deg=math.nan)
            return out

    robot = Unmeasurable(noise=0.05)
    res = train(crawl_config(), tmp_path / "r", parts=(AMAP, robot, Crawl(3.0, 0.3, 2.0)))
    assert res.status == "converged"


# -- in the physics simulator -------------------------------------------------------------
class WithoutTruth:
    """Hides the ground truth from the learner: true_* become NaN."""

    def __init__(self, robot):
        self.robot = robot
        self.n_servos, self.limits_deg = robot.n_servos, robot.limits_deg

    def perform(self, a):
        o = self.robot.perform(a)
        return dataclasses.replace(o, true_dx_cm=math.nan, true_dy_cm=math.nan,
                                   true_dheading_deg=math.nan)

    def get_state(self):
        return self.robot.get_state()

    def set_state(self, s):
        self.robot.set_state(s)

    def close(self):
        self.robot.close()


def _sim_parts(cfg, hide_truth=False):
    from onearm.factory import make_angle_map, make_robot, make_task

    robot = make_robot(cfg)
    if hide_truth:
        robot = WithoutTruth(robot)
    amap = make_angle_map(cfg, robot)
    return amap, robot, make_task(cfg, amap)


sim = pytest.mark.needs("mujoco", "sim")


@sim
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sim_learns_to_crawl_from_the_imu_alone(tmp_path, seed):
    # the CLI's heading tolerance, 5 deg: the default build's 4 cm strokes turn it by about
    # 2 deg (docs/simulator.md, "The builds"), more than the 2 deg of crawl_config allows
    cfg = crawl_config(seed=seed, heading_tolerance_deg=5.0)
    res = train(cfg, tmp_path / "a", parts=_sim_parts(cfg))
    assert res.status == "converged" and res.trials <= 10  # the root search: 3 to 6 here
    train(cfg, tmp_path / "b", parts=_sim_parts(cfg, hide_truth=True))
    # the same run with the ground truth hidden: the learner never used it
    a = read_rows(tmp_path / "a")
    b = read_rows(tmp_path / "b")
    assert [r["servo1_deg"] for r in a] == [r["servo1_deg"] for r in b]
    assert [r["dx_cm"] for r in a] == [r["dx_cm"] for r in b]
    assert float(a[-1]["true_dx_cm"]) > 1.5  # it really crawls forward


@sim
@pytest.mark.slow
@pytest.mark.parametrize("mode", [{}, {"input_mode": "motion", "motion_range": [1.0, 3.0]}])
def test_sim_run_resumes_exactly(tmp_path, mode):
    cfg = crawl_config(seed=3, max_generations=12, tolerance=1e-9, **mode)  # runs all 12
    train(cfg, tmp_path / "full")
    short = dataclasses.replace(cfg, max_generations=5)
    train(short, tmp_path / "part")
    # continue the short run as if it had been killed after generation 5
    import json
    import os

    part = tmp_path / "part"
    os.remove(part / "result.json")
    meta = json.loads((part / "config.json").read_text())
    meta["config"]["max_generations"] = 12
    (part / "config.json").write_text(json.dumps(meta))
    train(None, part, resume=True)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "time_s"} for r in rows]
    assert strip(read_rows(part)) == strip(read_rows(tmp_path / "full"))


@sim
def test_motion_input_mode_asks_for_a_new_distance_every_generation(tmp_path, capsys):
    from onearm.cli.main import main

    out = tmp_path / "m"
    code = main(["train", "--task", "crawl", "--distance", "1:3", "--max-generations", "6",
                 "--seed", "2", "--quiet", "--out", str(out)])
    capsys.readouterr()
    assert code in (0, 3)
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["input_mode"] == "motion" and cfg["motion_range"] == [1.0, 3.0]
    rows = read_rows(out)
    xs = [float(r["input"]) for r in rows]
    assert len(set(xs)) == len(xs)
    # the error is against the distance the input asks for
    for r, x in zip(rows, xs):
        assert float(r["error_dx_cm"]) == pytest.approx(1 + 2 * x - float(r["dx_cm"]))


@sim
@pytest.mark.parametrize("argv, fragment", [
    (["--distance", "3:3"], "is empty"), (["--distance", "4:1"], "is reversed"),
    (["--distance", "1:nan"], "two finite numbers"),
    (["--distance", "1:20"], "beyond what this robot's exploration strokes reached"),
    (["--input-mode", "sideways"], "--input-mode 'sideways' is unknown"),
])
def test_bad_motion_range_is_one_line_exit_2_nothing_written(tmp_path, capsys, argv,
                                                               fragment):
    from onearm.cli.main import main

    code = main(["train", "--task", "crawl", *argv, "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert not (tmp_path / "b").exists()
