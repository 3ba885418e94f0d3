"""A sim run records the robot it ran on (config.json's sim_robot), and resumes on no other."""

import json

import pytest

from clitools import ROOT, one_line, rows, run

pytest.importorskip("mujoco")

# the learner before the root search, so that a run goes on past its first generations
SIM = ["train", "--robot", "sim", "--task", "crawl", "--no-root-search", "--explore", "0",
       "--seed", "2", "--quiet"]


def folder_bytes(d):
    """Every file of a run folder and its bytes."""
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file()}


def meta(d):
    return json.loads((d / "config.json").read_text())


def drop_record(d, **config):
    """config.json as a run made before runs recorded their robot wrote it."""
    m = meta(d)
    del m["sim_robot"]
    m["config"].update(config)
    (d / "config.json").write_text(json.dumps(m, indent=2) + "\n")


def test_a_sim_run_records_its_build_and_the_values_its_robot_config_sets(tmp_path, capsys):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[geometry]\narm_yaw_deg = -10\n\n[params]\ntip_friction = 0.9\n"
                   "imu_misalign_deg = [1, 0, 0]\n")
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--robot-config", str(cfg),
               "--out", str(d))[0] == 3
    m = meta(d)
    assert list(m) == ["onearm_version", "columns", "config", "sim_robot"]
    assert m["config"]["robot_config"] == str(cfg)
    assert m["sim_robot"] == {
        "geometry": {"arm_x_m": 0.095, "arm_y_m": -0.03, "arm_yaw_deg": -10.0,
                     "upper_arm_m": 0.07, "forearm_m": 0.08},
        "params": {"tip_friction": 0.9, "imu_misalign_deg": [1.0, 0.0, 0.0]}}
    d = tmp_path / "b"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(d))[0] == 3
    assert meta(d)["sim_robot"] == {"geometry": {
        "arm_x_m": 0.095, "arm_y_m": -0.03, "arm_yaw_deg": -15.0, "upper_arm_m": 0.07,
        "forearm_m": 0.08}, "params": {}}


def test_a_variant_run_records_the_distributions_its_robot_config_sets(tmp_path, capsys):
    cfg = tmp_path / "mine.toml"
    cfg.write_text('[distributions]\ntip_friction = { dist = "uniform", low = 1, high = 1.1 }\n')
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--robot-config", str(cfg),
               "--variant", "3", "--out", str(d))[0] == 3
    assert meta(d)["sim_robot"]["distributions"] == {
        "tip_friction": {"dist": "uniform", "low": 1, "high": 1.1}}
    cfg.write_text('[distributions]\ntip_friction = { dist = "uniform", low = 1, high = 1.2 }\n')
    before = folder_bytes(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 2 and one_line(err), err
    assert "distribution of tip_friction recorded" in err
    assert folder_bytes(d) == before


def test_kinematic_and_real_pi_runs_record_no_robot(tmp_path, capsys):
    from onearm.config import RunConfig
    from onearm.factory import robot_meta

    d = tmp_path / "k"
    assert run(capsys, "train", "--max-generations", "1", "--quiet", "--out", str(d))[0] == 3
    assert list(meta(d)) == ["onearm_version", "columns", "config"]
    assert robot_meta(RunConfig(robot="pi", robot_config="my-pi.toml", task="crawl")) == {}


EMULATED = ["train", "--robot", "pi", "--emulate", "--task", "crawl", "--no-root-search",
            "--explore", "2", "--quiet"]


def test_an_emulated_pi_run_records_the_default_build_and_resumes_on_no_other(tmp_path,
                                                                              capsys):
    from onearm.robots.sim.params import robot_record

    d = tmp_path / "p"
    assert run(capsys, *EMULATED, "--max-generations", "1", "--out", str(d))[0] == 3
    m = meta(d)
    assert list(m) == ["onearm_version", "columns", "config", "sim_robot"]
    assert m["sim_robot"] == robot_record(None) and m["sim_robot"]["params"] == {}
    assert m["sim_robot"]["geometry"]["arm_yaw_deg"] == -15.0
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2",
                       "--robot-config", "straight")
    assert code == 2 and one_line(err) and "is a pi run" in err, err
    m["sim_robot"]["geometry"]["arm_yaw_deg"] = 0.0  # as if made on the old default
    (d / "config.json").write_text(json.dumps(m, indent=2) + "\n")
    before = folder_bytes(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 2 and one_line(err), err
    assert (f"--resume {d}: made on another robot than the default build the emulated Pi "
            "runs on gives now: arm_yaw_deg recorded 0, now -15") in err
    assert err.rstrip().endswith("start a new run")
    assert folder_bytes(d) == before
    drop_record(d)  # made before runs recorded it: a warning, and it resumes
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 3, err
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1 and "does not record the build" in warning[0]
    assert "the emulated Pi runs on the default build alone" in warning[0]
    assert len(rows(d)) == 2


@pytest.mark.parametrize("edit", ["[params]\ntip_friction = 1.0\n",
                                  "[params]\ntip_friction = 0.9\nsupply_voltage_v = 4.6\n",
                                  "[geometry]\narm_yaw_deg = 0\n[params]\ntip_friction = 0.9\n",
                                  ""])
def test_resume_with_an_edited_robot_config_is_refused_and_writes_nothing(tmp_path, capsys,
                                                                          edit):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[params]\ntip_friction = 0.9\n")
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "2", "--robot-config", str(cfg),
               "--out", str(d))[0] == 3
    (d / "result.json").unlink()  # interrupted after its last generation: resume repairs
    with open(d / "networks.jsonl", "a") as f:  # and a torn line it would cut
        f.write('{"generation": 3')
    before = folder_bytes(d)
    cfg.write_text(edit)
    for extra in ([], ["--max-generations", "4"]):
        code, out, err = run(capsys, "train", "--resume", str(d), *extra)
        assert code == 2 and one_line(err) and out == "", err
        assert f"restore {cfg} as it was, or start a new run" in err
        field = {"[params]\ntip_friction = 1.0\n": "tip_friction recorded 0.9, now 1",
                 "": "tip_friction recorded 0.9, now unset"}.get(
            edit, "recorded -15, now 0" if "arm_yaw" in edit else "supply_voltage_v recorded "
            "unset, now 4.6")
        assert field in err, err
        assert folder_bytes(d) == before
    cfg.write_text("[params]\ntip_friction = 0.9\n")  # restored: it resumes
    assert run(capsys, "train", "--resume", str(d), "--max-generations", "3")[0] == 3
    assert len(rows(d)) == 3


