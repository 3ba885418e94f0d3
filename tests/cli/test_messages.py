"""Messages as a user meets them: one line, what is true and what to do."""

import pytest

from clitools import CASE1, run, one_line  # noqa: F401


# -- messages ------------------------------------------------------------------------------
def test_argparse_errors_have_one_prefix(capsys):
    code, _, err = run(capsys, "train", "--bogus")
    assert code == 2 and one_line(err)
    assert err.startswith("onearm: error: ") and err.count("onearm:") == 1
    assert "--bogus" in err and "onearm train --help" in err


def test_toml_boolean_where_a_number_is_expected_reads_as_toml(tmp_path, capsys):
    (tmp_path / "c.toml").write_text("hidden = true\n")
    code, _, err = run(capsys, "train", "--config", str(tmp_path / "c.toml"),
                       "--out", str(tmp_path / "r"))
    assert code == 2 and one_line(err) and "hidden true" in err and "True" not in err
    assert not (tmp_path / "r").exists()


def test_install_hint_names_what_is_installable():
    from onearm.errors import MissingExtra, require

    with pytest.raises(MissingExtra) as e:
        require("onearm_no_such_module", "sim")
    msg = str(e.value)
    assert "pip install -e '.[sim]'" in msg and "bash scripts/run" in msg
    assert "pip install 'onearm[sim]'" not in msg


def test_check_on_a_machine_that_is_not_a_pi_says_so(capsys):
    code, out, _ = run(capsys, "check")
    assert code == 4 and "not a Raspberry Pi" in out


def test_progress_line_of_distance_max_has_no_nan():
    from onearm.cli.main import progress_line

    line = progress_line(3, 200, [float("nan"), 0.4])
    assert "nan" not in line and "0.400" in line
    assert "nan" not in progress_line(1, 200, [float("nan"), float("nan")])


# -- ignored options refused -------------------------------------------------------------
@pytest.mark.parametrize("argv, fragment", [
    (["--task", "crawl", "--robot", "sim", "--emulate"], "--emulate"),
    (["--robot", "kinematic", "--emulate"], "--emulate"),
    (["--robot-config", "examples/pi.toml"], "--robot-config"),
    (["--out", ""], "--out"),
])
def test_ignored_options_are_refused(tmp_path, capsys, monkeypatch, argv, fragment):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "train", *argv)
    assert code == 2 and one_line(err) and fragment in err
    assert not (tmp_path / "runs").exists()


def test_resuming_an_ended_cannot_reach_run_gives_its_best_stroke(tmp_path, capsys):
    import json

    d = tmp_path / "r"
    assert run(capsys, *CASE1, "--max-generations", "2", "--out", str(d))[0] == 3
    result = json.loads((d / "result.json").read_text())  # the records of a run that ended so
    result.update(status="cannot_reach", reason="cannot_reach",
                  best_stroke={"angles_deg": [134.7, 102.4], "dx_cm": 10.4, "dy_cm": 0.0,
                               "dheading_deg": -0.05})
    (d / "result.json").write_text(json.dumps(result))
    code, out, _ = run(capsys, "train", "--resume", str(d))
    assert code == 3 and "n/a" not in out and "()" not in out
    assert "dx 10.400 cm, heading -0.050 deg (servo1 134.700 deg  servo2 102.400 deg)" in out


def test_a_cannot_reach_run_with_a_reason_gives_it_on_its_last_line(tmp_path, capsys):
    import json

    d = tmp_path / "r"
    assert run(capsys, *CASE1, "--max-generations", "2", "--out", str(d))[0] == 3
    why = ("its dx jumps across the requested 4 cm on the line to (0.85, 1) (from 2.00 to "
           "6.00 cm, strokes 0.004 of the line apart)")  # the root search's (result.json)
    result = json.loads((d / "result.json").read_text())
    result.update(status="cannot_reach", reason="cannot_reach", why=why,
                  best_stroke={"angles_deg": [134.7, 102.4], "dx_cm": 6.0, "dy_cm": 0.0,
                               "dheading_deg": -3.0})
    (d / "result.json").write_text(json.dumps(result))
    code, out, _ = run(capsys, "train", "--resume", str(d))
    assert code == 3
    assert out.splitlines()[-1] == (f"all records kept in {d}; {why}: ask for another stroke "
                                    "(--distance, --turn) or a larger --tolerance")


def test_q_is_quiet():
    from onearm.cli.main import parser

    p = parser()
    assert p.parse_args(["train", "-q"]).quiet and not p.parse_args(["train"]).quiet
    assert p.parse_args(["sweep", "-q", "--out", "s"]).quiet


def test_ctrl_c_in_a_report_names_the_run_and_the_command(tmp_path, capsys, monkeypatch):
    import onearm.cli.main as cli

    d = tmp_path / "r"
    assert run(capsys, *CASE1, "--max-generations", "2", "--out", str(d))[0] == 3

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "report", interrupted)
    code, _, err = run(capsys, "report", str(d))
    assert code == 130 and one_line(err) and "DIR" not in err
    assert f"onearm report {d}" in err and "--resume" not in err


def test_ctrl_c_before_a_run_started_says_nothing_was_recorded(tmp_path, capsys, monkeypatch):
    import onearm.cli.main as cli

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_config_from_args", interrupted)
    code, _, err = run(capsys, *CASE1, "--out", str(tmp_path / "r"))
    assert code == 130 and one_line(err) and "DIR" not in err and "nothing was recorded" in err


def test_out_of_a_run_that_is_going_says_to_give_another_out(tmp_path, capsys):
    import subprocess
    import sys

    from clitools import wait_for

    d = tmp_path / "busy"
    # a learning rate so small that the run goes on until it is killed
    proc = subprocess.Popen([sys.executable, "-m", "onearm", *CASE1, "--lr", "0.000001",
                             "--max-generations", "1000000", "--quiet", "--out", str(d)],
                            stderr=subprocess.PIPE, text=True)
    try:
        nets = d / "networks.jsonl"  # made before config.json; a line after it
        wait_for(lambda: nets.exists() and nets.stat().st_size > 0, "a generation", proc)
        code, _, err = run(capsys, *CASE1, "--out", str(d))
        assert code == 2 and one_line(err) and "--resume" not in err
        assert f"process {proc.pid} is writing now" in err and "new --out" in err
    finally:
        proc.kill()
        proc.wait(timeout=30)
    code, _, err = run(capsys, *CASE1, "--out", str(d))  # ended: now --resume is the fix
    assert code == 2 and f"--resume {d}" in err
