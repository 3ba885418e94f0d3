"""scripts/run: run folders of their own, one set-up per machine."""

import os
import shutil
import subprocess
import sys

from clitools import ROOT, one_line, run


# -- run folders -------------------------------------------------------------------------
def test_default_run_folders_never_collide(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("time.strftime", lambda fmt, *a: "20260101-000000")
    from onearm.cli.main import _default_out
    from onearm.config import RunConfig

    a, b = _default_out(RunConfig()), _default_out(RunConfig())
    assert a != b and a.is_dir() and b.is_dir() and str(os.getpid()) in a.name


def test_a_refused_run_leaves_no_default_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "train", "--robot", "pi", "--task", "crawl")
    assert code == 2 and one_line(err)
    assert not (tmp_path / "runs").exists()


def test_scripts_run_uses_a_folder_of_its_own():
    text = (ROOT / "scripts" / "run").read_text()
    assert "mkdir \"$out\"" in text and "$$" in text


# -- scripts/run installs what a command needs ----------------------------------------------
def _script(path, text):
    """An executable shell script at ``path``."""
    path.write_text(text)
    path.chmod(0o755)


def _fake_venv(tmp_path):
    """A stand-in environment: pip and onearm log their calls; python runs the rest (the
    stamp check of scripts/_venv.sh) with this interpreter."""
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    log = tmp_path / "log"
    _script(venv / "bin" / "python",
            "#!/bin/sh\n"
            f"if [ \"$1\" = -m ]; then echo python \"$@\" >> {log}; exit 0; fi\n"
            f"exec {sys.executable} \"$@\"\n")
    _script(venv / "bin" / "onearm", f"#!/bin/sh\necho onearm \"$@\" >> {log}\n")
    return venv, log


def _stand_in_venv(tmp_path, onearm):
    """An environment whose python does nothing and whose onearm is the script ``onearm``."""
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    _script(venv / "bin" / "python", "#!/bin/sh\nexit 0\n")
    _script(venv / "bin" / "onearm", onearm)
    return venv


def _copy_of_the_repo(tmp_path):
    """scripts/ and pyproject.toml copied into tmp_path/repo, to be changed by the test."""
    repo = tmp_path / "repo"
    shutil.copytree(ROOT / "scripts", repo / "scripts")
    shutil.copy(ROOT / "pyproject.toml", repo / "pyproject.toml")
    return repo


def _installs(log):
    """The extras of each pip install logged, as sets."""
    lines = log.read_text().splitlines() if log.exists() else []
    return [set(l.rsplit("[", 1)[1].rstrip("]").split(",")) for l in lines
            if l.startswith("python -m pip install")]


