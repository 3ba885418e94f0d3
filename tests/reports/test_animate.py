"""onearm animate: replays the recorded traces (never a re-simulation) to GIF and stills."""

import csv
import json
import shutil

import numpy as np
import pytest

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")

import onearm.cli.main as cli  # noqa: E402
from onearm.reports import animate as A  # noqa: E402
from onearm.reports import pose  # noqa: E402

COLUMNS = ["generation", "servo1_deg", "servo2_deg", "error_dx_cm", "error_heading_deg", "loss",
           "dx_cm", "true_dx_cm"]


@pytest.fixture(autouse=True)
def animate_command(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("onearm.cli.animate",))


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def sim_trace(n, x0=0.0, dx=0.01, reach=0.08):
    """A made-up simulator trace: the chassis slides dx, the tip dips to the ground."""
    s = np.linspace(0, 1, n)
    x = x0 + dx * s
    tip_z = 0.16 - 0.16 * np.sin(np.pi * s)
    return {"time_s": list(0.02 * (1 + np.arange(n))), "x_m": list(x), "y_m": [0.0] * n,
            "z_m": [0.033] * n, "yaw_deg": list(5 * s), "pitch_deg": [0.0] * n,
            "shoulder_deg": list(60 + 40 * s), "elbow_deg": list(90 + 50 * s),
            "shoulder_xyz_m": [[xi + 0.095, -0.03, 0.095] for xi in x],
            "elbow_xyz_m": [[xi + 0.16, -0.03, 0.12] for xi in x],
            "tip_xyz_m": [[xi + 0.16 + reach, -0.03, z] for xi, z in zip(x, tip_z)],
            "tip_contact": [bool(z < 0.0075) for z in tip_z],
            "phase": ["rest", "lower"] + ["sweep"] * (n - 4) + ["return", "settle"]}


