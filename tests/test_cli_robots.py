"""The CLI with the physics simulator and the emulated Pi."""


import pytest

from onearm.cli import main
from onearm.runlog import read_rows

pytest.importorskip("mujoco")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_sim_crawl_with_defaults_then_report(tmp_path, capsys):
    code, out, err = run(capsys, "train", "--task", "crawl", "--out", str(tmp_path / "r"))
    assert code == 0, err
    code, out, _ = run(capsys, "report", str(tmp_path / "r"))
    assert code == 0 and "dx true (cm)" in out and "distance 4 cm per stroke" in out
    assert (tmp_path / "r" / "report" / "evolution.png").exists()


def test_pi_emulated_learns_through_the_device_layer(tmp_path, capsys):
    code, out, err = run(capsys, "train", "--robot", "pi", "--emulate", "--task", "crawl",
                         "--out", str(tmp_path / "r"))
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
    ("--distance", "far", "not a number"), ("--heading-tolerance", "0", "heading_tolerance_deg 0"),
    ("--gradient", "magic", "gradient 'magic'"), ("--probe-step", "0.9", "probe_step 0.9")])
def test_bad_crawl_settings(tmp_path, capsys, flag, value, fragment):
    code, _, err = run(capsys, "train", "--task", "crawl", flag, value, "--out", str(tmp_path / "r"))
    assert code == 2 and fragment in err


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

    example = Path(__file__).parents[1] / "examples" / "pi.toml"
    code, _, err = run(capsys, "train", "--robot", "pi", "--robot-config", str(example),
                       "--task", "crawl", "--out", str(tmp_path / "r"))
    assert code == 4 and err.count("\n") == 1 and "onearm check" in err
    assert not (tmp_path / "r").exists()