def test_a_changed_default_build_under_a_recorded_run_is_refused(tmp_path, capsys):
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(d))[0] == 3
    m = meta(d)
    m["sim_robot"]["geometry"]["arm_yaw_deg"] = 0.0  # as if made on the old default
    (d / "config.json").write_text(json.dumps(m, indent=2) + "\n")
    before = folder_bytes(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 2 and one_line(err), err
    assert "the default build" in err and "arm_yaw_deg recorded 0, now -15" in err
    assert folder_bytes(d) == before
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2",
                       "--robot-config", "yawed_left")
    assert code == 2 and one_line(err) and "--robot-config yawed_left" in err, err
    assert folder_bytes(d) == before
    # the shipped build of that geometry, named: the run goes on, its name saved
    assert run(capsys, "train", "--resume", str(d), "--max-generations", "2",
               "--robot-config", "straight")[0] == 3
    assert meta(d)["config"]["robot_config"] == "straight" and len(rows(d)) == 2


def test_a_damaged_record_is_refused(tmp_path, capsys):
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(d))[0] == 3
    m = meta(d)
    m["sim_robot"] = {"geometry": [0]}
    (d / "config.json").write_text(json.dumps(m, indent=2) + "\n")
    before = folder_bytes(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 2 and one_line(err) and "is not a record of a robot" in err, err
    assert folder_bytes(d) == before


def test_an_old_run_without_the_record_warns_and_resumes(tmp_path, capsys):
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(d))[0] == 3
    drop_record(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 3
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1 and "does not record the build" in warning[0]
    assert "2026-12-17" in warning[0] and "--robot-config straight" in warning[0]
    assert len(rows(d)) == 2 and "sim_robot" not in meta(d)
    # a robot config that sets the yaw says which build the run is on: no warning
    d = tmp_path / "b"
    assert run(capsys, *SIM, "--max-generations", "1", "--robot-config", "yawed",
               "--out", str(d))[0] == 3
    drop_record(d)
    code, _, err = run(capsys, "train", "--resume", str(d), "--max-generations", "2")
    assert code == 3 and "warning" not in err, err


def test_an_old_straight_run_resumed_with_robot_config_straight_is_a_straight_run(
        tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run(capsys, *SIM, "--max-generations", "2", "--robot-config", "straight",
               "--out", str(a))[0] == 3
    drop_record(a, robot_config=None)  # made on the default build before 2026-12-17
    code, _, err = run(capsys, "train", "--resume", str(a), "--max-generations", "4",
                       "--robot-config", "straight")
    assert code == 3 and "warning" not in err, err
    assert run(capsys, *SIM, "--max-generations", "4", "--robot-config", "straight",
               "--out", str(b))[0] == 3
    assert rows(a) == rows(b)
    assert (a / "networks.jsonl").read_bytes() == (b / "networks.jsonl").read_bytes()
    assert meta(a) == meta(b)  # the robot config and the record saved: it resumes as b


def test_resume_takes_no_settings_but_the_robot_config_and_when_it_ends(tmp_path, capsys):
    d = tmp_path / "a"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(d))[0] == 3
    code, _, err = run(capsys, "train", "--resume", str(d), "--variant", "2")
    assert code == 2 and one_line(err) and "--robot-config" in err, err


def test_an_unfinished_recording_goes_on_only_on_its_robot(tmp_path, capsys):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[params]\ntip_friction = 0.9\n")
    d = tmp_path / "rec"
    assert run(capsys, "sysid", "--record", str(d), "--strokes", "4", "--robot-config",
               str(cfg))[0] == 0
    m = meta(d)
    assert list(m)[-1] == "sim_robot" and m["sim_robot"]["params"] == {"tip_friction": 0.9}
    text = (d / "strokes.csv").read_text()
    (d / "strokes.csv").write_text("".join(text.splitlines(True)[:3]))  # 2 strokes of 4
    cfg.write_text("[params]\ntip_friction = 1.1\n")
    before = folder_bytes(d)
    code, _, err = run(capsys, "sysid", "--record", str(d))
    assert code == 2 and one_line(err) and "tip_friction recorded 0.9, now 1.1" in err, err
    assert "record in a new folder" in err and folder_bytes(d) == before
    cfg.write_text("[params]\ntip_friction = 0.9\n")
    assert run(capsys, "sysid", "--record", str(d))[0] == 0
    lines = (d / "strokes.csv").read_text().splitlines(True)
    assert len(lines) == 5 and lines[:3] == text.splitlines(True)[:3]


def test_a_sim_reach_records_its_robot(tmp_path, capsys):
    c = tmp_path / "c"
    assert run(capsys, *SIM, "--max-generations", "1", "--robot-config", "straight",
               "--out", str(c))[0] == 3
    run(capsys, "reach", "--goal", "8", "0", "--crawl", str(c), "--max-strokes", "1",
        "--robot-config", "straight", "--out", str(tmp_path / "g"))
    m = meta(tmp_path / "g")
    assert list(m)[-1] == "sim_robot" and m["sim_robot"]["geometry"]["arm_yaw_deg"] == 0.0


def test_reach_refuses_runs_made_on_another_robot_than_it_drives(tmp_path, capsys):
    c, g = tmp_path / "c", tmp_path / "g"
    assert run(capsys, *SIM, "--max-generations", "1", "--out", str(c))[0] == 3
    reach = ["reach", "--goal", "8", "0", "--crawl", str(c), "--max-strokes", "1",
             "--out", str(g)]
    code, out, err = run(capsys, *reach, "--robot-config", "straight")
    assert code == 2 and one_line(err) and out == "", err
    assert (f"--crawl {c}: made on another robot than --robot-config straight gives now: "
            "arm_yaw_deg recorded -15, now 0 (config.json's sim_robot): give the robot "
            "config it was made on, or train a crawl run on this robot") in err
    assert not g.exists()
    code, out, err = run(capsys, *reach, "--robot", "pi", "--emulate")
    assert code == 2 and one_line(err) and out == "", err
    assert (f"--crawl {c}: made on --robot sim, and reach drives --robot pi --emulate: "
            "train a crawl run on this robot, or reach with --robot sim") in err
    assert not g.exists()
    v = tmp_path / "v"
    assert run(capsys, *SIM, "--max-generations", "1", "--variant", "3", "--out", str(v))[0] == 3
    code, out, err = run(capsys, "reach", "--goal", "8", "0", "--crawl", str(v),
                         "--out", str(g))
    assert code == 2 and one_line(err) and out == "", err
    assert err.rstrip().endswith(f"--crawl {v}: made on --robot sim --variant 3, and reach "
                                 "drives --robot sim: train a crawl run on this robot"), err
    code, _, err = run(capsys, *reach, "--turn", str(c))  # a crawl run as the turn run
    assert code == 2 and one_line(err) and "--task turn" in err, err
    # made before runs recorded their robot: a warning, and the reach goes on
    drop_record(c)
    code, _, err = run(capsys, *reach, "--robot-config", "straight")
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1 and f"--crawl {c}: its config.json does not record" in warning[0]
    assert "made on --robot-config straight, which reach drives" in warning[0]
    assert (g / "config.json").is_file(), err


def test_docs_say_what_config_json_records_of_the_robot():
    text = (ROOT / "README.md").read_text()
    assert "sim_robot" in text and "--robot-config straight" in text
