"""The CLI with the physics simulator and the emulated Pi."""


import pytest

from clitools import run
from onearm.records import read_rows

sim = pytest.mark.needs("mujoco", "sim")


@sim
def test_sim_crawl_with_defaults_then_report(tmp_path, capsys, sim_crawl_run):
    import shutil

    shutil.copytree(sim_crawl_run, tmp_path / "r")  # onearm train --task crawl
    code, out, _ = run(capsys, "report", str(tmp_path / "r"))
    assert code == 0 and "dx true (cm)" in out and "distance 4 cm per stroke" in out
    assert (tmp_path / "r" / "report" / "evolution.png").exists()


@sim
def test_pi_emulated_learns_through_the_device_layer(tmp_path, capsys):
    # --confirm 0: this checks the device layer; the fake MPU6050 point-samples the 1 ms
    # physics at 200 Hz (no DLPF yet), so its estimates scatter too much to confirm
    code, out, err = run(capsys, "train", "--robot", "pi", "--emulate", "--task", "crawl",
                         "--confirm", "0", "--out", str(tmp_path / "r"))
    assert code == 0, err
    rows = read_rows(tmp_path / "r")
    assert rows and rows[-1]["true_dx_cm"] != ""  # emulation knows the truth, for the record


def test_pi_without_robot_config_is_bad_input(tmp_path, capsys):
    code, _, err = run(capsys, "train", "--robot", "pi", "--task", "crawl", "--out", str(tmp_path / "r"))
    assert code == 2 and "--robot-config" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_physical_task_needs_a_robot_that_moves(tmp_path, capsys):
    code, _, err = run(capsys, "train", "--robot", "kinematic", "--task", "crawl",
                       "--out", str(tmp_path / "r"))
    assert code == 2 and "--robot sim" in err


@pytest.mark.parametrize("flag, value, fragment", [
    ("--distance", "far", "not a number"), ("--heading-tolerance", "0", "--heading-tolerance 0"),
    ("--gradient", "magic", "gradient 'magic'"), ("--probe-step", "0.9", "--probe-step 0.9")])
def test_bad_crawl_settings(tmp_path, capsys, flag, value, fragment):
    code, _, err = run(capsys, "train", "--task", "crawl", flag, value, "--out", str(tmp_path / "r"))
    assert code == 2 and fragment in err


@sim
def test_calibrate_in_emulation(capsys):
    code, out, _ = run(capsys, "calibrate", "--emulate", "--yes")
    assert code == 0 and "gyro bias" in out and "estimated dx" in out


def test_check_names_what_is_missing_here(capsys):
    code, out, _ = run(capsys, "check")
    # this machine is not a Pi: I2C and the PWM overlay are missing, each with its fix
    assert code == 4 and "dtparam=i2c_arm=on" in out and "dtoverlay=pwm-2chan" in out


@pytest.mark.skipif(__import__("os").path.exists("/dev/i2c-1"), reason="this machine has I2C")
def test_real_pi_without_i2c_is_a_one_line_hardware_error(tmp_path, capsys):
    from pathlib import Path

    example = Path(__file__).parents[2] / "examples" / "pi.toml"
    code, _, err = run(capsys, "train", "--robot", "pi", "--robot-config", str(example),
                       "--task", "crawl", "--out", str(tmp_path / "r"))
    assert code == 4 and err.count("\n") == 1 and "onearm check" in err
    assert not (tmp_path / "r").exists()


@sim
@pytest.mark.parametrize("build, turn, fix", [
    # the default build turns clockwise only (its arm's plane 15 deg to the right): a
    # counter-clockwise turn is its mirror's, yawed_left
    ([], "4", "for a counter-clockwise --turn 4 train --robot-config yawed_left"),
    # the straight build turns by at most ~0.4 deg a stroke: -4 deg is the default build's
    (["--robot-config", "straight"], "-4",
     "for a clockwise --turn -4 train the default build (no --robot-config)"),
])
def test_a_turn_the_robot_cannot_make_is_told_so(tmp_path, capsys, build, turn, fix):
    code, out, err = run(capsys, "train", "--task", "turn", "--turn", turn, *build, "--quiet",
                         "--out", str(tmp_path / "t"))
    assert code == 3 and "cannot make the requested stroke" in out and "best measured" in out
    reason = [line for line in out.splitlines() if line.startswith("all records kept in")]
    assert len(reason) == 1 and fix in reason[0], out  # one line, naming the build that can
    result = __import__("json").loads((tmp_path / "t" / "result.json").read_text())
    # the root search: each line's far end, then the best of them again (the old learner
    # took 159 strokes on the default build)
    assert result["status"] == "cannot_reach" and result["trials"] <= 8
    assert abs(float(turn) - result["best_stroke"]["dheading_deg"]) > 2.0
    last = __import__("json").loads((tmp_path / "t" / "network.json").read_text())
    assert last["converged"] is False  # the last network, marked as not trained