def write_run(folder, gens=3, n_main=6, n_probe=4, robot="sim", trace=sim_trace):
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps(
        {"onearm_version": "0", "columns": COLUMNS, "config": {"robot": robot, "task": "crawl"}}))
    with open(folder / "generations.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for g in range(1, gens + 1):
            w.writerow([g, 80 + g, 130 + g, 1.0, 0.0, 1.0, 2.0 + g / 10, 1.5 + g / 10])
    with open(folder / "networks.jsonl", "w") as f:
        for g in range(1, gens + 1):
            strokes = [{"kind": "main", "angles_deg": [80 + g, 130 + g],
                        "trace": trace(n_main, x0=0.01 * g) if trace else None},
                       {"kind": "probe", "angles_deg": [85, 135],
                        "trace": trace(n_probe, x0=0.01 * g + 0.005) if trace else None}]
            strokes = [s for s in strokes if s["trace"] is not None]
            f.write(json.dumps({"generation": g, "strokes": strokes}) + "\n")
    return folder


def gif_frames(path):
    with PIL.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
        return frames


def test_gif_has_one_frame_per_trace_sample_and_stills(tmp_path, capsys):
    folder = write_run(tmp_path / "r")
    code, out, err = run(capsys, "animate", folder)
    assert code == 0, err
    gif = folder / "report" / "crawl.gif"
    assert "18 frames written" in out and len(gif_frames(gif)) == 3 * 6
    code, _, err = run(capsys, "animate", folder, "--probes", "--out", tmp_path / "p.gif",
                       "--fps", "10")
    assert code == 0, err
    assert len(gif_frames(tmp_path / "p.gif")) == 3 * (6 + 4)
    with PIL.open(tmp_path / "p.gif") as im:
        assert im.info["duration"] == 100
    code, _, err = run(capsys, "animate", folder, "--generations", "2-3", "--max-frames", "5",
                       "--out", tmp_path / "s.gif")
    assert code == 0, err
    assert len(gif_frames(tmp_path / "s.gif")) == 4  # 12 samples, every 3rd
    code, out, err = run(capsys, "animate", folder, "--frames", "1,3")
    assert code == 0, err
    png = (folder / "report" / "frames.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and "2 still frame(s)" in out
    assert not [p for p in (folder / "report").iterdir() if p.name.startswith(".")]  # no temps


def test_animation_follows_the_records(tmp_path):
    a = write_run(tmp_path / "a")
    b = tmp_path / "b"
    shutil.copytree(a, b)
    lines = (b / "networks.jsonl").read_text().splitlines()
    rec = json.loads(lines[1])  # generation 2: its arm reaches 5 cm further in the record
    rec["strokes"][0]["trace"] = sim_trace(6, x0=0.02, reach=0.13)
    lines[1] = json.dumps(rec)
    (b / "networks.jsonl").write_text("\n".join(lines) + "\n")
    fa, fb = (gif_frames(A.animate(d, generations="1-2").path) for d in (a, b))
    assert len(fa) == len(fb) == 12
    assert all(np.array_equal(x, y) for x, y in zip(fa[:6], fb[:6]))  # generation 1 unchanged
    assert all(not np.array_equal(x, y) for x, y in zip(fa[6:], fb[6:]))


def test_real_robot_trace_draws_the_arm_from_the_angles(tmp_path):
    def pi_trace(n, x0=0.0):
        return {k: v for k, v in sim_trace(n, x0).items()
                if k in ("time_s", "shoulder_deg", "elbow_deg", "phase")}

    folder = write_run(tmp_path / "pi", robot="pi", trace=pi_trace)
    run_ = A.load(folder)
    s = run_.strokes[0]
    assert not s.posed and np.allclose(s.chassis[:, :2], 0)
    # home pose (servo 60, 90): arm straight, 30 deg above horizontal, 15 cm long, in the
    # default build's arm plane, turned 15 deg to the right
    sh, _, tip, _ = pose.arm_points(np.array([[60.0, 90.0]]), pose.arm_geometry())
    d = tip[0] - sh[0]
    assert np.linalg.norm(d) == pytest.approx(0.15) and d[2] > 0
    assert np.degrees(np.arctan2(d[2], np.hypot(d[0], d[1]))) == pytest.approx(30)
    assert np.degrees(np.arctan2(d[1], d[0])) == pytest.approx(-15)
    w = A.animate(folder, out=tmp_path / "pi.gif")
    assert len(gif_frames(w.path)) == 18


@pytest.mark.parametrize("argv, message", [
    (["--generations", "2,9"], "generation(s) 9 are not in the run (it has generations 1..3)"),
    (["--frames", "7"], "generation(s) 7 are not in the run"),
    (["--generations", "x"], "give all, or numbers like 1,20,56"),
    (["--out", "movie.avi"], "unknown extension '.avi'"),
    (["--frames", "1", "--out", "f.gif"], "unknown extension '.gif'"),
    (["--fps", "0"], "fps 0"),
])
def test_bad_input_is_one_line(tmp_path, capsys, monkeypatch, argv, message):
    folder = write_run(tmp_path / "r")
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "animate", folder, *argv)
    assert code == 2 and message in err and err.count("\n") == 1


def test_not_a_run_and_runs_without_traces(tmp_path, capsys):
    code, _, err = run(capsys, "animate", tmp_path)
    assert code == 2 and "not an onearm run" in err
    code, _, _ = run(capsys, "train", "--robot", "kinematic", "--task", "target", "--quiet",
                     "--max-generations", "3", "--out", tmp_path / "k")
    code, _, err = run(capsys, "animate", tmp_path / "k")
    assert code == 2 and "kinematic robot records no motion" in err and "--robot sim" in err
    no_traces = write_run(tmp_path / "n", trace=None)
    code, _, err = run(capsys, "animate", no_traces, "--frames")
    assert code == 2 and "no motion traces" in err


def test_mp4_needs_ffmpeg(tmp_path, capsys, monkeypatch):
    folder = write_run(tmp_path / "r")
    monkeypatch.setattr(A, "_ffmpeg", lambda: None)
    code, _, err = run(capsys, "animate", folder, "--out", tmp_path / "m.mp4")
    assert code == 2 and "MP4 needs ffmpeg" in err and not (tmp_path / "m.mp4").exists()


def test_sim_run_replayed(tmp_path, capsys):
    pytest.importorskip("mujoco")
    code, _, err = run(capsys, "train", "--task", "crawl", "--max-generations", "2", "--quiet",
                       "--tolerance", "0.0001", "--explore", "0",  # starts at the origin
                       "--out", tmp_path / "c")
    assert code in (0, 3), err
    run_ = A.load(tmp_path / "c")
    mains = A.select(run_, [1, 2], probes=False)
    assert len(mains) == 2 and all(s.posed and s.n > 10 for s in mains)
    # the drawn geometry agrees with the simulator's traced arm at rest
    s = mains[0]
    sh, el, tip, _ = pose.arm_points(s.servo_deg[:1], pose.arm_geometry())
    off = s.chassis[0] - [0, 0, 0.033]
    assert np.allclose(tip[0] + off, s.tip[0], atol=0.004)
    code, out, err = run(capsys, "animate", tmp_path / "c", "--max-frames", "40")
    assert code == 0, err
    assert len(gif_frames(tmp_path / "c" / "report" / "crawl.gif")) == len(A.plan(mains, 40))
    code, _, err = run(capsys, "animate", tmp_path / "c", "--frames", "1,2")
    assert code == 0 and (tmp_path / "c" / "report" / "frames.png").exists()


def test_help(capsys):
    with pytest.raises(SystemExit):
        cli.main(["animate", "--help"])
    assert "--generations" in capsys.readouterr().out


def test_mp4_when_an_ffmpeg_is_there(tmp_path):
    if A._ffmpeg() is None:
        pytest.skip("no ffmpeg on the PATH and no imageio-ffmpeg")
    w = A.animate(write_run(tmp_path / "r"), out=tmp_path / "m.mp4")
    assert w.frames == 18 and w.path.read_bytes()[4:8] == b"ftyp"
