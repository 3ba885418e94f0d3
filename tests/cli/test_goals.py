"""Goals beyond the robot, refused before a stroke, with what it can do."""

import pytest

from clitools import one_line, run


# -- goals beyond the robot ------------------------------------------------------------------
# (the exploration and its goal check are --no-root-search's: the root search ends such a
# run cannot_reach, tests/learner/test_generation.py, tests/cli/test_cli_robots.py)
@pytest.mark.parametrize("goal, fragment", [(["--task", "crawl", "--distance", "100",
                                              "--no-root-search"], "--distance 100"),
                                            (["--task", "turn", "--turn", "500",
                                              "--no-root-search"], "--turn 500"),
                                            (["--task", "turn", "--turn", "60",
                                              "--no-root-search"], "--turn 60")])
def test_a_goal_beyond_what_exploration_measured_is_refused(tmp_path, capsys, monkeypatch, goal,
                                                            fragment):
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "train", *goal, "--explore", "8", "--quiet")
    assert code == 2 and one_line(err) and fragment in err and "exploration" in err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
    code, _, err = run(capsys, "train", *goal, "--explore", "8", "--quiet", "--out", "r")
    assert code == 2 and not (tmp_path / "r").exists()


@pytest.mark.needs("mujoco", "sim")
def test_the_refusal_says_what_the_robot_did_and_what_to_ask_for(tmp_path, capsys):
    code, _, err = run(capsys, "train", "--robot", "sim", "--task", "crawl", "--distance", "100",
                       "--no-root-search", "--quiet", "--out", str(tmp_path / "d"))
    assert code == 2 and one_line(err) and "between 0 and" not in err
    assert "moved at most" in err and "cm forward" in err and "--distance max" in err
    code, _, err = run(capsys, "train", "--robot", "sim", "--task", "turn", "--turn", "500",
                       "--no-root-search", "--quiet", "--out", str(tmp_path / "t"))
    # the robot turns clockwise only: the fix is a turn that way, not "between 0 and 45"
    assert code == 2 and one_line(err) and "between 0 and" not in err
    assert "counter-clockwise (+)" in err and "clockwise (-)" in err and "negative --turn" in err


@pytest.mark.parametrize("distance", ["-4", "0", "-4:-1", "0:3"])
def test_a_distance_that_is_not_forward_is_refused_at_once(tmp_path, capsys, distance):
    code, _, err = run(capsys, "train", "--robot", "sim", "--task", "crawl",
                       f"--distance={distance}", "--quiet", "--out", str(tmp_path / "r"))
    assert code == 2 and one_line(err) and "forward" in err and "> 0" in err
    assert not (tmp_path / "r").exists()  # refused before the robot was built


@pytest.mark.needs("mujoco", "sim")
def test_the_turn_help_says_what_the_simulated_robot_turns():
    """--help says the default simulated robot turns clockwise only, by up to about 6
    degrees a stroke: strokes across the whole servo box check it."""
    import itertools

    import numpy as np

    from onearm.cli.main import parser
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map, make_robot

    sub = next(a for a in parser()._actions if a.dest == "command")
    text = " ".join(sub.choices["train"].format_help().split())
    assert "turns clockwise only, by up to about 6 degrees a stroke" in text
    assert "yawed_left (the mirror) turns counter" in text and "4.5" not in text
    config = RunConfig(robot="sim", task="turn")
    robot = make_robot(config)
    amap = make_angle_map(config, robot)
    try:
        turns = [robot.perform(amap.denormalize(np.array(y))).true_dheading_deg
                 for y in itertools.product(np.linspace(0.02, 0.98, 6), repeat=2)]
    finally:
        robot.close()
    assert 4.0 < -min(turns) < 7.0  # clockwise (-), up to about 6 degrees
    assert max(turns) < 0.5  # hardly ever counter-clockwise