def _run_script(venv, argv, model, repo=ROOT):
    env = {**os.environ, "ONEARM_VENV": str(venv), "ONEARM_DEVICE_MODEL": str(model)}
    p = subprocess.run(["bash", str(repo / "scripts" / "run"), *argv], env=env,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return p.stderr


#: Commands a desktop user switches between: after the first, none installs anything.
DESKTOP_COMMANDS = [["train", "--help"], ["serve", "--help"], ["sweep", "--help"],
                    ["study-report", "--help"], ["check"], ["animate", "--help"],
                    ["train", "--robot", "pi", "--emulate", "--help"], ["sysid", "--help"]]


def test_a_desktop_installs_its_set_once_whatever_the_command(tmp_path):
    venv, log = _fake_venv(tmp_path)
    no_pi = tmp_path / "no-device-tree-model"
    for k, argv in enumerate(DESKTOP_COMMANDS + DESKTOP_COMMANDS[:2]):
        err = _run_script(venv, argv, no_pi)
        assert ("installing" in err) == (k == 0), (argv, err)
        assert log.read_text().splitlines()[-1] == "onearm " + " ".join(argv)
    assert _installs(log) == [{"desktop"}]
    # Ray is large: only for --ray, once, keeping what was there
    for first in (True, False):
        err = _run_script(venv, ["sweep", "--ray", "auto", "--out", "s"], no_pi)
        assert ("installing" in err) == first
    assert _installs(log) == [{"desktop"}, {"desktop", "ray"}]


def test_a_pi_installs_the_pis_set_and_no_simulator(tmp_path):
    venv, log = _fake_venv(tmp_path)
    model = tmp_path / "model"
    model.write_bytes(b"Raspberry Pi 4 Model B Rev 1.4\x00")
    for k, argv in enumerate([["check"], ["serve", "--help"], ["calibrate", "--help"],
                              ["train", "--robot", "pi", "--robot-config", "pi.toml"],
                              ["report", "runs/x"]]):
        assert ("installing" in _run_script(venv, argv, model)) == (k == 0), argv
    assert _installs(log) == [{"pi", "plots", "serve"}]
    # a command that needs more on the Pi adds it, once
    _run_script(venv, ["sweep", "--help"], model)
    _run_script(venv, ["check"], model)
    assert _installs(log)[1:] == [{"pi", "plots", "serve", "study"}]


def test_robot_pi_without_emulate_on_a_fresh_desktop_installs_the_pis_set(tmp_path):
    venv, log = _fake_venv(tmp_path)
    _run_script(venv, ["train", "--robot", "pi", "--robot-config", "pi.toml"], tmp_path / "no")
    assert _installs(log) == [{"pi", "plots", "serve"}]
    _run_script(venv, ["train", "--robot", "sim", "--help"], tmp_path / "no")
    assert _installs(log)[1] == {"pi", "plots", "serve", "desktop"}


def test_a_changed_pyproject_installs_once_more(tmp_path):
    repo = _copy_of_the_repo(tmp_path)
    venv, log = _fake_venv(tmp_path)
    for _ in range(2):
        _run_script(venv, ["train", "--help"], tmp_path / "no", repo)
    with open(repo / "pyproject.toml", "a") as f:
        f.write("# changed\n")
    for _ in range(2):
        _run_script(venv, ["serve", "--help"], tmp_path / "no", repo)
    assert _installs(log) == [{"desktop"}, {"desktop"}]


def _packages(extras, names):
    import re

    out, todo, seen = set(), list(names), set()
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        for req in extras[n]:
            m = re.fullmatch(r"onearm\[(.*)\]", req)
            if m:
                todo += m.group(1).split(",")
            else:
                out.add(re.split(r"[<>=\[ ]", req)[0])
    return out


def test_the_desktop_set_brings_what_its_commands_need():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    desktop = _packages(extras, ["desktop"])
    for extra in ("sim", "plots", "serve", "study", "pi", "baselines"):
        assert _packages(extras, [extra]) <= desktop, extra
    assert "pandas" in desktop  # bench/readings.py, the command behind STUDIES.md
    assert "ray" not in desktop
    assert "mujoco" not in _packages(extras, ["pi", "plots", "serve"])


def test_ctrl_c_in_the_report_step_of_the_main_job_says_what_to_do(tmp_path):
    repo = _copy_of_the_repo(tmp_path)
    venv = _stand_in_venv(tmp_path,  # train makes the run; report is stopped
                          "#!/bin/sh\n"
                          "if [ \"$1\" = train ]; then touch \"$7/config.json\"; exit 0; fi\n"
                          "if [ \"$1\" = report ]; then exit 130; fi\n"
                          "if [ \"$1\" = animate ]; then exit 2; fi\n")
    env = {**os.environ, "ONEARM_VENV": str(venv)}
    p = subprocess.run(["bash", str(repo / "scripts" / "run")], env=env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 130 and "DIR" not in p.stderr
    (venv / "bin" / "onearm").write_text(
        "#!/bin/sh\n"
        "if [ \"$1\" = train ]; then touch \"$7/config.json\"; exit 0; fi\n"
        "if [ \"$1\" = animate ]; then exit 2; fi\n")
    p = subprocess.run(["bash", str(repo / "scripts" / "run")], env=env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "'onearm animate runs/crawl-" in p.stderr
    assert "make it again with .venv/bin/onearm animate runs/crawl-" in p.stderr


def test_two_main_jobs_started_together_each_report_their_own_run(tmp_path):
    repo = _copy_of_the_repo(tmp_path)
    venv = _stand_in_venv(
        tmp_path,  # train makes the run's config.json, every call is logged
        "#!/bin/sh\n"
        f"echo \"$PPID $*\" >> {tmp_path}/log\n"
        "if [ \"$1\" = train ]; then while [ $# -gt 0 ]; do\n"
        "  if [ \"$1\" = --out ]; then touch \"$2/config.json\"; fi; shift; done; exit 3; fi\n")
    env = {**os.environ, "ONEARM_VENV": str(venv)}
    procs = [subprocess.Popen(["bash", str(repo / "scripts" / "run")], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    assert [p.wait(timeout=120) for p in procs] == [3, 3]
    calls = [l.split() for l in (tmp_path / "log").read_text().splitlines()]
    trains = {c[0]: c[c.index("--out") + 1] for c in calls if c[1] == "train"}
    assert len(set(trains.values())) == 2
    for pid, cmd, folder, *_ in calls:
        if cmd in ("report", "animate"):
            assert folder == trains[pid]  # the folder its own train made
    by_folder = {f: [c[1] for c in calls if len(c) > 2 and c[2] == f] for f in trains.values()}
    assert all(v == ["report", "animate", "animate"] for v in by_folder.values()), by_folder