@sim
@pytest.mark.slow  # ~160 strokes until it gives up
def test_the_exploration_learner_tells_a_turn_it_cannot_make_too(tmp_path, capsys):
    code, out, err = run(capsys, "train", "--task", "turn", "--turn", "4", "--no-root-search",
                         "--quiet", "--out", str(tmp_path / "t"))
    assert code == 3 and "--robot-config yawed_left" in out.splitlines()[-1]
    result = __import__("json").loads((tmp_path / "t" / "result.json").read_text())
    assert result["status"] == "cannot_reach" and 18 < result["trials"]
    assert result["generations"] < 200 and abs(result["best_stroke"]["dheading_deg"]) < 1.0


@sim
@pytest.mark.parametrize("build, turn", [
    ([], None),  # the default build with the task's default, -4 deg (clockwise)
    (["--robot-config", "yawed_left"], "4"),  # its mirror turns counter-clockwise
])
def test_turn_on_a_robot_that_can_turn_converges(tmp_path, capsys, build, turn):
    code, out, err = run(capsys, "train", "--task", "turn", *(["--turn", turn] if turn else []),
                         *build, "--quiet", "--out", str(tmp_path / "t"))
    assert code == 0, out + err
    rows = read_rows(tmp_path / "t")
    want = float(turn) if turn else -4.0
    assert abs(float(rows[-1]["true_dheading_deg"]) - want) < 0.5  # in truth, not only measured
    # the root search: 6 strokes, confirmations included (the exploration learner's 16 + 2
    # exploration strokes alone are more; it converged in 26 and 25)
    assert int(rows[-1]["trials"]) <= 8 and int(rows[0]["trials"]) == 1


@sim
def test_no_root_search_gives_the_turn_the_exploration_learner_back(tmp_path, capsys):
    code, out, err = run(capsys, "train", "--task", "turn", "--no-root-search", "--quiet",
                         "--out", str(tmp_path / "t"))
    assert code == 0, out + err
    rows = read_rows(tmp_path / "t")
    assert int(rows[0]["trials"]) >= 16 + 2 + 1  # the exploration before generation 1
    assert abs(float(rows[-1]["true_dheading_deg"]) + 4.0) < 0.5


@sim
def test_init_network_is_the_start_of_a_crawl_run(tmp_path, capsys, sim_crawl_run):
    import json

    net = sim_crawl_run / "network.json"
    code, _, err = run(capsys, "train", "--task", "crawl", "--seed", "5", "--init-network", str(net),
                       "--quiet", "--out", str(tmp_path / "b"))
    assert code == 0, err
    first = read_rows(tmp_path / "b")[0]
    # no exploration: generation 1 is the given network's own stroke
    assert int(first["trials"]) == 1 + int(first["probes"]) + int(first["confirms"])
    from onearm.learner.network import load_network

    y = load_network(net).forward(float(first["input"]))
    assert [float(first["command1_deg"]), float(first["command2_deg"])] == \
        pytest.approx(list(180 * y), abs=1e-9)
    assert json.loads((tmp_path / "b" / "config.json").read_text())["config"]["init_network"] \
        == "initial_network.json"


@sim
def test_calibrate_warns_of_a_pulse_map_beyond_the_sg90_rating(tmp_path, capsys):
    from pathlib import Path

    example = (Path(__file__).parents[2] / "examples" / "pi.toml").read_text()
    wide = example.replace("pulse_us_at_180 = 2400.0", "pulse_us_at_180 = 2500.0", 1)
    assert wide != example
    (tmp_path / "wide.toml").write_text(wide)
    code, _, err = run(capsys, "calibrate", "--emulate", "--yes", "--robot-config",
                       str(tmp_path / "wide.toml"))
    assert code == 0
    assert ("onearm: warning: [servo.shoulder]: pulses 500..2500 us go beyond the SG90's "
            "rated 500..2400 us") in err and "[servo.elbow]" not in err


@sim
@pytest.mark.parametrize("build, turn, fix", [
    (None, 4.0, "turned 15 deg to the right, so it turns clockwise only: for a "
                "counter-clockwise --turn 4 train --robot-config yawed_left"),
    ("yawed_left", -4.0, "turned 15 deg to the left, so it turns counter-clockwise only: "
                         "for a clockwise --turn -4 train the default build"),
    ("straight", -4.0, "along the chassis, so it hardly turns: for a clockwise --turn -4 "
                       "train the default build"),
    (None, -9.0, None),  # its own way, only too far: the general advice
    ("yawed_left", 9.0, None),
])
def test_the_build_a_turn_needs_is_named(tmp_path, build, turn, fix):
    import dataclasses
    import json

    from onearm.cli.main import _build_hint
    from onearm.config import RunConfig

    cfg = RunConfig(robot="sim", task="turn", turn_deg=turn, robot_config=build)
    (tmp_path / "config.json").write_text(json.dumps({"config": dataclasses.asdict(cfg)}))
    hint = _build_hint(tmp_path)
    assert hint == fix if fix is None else fix in hint
