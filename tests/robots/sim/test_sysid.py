"""onearm sysid: recover known parameters from recorded runs; held-out strokes spread over
what the strokes cover, and said to cover one region when they do; the recording mode on
the simulator and on the emulated Pi (a fault, a continuation); bad input in one line."""

from __future__ import annotations

import json
import re
import tomllib

import numpy as np

import pytest

from onearm.cli.main import main
from onearm.robots.sim.params import load_robot_config

pytest.importorskip("mujoco")
pytest.importorskip("cma")

KNOWN = {"supply_voltage_v": 4.4, "tip_friction": 0.85}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One crawl run on a robot whose supply voltage and tip friction are known."""
    d = tmp_path_factory.mktemp("sysid")
    robot = d / "known.toml"
    robot.write_text("[params]\n" + "".join(f"{k} = {v}\n" for k, v in KNOWN.items()))
    # the exploration learner (--no-root-search): its strokes spread over the box, where
    # the root search's few strokes lie on one line (docs/robot.md: record with --record)
    assert main(["train", "--task", "crawl", "--robot-config", str(robot), "--seed", "3",
                 "--no-root-search", "--quiet", "--out", str(d / "run")]) == 0
    return d


@pytest.mark.slow
def test_recovers_voltage_and_friction_and_writes_a_config_sim_accepts(recorded, capsys):
    out = recorded / "fit.toml"
    code = main(["sysid", str(recorded / "run"), "--fit", "supply_voltage_v,tip_friction",
                 "--evals", "48", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0 and "held-out strokes" in text
    fitted = tomllib.loads(out.read_text())["params"]
    # On the current model one converged crawl run pins both (4.40 V and 0.89 at 48
    # evaluations; 4.69 V at 24, the search not yet settled; an earlier model fitted
    # 5.15 V: docs/robot.md)
    assert abs(fitted["supply_voltage_v"] - KNOWN["supply_voltage_v"]) < 0.25
    assert abs(fitted["tip_friction"] - KNOWN["tip_friction"]) < 0.3
    m = re.search(r"fitted robot: dx RMS ([0-9.]+) cm.*\n  nominal robot: dx RMS ([0-9.]+) cm",
                  text)
    assert m and float(m.group(1)) < 0.5 * float(m.group(2))
    # held out: the run's exploration strokes inside the working region and its cluster
    assert re.search(r"held-out strokes: (\d+) \(run \1\), in \d of the 9 cells", text)
    params = load_robot_config(out)  # --robot sim accepts it
    assert params["supply_voltage_v"] == fitted["supply_voltage_v"]


def _err(capsys, *argv):
    code = main(list(argv))
    return code, capsys.readouterr().err


def test_not_a_run_is_bad_input(tmp_path, capsys):
    code, err = _err(capsys, "sysid", str(tmp_path), "--out", str(tmp_path / "f.toml"))
    assert code == 2 and "not an onearm run directory" in err and err.count("\n") == 1
    assert not (tmp_path / "f.toml").exists()


def test_a_run_without_usable_strokes_is_bad_input(tmp_path, capsys):
    assert main(["train", "--task", "crawl", "--robot", "sim", "--max-generations", "1",
                 "--explore", "0", "--confirm", "0", "--quiet", "--out", str(tmp_path / "r")]) in (0, 3)
    code, err = _err(capsys, "sysid", str(tmp_path / "r"), "--out", str(tmp_path / "f.toml"))
    assert code == 2 and "too few" in err and err.count("\n") == 1
    assert not (tmp_path / "f.toml").exists()


def test_a_target_run_is_refused(tmp_path, capsys):
    assert main(["train", "--quiet", "--out", str(tmp_path / "k")]) == 0
    code, err = _err(capsys, "sysid", str(tmp_path / "k"), "--out", str(tmp_path / "f.toml"))
    assert code == 2 and "--task crawl" in err


def test_existing_output_and_unknown_parameter(recorded, capsys):
    (recorded / "exists.toml").write_text("x")
    code, err = _err(capsys, "sysid", str(recorded / "run"), "--out", str(recorded / "exists.toml"))
    assert code == 2 and "exists" in err
    assert (recorded / "exists.toml").read_text() == "x"
    code, err = _err(capsys, "sysid", str(recorded / "run"), "--fit", "colour",
                     "--out", str(recorded / "new.toml"))
    assert code == 2 and "cannot fit 'colour'" in err
    assert not (recorded / "new.toml").exists()


def test_an_older_run_with_a_torn_last_row_gives_its_complete_strokes(tmp_path):
    from onearm.robots.sim.sysid import load_strokes

    (tmp_path / "config.json").write_text('{"config": {"task": "crawl"}, "columns": []}')
    (tmp_path / "generations.csv").write_text(  # no networks.jsonl: the CSV's main strokes
        "generation,command1_deg,command2_deg,dx_cm,dheading_deg\n1,10,20,0.5,1.0\n2,10,2")
    strokes = load_strokes([tmp_path])
    assert [(s.command_deg, s.dx_cm, s.dheading_deg) for s in strokes] == [((10.0, 20.0), 0.5, 1.0)]


# --- held-out strokes and the working region ---------------------------------------------

def _strokes(commands, source="r"):
    from onearm.robots.sim.sysid import RecordedStroke

    return [RecordedStroke(tuple(c), 1.0, 0.0, f"{source}:{i}:x") for i, c in enumerate(commands)]


def test_the_design_spreads_over_the_region_and_each_prefix_too():
    from onearm.robots.sim.sysid import CELLS, WORKING_REGION, coverage, design

    d = design(32)
    (s0, s1), (e0, e1) = WORKING_REGION
    assert all(s0 <= s <= s1 and e0 <= e <= e1 for s, e in d)
    assert len({s for s, _ in d}) == len({e for _, e in d}) == 32
    assert design(8) == d[:8]  # a longer recording extends a shorter one
    assert coverage(d[:9]) >= 7 and coverage(d[:16]) == CELLS ** 2
    grid = np.array(d[:16])
    assert np.ptp(grid[:, 0]) > 0.8 * (s1 - s0) and np.ptp(grid[:, 1]) > 0.8 * (e1 - e0)


def test_held_out_strokes_spread_over_a_recording_but_not_over_a_cluster():
    from onearm.robots.sim.sysid import WORKING_REGION, HeldOut, coverage, design, split

    def held(strokes):
        used, h = split(strokes)
        assert len(used) + len(h) == len(strokes) and len(h) == len(strokes) // 4
        cmds = [s.command_deg for s in h]
        zero = {"dx_cm": 0.0, "dheading_deg": 0.0}
        worst = {"dx_cm": (0.0, cmds[0]), "dheading_deg": (0.0, cmds[0])}
        return HeldOut(h, zero, worst, zero, worst, {"r": len(h)}, WORKING_REGION,
                       coverage(cmds), 9)

    spread = held(_strokes(design(16)))
    assert not spread.one_region and spread.cells_covered == 4
    # a run's strokes: a few spread over the servo box (exploration), then a cluster
    rng = np.random.default_rng(0)
    run = [(30, 40), (80, 150), (10, 170), (170, 20)] + list(
        np.array([165, 120]) + rng.normal(0, 3, (36, 2)))
    cluster = held(_strokes(run))
    assert cluster.one_region  # outside the working region nothing is held out
    assert all(s.command_deg[0] > 150 for s in cluster.strokes)
    text = "\n".join(cluster.lines())
    assert "lie only around (16" in text and "onearm sysid --record" in text


# --- the recording mode ----------------------------------------------------------------

@pytest.mark.slow
def test_a_recording_on_the_simulator_is_fitted_and_reports_its_spread(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["sysid", "--record", str(rec), "--strokes", "5", "--variant", "3"]) == 0
    assert f"onearm sysid {rec} --out" in capsys.readouterr().out
    rows = (rec / "strokes.csv").read_text().splitlines()
    assert len(rows) == 6 and rows[0].startswith("stroke,command1_deg,command2_deg")
    from onearm.robots.sim.sysid import design, load_strokes

    strokes = load_strokes([rec])
    assert [s.command_deg for s in strokes] == design(5)
    assert max(s.dx_cm for s in strokes) > 1.0  # the strokes moved the robot
    out = tmp_path / "fit.toml"
    assert main(["sysid", str(rec), "--fit", "tip_friction", "--evals", "8",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "held-out strokes: 1 (rec 1)" in text and "worst" in text
    assert "tip_friction" in tomllib.loads(out.read_text())["params"]
    # another recording held out: every stroke of the first is fitted
    assert main(["sysid", "--record", str(tmp_path / "rec2"), "--strokes", "4", "--seed", "1",
                 "--variant", "3"]) == 0
    capsys.readouterr()
    assert main(["sysid", str(rec), "--held-out", str(tmp_path / "rec2"), "--fit",
                 "tip_friction", "--evals", "8", "--out", str(tmp_path / "fit2.toml")]) == 0
    text = capsys.readouterr().out
    assert "to 5 strokes" in text and "held-out strokes: 4 (rec2 4), in 4 of the 9" in text


def test_recording_bad_input_is_one_line_and_leaves_nothing(tmp_path, capsys):
    rec = tmp_path / "rec"
    for argv, says in (
            (["--strokes", "2"], "--strokes 2 is out of range"),
            (["--region", "0", "200", "90", "180"], "not inside this robot's servo limits"),
            (["--robot", "kinematic"], "invalid choice"),
            (["--out", str(tmp_path / "f.toml")], "--out is for fitting"),
            (["--robot", "pi"], "--robot pi needs --robot-config")):
        code, err = _err(capsys, "sysid", "--record", str(rec), *argv)
        assert code == 2 and says in err and err.count("\n") == 1, (argv, err)
        assert not rec.exists()
    (tmp_path / "notes.txt").write_text("mine")
    code, err = _err(capsys, "sysid", "--record", str(tmp_path))  # a folder with files
    code2, err2 = _err(capsys, "sysid", str(tmp_path), "--strokes", "8", "--out", "x.toml")
    assert code == 2 and "is not an unfinished recording" in err
    assert code2 == 2 and "--strokes is for recording" in err2


def test_a_torn_row_is_dropped_and_the_recording_goes_on(tmp_path, capsys):
    from onearm.robots.sim.sysid import load_strokes

    rec = tmp_path / "rec"
    assert main(["sysid", "--record", str(rec), "--strokes", "4"]) == 0
    whole = (rec / "strokes.csv").read_text()
    lines = whole.splitlines(True)
    (rec / "strokes.csv").write_text("".join(lines[:3]) + lines[3][:20])  # killed mid-row
    assert len(load_strokes([rec])) == 2
    code, err = _err(capsys, "sysid", "--record", str(rec), "--strokes", "4")
    assert code == 2 and "give no --strokes" in err
    assert main(["sysid", "--record", str(rec)]) == 0
    again = (rec / "strokes.csv").read_text().splitlines()
    assert len(again) == 5 and again[:3] == whole.splitlines()[:3]
    assert [r.split(",")[0] for r in again[1:]] == ["1", "2", "3", "4"]


@pytest.mark.needs("mujoco", "sim")
@pytest.mark.slow
def test_a_fault_on_the_emulated_pi_stops_safely_and_the_recording_continues(
        tmp_path, monkeypatch, capsys):
    from onearm.robots.pi import emulated
    from onearm.robots.sim.sysid import load_strokes

    made, make = {}, emulated.emulated_pi_robot

    def faulty(*args, **kwargs):
        robot = make(*args, pwm_root=tmp_path / "pwm", **kwargs)
        tree, bus, clock = (robot.devices[k] for k in ("tree", "bus", "clock"))
        made.update(tree=tree, servos=robot.servos)
        perform, n = robot.perform, [0]

        def stroke(angles):
            n[0] += 1
            if n[0] == 3:  # the IMU's bus fails 0.3 s into the third stroke
                t = clock.now() + 0.3
                clock.listeners.append(
                    lambda now: now >= t and not bus.stuck and setattr(bus, "stuck", True))
            return perform(angles)

        robot.perform = stroke
        return robot

    monkeypatch.setattr(emulated, "emulated_pi_robot", faulty)
    rec = tmp_path / "rec"
    code, err = _err(capsys, "sysid", "--record", str(rec), "--robot", "pi", "--emulate",
                     "--strokes", "4")
    monkeypatch.undo()
    assert code == 4 and err.count("\n") == 1, err
    assert err.startswith("onearm: error: MPU6050 at 0x68: read of ")
    assert err.rstrip().endswith(f"2 of 4 strokes are recorded in {rec}: continue with "
                                 f"onearm sysid --record {rec}")
    tree = made["tree"]
    for ch, servo in enumerate(made["servos"]):  # each at rest, then released
        rest = servo.config.pulse_us(servo.config.rest_deg)
        last = [p for _, c, p in tree.history if c == ch and p > 0][-1]
        assert tree.pulse_us(ch) == 0.0 and not tree.state(ch).enabled
        assert last == pytest.approx(rest, abs=0.01)
    stop = json.loads((rec / "stop.json").read_text())
    assert stop["reason"] == "hardware_fault" and stop["strokes"] == 2
    assert len(load_strokes([rec])) == 2  # what was recorded can be fitted already
    assert main(["sysid", "--record", str(rec)]) == 0  # healthy devices: the rest
    assert len(load_strokes([rec])) == 4 and not (rec / "stop.json").exists()
    info = json.loads((rec / "config.json").read_text())
    assert info["config"]["robot"] == "pi"
    assert info["sim_robot"]["geometry"]["arm_yaw_deg"] == -15.0  # the default build


def test_a_continued_recording_refuses_another_seed_and_takes_its_own(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["sysid", "--record", str(rec), "--strokes", "4", "--seed", "5"]) == 0
    assert json.loads((rec / "config.json").read_text())["config"]["seed"] == 5
    whole = (rec / "strokes.csv").read_text()
    (rec / "strokes.csv").write_text("".join(whole.splitlines(True)[:3]))  # 2 strokes of 4
    before = {p.name: p.read_bytes() for p in rec.iterdir()}
    for seed in ("0", "6"):
        code, err = _err(capsys, "sysid", "--record", str(rec), "--seed", seed)
        assert code == 2 and err.count("\n") == 1, err
        assert f"made with --seed 5, not --seed {seed}: give --seed 5 or none" in err
        assert {p.name: p.read_bytes() for p in rec.iterdir()} == before
    assert main(["sysid", "--record", str(rec), "--seed", "5"]) == 0  # the same: it goes on
    lines = (rec / "strokes.csv").read_text().splitlines(True)
    assert len(lines) == 5 and lines[:3] == whole.splitlines(True)[:3]


def test_a_new_recording_without_seed_records_seed_0(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["sysid", "--record", str(rec), "--strokes", "4"]) == 0
    assert json.loads((rec / "config.json").read_text())["config"]["seed"] == 0


def test_the_fit_simulates_the_build_the_strokes_were_made_on(tmp_path, capsys, monkeypatch):
    from onearm.robots.sim import sysid
    from onearm.robots.sim.params import GEOMETRY

    rec = tmp_path / "rec"
    assert main(["sysid", "--record", str(rec), "--strokes", "4", "--robot-config",
                 "straight"]) == 0
    assert json.loads((rec / "config.json").read_text())["sim_robot"]["geometry"][
        "arm_yaw_deg"] == 0.0
    builds, predict = set(), sysid.predict

    def spy(params, commands, *args, **kwargs):
        builds.add(tuple(params[k] for k in GEOMETRY))
        return predict(params, commands, *args, **kwargs)

    monkeypatch.setattr(sysid, "predict", spy)
    out = tmp_path / "fit.toml"
    assert main(["sysid", str(rec), "--fit", "tip_friction", "--evals", "8",
                 "--out", str(out)]) == 0
    assert builds == {(0.095, -0.03, 0.0, 0.07, 0.08)}  # every candidate, and the nominal
    fitted = load_robot_config(out)  # the written config gives that build
    assert fitted["arm_yaw_deg"] == 0.0
    assert "tip_friction" in tomllib.loads(out.read_text())["params"]
    # a robot config that says another build is refused, and so is a mix of builds
    capsys.readouterr()
    code, err = _err(capsys, "sysid", str(rec), "--robot-config", "yawed", "--fit",
                     "tip_friction", "--out", str(tmp_path / "f2.toml"))
    assert code == 2 and err.count("\n") == 1, err
    assert "[geometry] arm_yaw_deg = -15, but the strokes were made with arm_yaw_deg = 0" in err
    other = tmp_path / "other"
    other.mkdir()
    meta = json.loads((rec / "config.json").read_text())
    meta["sim_robot"]["geometry"]["arm_yaw_deg"] = -15.0
    (other / "config.json").write_text(json.dumps(meta))
    (other / "strokes.csv").write_bytes((rec / "strokes.csv").read_bytes())
    code, err = _err(capsys, "sysid", str(rec), "--held-out", str(other), "--fit",
                     "tip_friction", "--out", str(tmp_path / "f3.toml"))
    assert code == 2 and err.count("\n") == 1 and "made on different builds" in err, err
    assert "arm_yaw_deg 0 and -15" in err
    assert not (tmp_path / "f2.toml").exists() and not (tmp_path / "f3.toml").exists()
