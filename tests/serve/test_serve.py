"""onearm serve without a browser: run states from the records, the incremental reader,
the HTTP API's refusals (paths out of the runs folder, symlinks, malformed requests, the
token), server-sent events, Stop and Resume of real training processes, bad input."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="needs the serve extra: pip install 'onearm[serve]'")
pytest.importorskip("uvicorn", reason="needs the serve extra: pip install 'onearm[serve]'")
httpx = pytest.importorskip("httpx", reason="needs httpx (the test extra)")

from servetools import (  # noqa: E402
    TOKEN,
    Replay,
    end,
    make_run,
    start_long,
    wait_for,
)

from onearm.cli.main import main  # noqa: E402
from onearm.cli.serve import bind  # noqa: E402
from onearm.config import load_json_config  # noqa: E402
from onearm.errors import HardwareError  # noqa: E402
from onearm.records import RunLog, lock_holder, mark_stopped, read_rows  # noqa: E402
from onearm.reports.records import LineTooLong, Tail  # noqa: E402
from onearm.serve.state import RunList, RunWatch, run_state  # noqa: E402


def tree(root: Path) -> dict[str, tuple]:
    """Every file under root with its size, mtime and bytes (to show nothing changed)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(root.rglob("*")) if p.is_file() and not p.is_symlink()}


# -- states --------------------------------------------------------------------------------------
def test_states_come_from_the_records(tmp_path, finished):
    root = tmp_path / "runs"
    root.mkdir()
    conv = make_run(root / "conv", generations=200)
    notc = make_run(root / "notc", generations=3)
    assert run_state(conv)[0] == "converged" and run_state(notc)[0] == "not_converged"
    rep = Replay(finished, root / "going")
    rep.step(2)
    assert run_state(root / "going") == ("running", f"process {os.getpid()}")
    assert lock_holder(root / "going") == os.getpid()
    rep.close()
    assert run_state(root / "going")[0] == "stopped"  # killed: no marker, resumable
    mark_stopped(root / "going", "hardware_fault", "IMU lost")
    assert run_state(root / "going") == ("hardware_fault", "IMU lost")
    mark_stopped(root / "going", "stopped", "stopped by Ctrl-C")
    assert run_state(root / "going")[0] == "stopped"
    (root / "junk").mkdir()  # not a run: not listed
    assert {r["name"]: r["state"] for r in RunList(root).runs()} == {
        "conv": "converged", "notc": "not_converged", "going": "stopped"}


def test_a_pid_in_the_lock_file_counts_only_if_it_holds_the_lock(tmp_path, finished):
    rep = Replay(finished, tmp_path / "r")
    lock = tmp_path / "r" / ".lock"
    assert lock.read_text().strip() == str(os.getpid())
    rep.close()
    assert lock_holder(tmp_path / "r") is None  # pid still written, lock released
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        from onearm.records import lock_run

        held = lock_run(tmp_path / "r")
        lock.write_text(f"{other.pid}\n")  # a forged pid: that process holds no lock
        assert lock_holder(tmp_path / "r") is None
        held.close()
    finally:
        other.kill()
        other.wait(timeout=30)


def test_resume_removes_the_stop_marker(tmp_path, finished):
    rep = Replay(finished, tmp_path / "r")
    rep.step(3)
    rep.close()
    mark_stopped(tmp_path / "r", "hardware_fault", "bus error")
    assert json.loads((tmp_path / "r" / "stop.json").read_text())["generations"] == 3
    log, info = RunLog.resume(tmp_path / "r", load_json_config)
    assert info.completed == 3 and not (tmp_path / "r" / "stop.json").exists()
    log.close()


def test_a_hardware_fault_leaves_a_marker_and_exit_4(tmp_path, monkeypatch, capsys):
    import onearm.cli.main as cli

    def faulty(config, run_dir, **kw):
        log = RunLog.create(run_dir, config, ["generation", "servo1_deg", "servo2_deg", "loss"])
        log.close()
        raise HardwareError("MPU6050 not answering on I2C bus 1 after 3 retries")

    monkeypatch.setattr(cli, "train", faulty)
    assert main(["train", "--out", str(tmp_path / "hw"), "--quiet"]) == 4
    assert run_state(tmp_path / "hw") == ("hardware_fault",
                                          "MPU6050 not answering on I2C bus 1 after 3 retries")
    assert "MPU6050" in capsys.readouterr().err


# -- the incremental reader ----------------------------------------------------------------------
def test_tail_reads_only_new_complete_lines_and_restarts_on_a_new_file(tmp_path):
    p = tmp_path / "f"
    t = Tail(p)
    assert t.read() == ([], False, False)
    p.write_bytes(b"a,1\nb,2\nc,")
    assert t.read() == ([b"a,1", b"b,2"], False, False)
    assert t.read() == ([], False, False)
    with open(p, "ab") as f:
        f.write(b"3\nd,4\n")
    assert t.read() == ([b"c,3", b"d,4"], False, False)
    with open(p, "ab") as f:
        f.write(b"x" * 200_000 + b"\n" + b"last\n" + b"torn")
    assert t.read(keep_last_only=True) == ([b"last"], False, False)
    tmp = tmp_path / "g"
    tmp.write_bytes(b"new\n")
    os.replace(tmp, p)  # how a resume repairs the records
    assert t.read() == ([b"new"], True, False)


def test_tail_reads_a_chunk_at_a_time_through_its_opener(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"ab\ncd\nef\n" + b"x" * 9 + b"\n")
    opened = []
    t = Tail(p, opener=lambda: opened.append(1) or open(p, "rb"), chunk_bytes=8)
    assert t.read() == ([b"ab", b"cd"], False, True)  # 8 bytes: "ab\ncd\nef"
    assert t.read() == ([b"ef"], False, True)
    with pytest.raises(LineTooLong, match="over 8 bytes"):
        t.read()  # 8 bytes of x without a newline
    assert len(opened) == 3


def test_watch_sends_rows_once_and_skips_a_torn_line(tmp_path, finished):
    rep = Replay(finished, tmp_path / "r")
    w = RunWatch(tmp_path / "r")
    first = w.poll()
    assert first["reset"] and first["rows"] == [] and first["state"] == "running"
    assert w.poll() is None  # nothing changed
    rep.step(2)
    ch = w.poll()
    assert [r[0] for r in ch["rows"]] == ["1", "2"] and ch["stroke"]["generation"] == 2
    assert ch["table"]["rows"][-1][0] == "2"
    rep.step(2)  # soon after: the rows come at once, the stroke (throttled) soon after
    assert [r[0] for r in w.poll()["rows"]] == ["3", "4"]
    wait_for(lambda: w.poll() is not None and w.stroke["generation"] == 4, timeout=5,
             what="the last stroke")
    with open(tmp_path / "r" / "generations.csv", "a") as f:
        f.write("5,41.2")  # torn mid-line
    ch = w.poll()
    assert ch["rows"] == [] and w.snapshot()["generations"] == 4
    rep.close()


# -- the HTTP API ----------------------------------------------------------------------------------
def test_run_list_and_snapshot(client):
    runs = client.get("/api/runs").json()["runs"]
    assert [(r["name"], r["state"], r["generations"]) for r in runs] == [
        ("done", "not_converged", 12)]
    snap = client.get("/api/run", params={"run": "done"}).json()
    assert snap["ready"] and len(snap["rows"]) == 12
    assert snap["table"]["head"][:3] == ["Generation", "Servo 1 (°)", "Servo 2 (°)"]
    assert [r[0] for r in snap["table"]["rows"]] == ["1", "2", "3", "4", "5", "10", "12"]
    page = client.get("/")
    assert page.status_code == 200 and "/static/app.js" in page.text
    assert client.get("/static/app.js").status_code == 200


@pytest.mark.parametrize("name", ["..", "../done", "/etc", "done/../done", "%2e%2e", ".",
                                  "a/b", "", "done\x00", "~root", "-x" * 300])
def test_names_outside_the_runs_folder_are_refused(client, name):
    for url in ("/api/run", "/api/events", "/api/file"):
        r = client.get(url, params={"run": name, "name": "errors.png"})
        assert r.status_code in (400, 404), (url, name)
        assert "error" in r.json()


def test_raw_traversal_urls_get_no_file(client, runs):
    (runs.parent / "secret.txt").write_text("TOP-SECRET-BYTES")
    for raw in ("/static/../../secret.txt", "/static/%2e%2e/%2e%2e/secret.txt",
                "/static/..%2f..%2fsecret.txt", "/api/file?run=done&name=../../secret.txt",
                "/api/file?run=done&name=/etc/passwd", "/api/file?run=done&name=config.json"):
        r = client.get(raw)
        assert r.status_code in (400, 404), raw
        assert b"TOP-SECRET" not in r.content


def test_symlinks_out_of_the_runs_folder_are_refused(client, runs, tmp_path):
    outside = tmp_path / "elsewhere"
    shutil.copytree(runs / "done", outside)
    (runs / "link").symlink_to(outside)
    (runs / "inner").symlink_to(runs / "done")  # a link that stays inside: served
    listed = [r["name"] for r in client.get("/api/runs").json()["runs"]]
    assert "link" not in listed and "inner" in listed
    assert client.get("/api/run", params={"run": "link"}).status_code == 400
    assert client.get("/api/events", params={"run": "link"}).status_code == 400
    assert client.get("/api/run", params={"run": "inner"}).status_code == 200
    (outside / "report").mkdir(exist_ok=True)
    (outside / "report" / "errors.png").write_bytes(b"\x89PNG NOT-TO-BE-SERVED")
    (runs / "done" / "report").mkdir(exist_ok=True)
    (runs / "done" / "report" / "errors.png").symlink_to(outside / "report" / "errors.png")
    r = client.get("/api/file", params={"run": "done", "name": "errors.png"})
    assert r.status_code == 403 and b"NOT-TO-BE-SERVED" not in r.content


def test_report_files_are_served_once_made(client, runs):
    assert client.get("/api/file", params={"run": "done", "name": "errors.png"}).status_code == 404
    (runs / "done" / "report").mkdir()
    (runs / "done" / "report" / "errors.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    r = client.get("/api/file", params={"run": "done", "name": "errors.png"})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert [f["name"] for f in client.get("/api/run", params={"run": "done"}).json()["report"]] \
        == ["errors.png"]


def test_malformed_requests_get_a_4xx_json_never_a_traceback(client):
    cases = [
        client.get("/nowhere"), client.get("/api/run"), client.delete("/api/runs"),
        client.post("/api/stop", content=b"{not json", headers={"content-type": "application/json",
                                                                "x-onearm-token": TOKEN}),
        client.post("/api/stop", content=b"[1, 2]", headers={"content-type": "application/json",
                                                             "x-onearm-token": TOKEN}),
        client.post("/api/stop", content=b"\xff\xfe=\x00", headers={"x-onearm-token": TOKEN}),
        client.post("/api/stop", content=b"run=done&&&=", headers={"x-onearm-token": TOKEN}),
        client.post("/api/stop", content=b"x" * 100_000, headers={"x-onearm-token": TOKEN}),
        client.post("/api/stop", data={"token": TOKEN}),  # no run
        client.post("/api/stop", json={"run": 5, "token": TOKEN}),
        client.post("/api/resume", json={"run": ["done"], "token": TOKEN}),
        client.get("/api/run", params={"run": "nosuch"}),
        client.get("/api/file", params={"run": "done"}),
    ]
    for r in cases:
        assert 400 <= r.status_code < 500, (r.request.method, r.request.url, r.status_code)
        assert r.headers["content-type"] == "application/json" and "error" in r.json()
        assert "Traceback" not in r.text


def test_posts_need_the_right_token(client, runs):
    before = tree(runs)
    for kw in ({"data": {"run": "done"}}, {"data": {"run": "done", "token": "wrong"}},
               {"data": {"run": "done"}, "headers": {"x-onearm-token": TOKEN[:-1]}},
               {"json": {"run": "done", "token": None}}):
        for action in ("stop", "resume"):
            r = client.post(f"/api/{action}", **kw)
            assert r.status_code == 403 and "token" in r.json()["error"]
    assert tree(runs) == before  # nothing started, nothing written
    r = client.post("/api/stop", data={"run": "done", "token": TOKEN})
    assert r.status_code == 409 and "not running" in r.json()["error"]
    r = client.post("/api/resume", headers={"x-onearm-token": TOKEN}, data={"run": "done"})
    assert r.status_code == 409 and "not converged" in r.json()["error"]


def test_get_never_changes_a_file(client, runs, finished):
    rep = Replay(finished, runs / "going")
    rep.step(3)
    rep.close()
    mark_stopped(runs / "going", "stopped", "Ctrl-C")
    before = tree(runs)
    for url in ("/", "/api/runs", "/api/run?run=done", "/api/run?run=going", "/static/app.js",
                "/api/file?run=going&name=crawl.gif", "/api/stop", "/api/resume"):
        client.get(url)
    assert tree(runs) == before


# -- server-sent events on a real server ---------------------------------------------------------
def test_events_bring_each_new_generation(live, runs, finished):
    rep = Replay(finished, runs / "going")
    base = live.url.split("/?")[0]
    with httpx.Client(timeout=20) as c, c.stream("GET", f"{base}/api/events",
                                                 params={"run": "going"}) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        lines = r.iter_lines()
        got = []
        snap = None
        for line in lines:
            if line.startswith("data: "):
                snap = json.loads(line[6:])
                break
        assert snap["ready"] and snap["rows"] == [] and snap["state"] == "running"
        for g in range(1, 4):
            rep.step()
            for line in lines:
                if line.startswith("data: "):
                    got.append(json.loads(line[6:]))
                    break
            assert [row[0] for row in got[-1]["rows"]] == [str(g)]
        rep.close()
        for line in lines:
            if line.startswith("data: "):
                assert json.loads(line[6:])["state"] == "stopped"
                break


def test_a_client_that_drops_is_forgotten(live, runs):
    host, port = live.sock.getsockname()[:2]
    hub = live.app.state.hub
    raw = []
    for _ in range(5):  # connect, ask, never read, vanish
        s = socket.create_connection((host, port))
        s.sendall(b"GET /api/events?run=done HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        raw.append(s)
    wait_for(lambda: "done" in hub.channels and len(hub.channels["done"].queues) == 5,
             what="5 subscribers")
    for s in raw:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        s.close()  # reset, as a phone leaving the network
    (runs / "done" / "stop.json").write_text("{}")  # a change: the poller writes to them
    wait_for(lambda: "done" not in hub.channels, what="the dropped clients to be forgotten")
    base = live.url.split("/?")[0]
    assert httpx.get(f"{base}/api/runs").json()["runs"][0]["name"] == "done"


# -- Stop and Resume of real training processes -------------------------------------------------
def test_stop_and_resume_a_run_of_another_process(live, runs):
    proc = start_long(runs, "long")
    try:
        wait_for(lambda: lock_holder(runs / "long") == proc.pid, what="the run to start")
        base = live.url.split("/?")[0]
        r = httpx.post(f"{base}/api/stop", data={"run": "long"})
        assert r.status_code == 403 and proc.poll() is None
        r = httpx.post(f"{base}/api/stop", data={"run": "long", "token": live.token})
        assert r.status_code == 202 and r.json()["stopping"] == proc.pid
        assert proc.wait(20) == 130  # as Ctrl-C: records complete, resumable
        assert run_state(runs / "long")[0] == "stopped"
        n = len(read_rows(runs / "long"))
        r = httpx.post(f"{base}/api/resume", headers={"X-Onearm-Token": live.token},
                       data={"run": "long"})
        assert r.status_code == 202
        child = r.json()["resumed"]
        wait_for(lambda: lock_holder(runs / "long") == child, what="the resumed run")
        wait_for(lambda: len(read_rows(runs / "long")) > n + 5, what="new generations")
        assert not (runs / "long" / "stop.json").exists()
        r = httpx.post(f"{base}/api/stop", json={"run": "long", "token": live.token})
        assert r.status_code == 202
        wait_for(lambda: run_state(runs / "long")[0] == "stopped", what="the second stop")
        log = runs / "long" / "serve-resume.log"  # the child's output, once it has ended
        wait_for(lambda: "continue with onearm train --resume" in log.read_text(),
                 what="the resumed run's message")
        rows = read_rows(runs / "long")
        assert [int(x["generation"]) for x in rows] == list(range(1, len(rows) + 1))
    finally:
        end(proc, runs / "long")


def test_train_serve_serves_its_run_and_after_it_until_ctrl_c(tmp_path):
    proc = start_long(tmp_path, "own", "--serve", "127.0.0.1:0")
    try:
        line = proc.stderr.readline()
        assert line.startswith("onearm: serving this run at http://127.0.0.1:"), line
        url = line.split(" at ")[1].strip()
        base, token = url.split("/?token=")
        wait_for(lambda: httpx.get(f"{base}/api/runs").json()["runs"], what="the run")
        runs = httpx.get(f"{base}/api/runs").json()
        assert runs["single"] == "own" and runs["runs"][0]["state"] == "running"
        assert httpx.get(f"{base}/api/run", params={"run": "other"}).status_code == 404
        r = httpx.post(f"{base}/api/stop", data={"run": "own", "token": token})
        assert r.status_code == 202 and r.json()["stopping"] == proc.pid
        assert "continue with onearm train --resume" in proc.stderr.readline()
        # the run has ended, its page stays until Ctrl-C, and says so
        assert proc.stderr.readline().startswith(
            f"onearm: the run has ended; its page is still served at {url} : Ctrl-C ends")
        assert proc.poll() is None
        assert httpx.get(f"{base}/api/runs").json()["runs"][0]["state"] == "stopped"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(20) == 130
        assert proc.stderr.read() == ""
        assert json.loads((tmp_path / "own" / "stop.json").read_text())["reason"] == "stopped"
        cfg = json.loads((tmp_path / "own" / "config.json").read_text())["config"]
        assert "serve" not in cfg  # a server address is not a run setting
    finally:
        end(proc)


def test_train_serve_ends_with_its_page_on_sigterm(tmp_path):
    proc = start_long(tmp_path, "own", "--serve", "127.0.0.1:0")
    try:
        url = proc.stderr.readline().split(" at ")[1].strip()
        base = url.split("/?")[0]
        wait_for(lambda: lock_holder(tmp_path / "own") == proc.pid, what="the run to start")
        proc.terminate()  # systemctl stop: no page left behind
        assert proc.wait(60) == 130  # a loaded machine: the deadline, not the expected time
        assert "still served" not in proc.stderr.read()
        with pytest.raises(httpx.HTTPError):
            httpx.get(f"{base}/api/runs", timeout=5)
    finally:
        end(proc)


# -- bad input --------------------------------------------------------------------------------------
def one_line_exit_2(capsys, *argv) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("onearm: error: "), err
    return err


def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, runs):
    assert "does not exist" in one_line_exit_2(capsys, "serve", str(tmp_path / "nope"))
    (tmp_path / "file").write_text("x")
    assert "not a folder" in one_line_exit_2(capsys, "serve", str(tmp_path / "file"))
    half = tmp_path / "half"
    half.mkdir()
    (half / "generations.csv").write_text("generation\n")
    assert "not a run" in one_line_exit_2(capsys, "serve", str(half))
    for port in ("70000", "-1"):
        assert "out of range" in one_line_exit_2(capsys, "serve", str(runs), "--port", port)
    assert "not a port number" in one_line_exit_2(capsys, "serve", str(runs), "--port", "http")
    busy = bind("127.0.0.1", 0)
    try:
        port = str(busy.getsockname()[1])
        assert "in use" in one_line_exit_2(capsys, "serve", str(runs), "--port", port)
    finally:
        busy.close()
    assert "cannot be bound" in one_line_exit_2(capsys, "serve", str(runs), "--host",
                                                "192.0.2.123", "--port", "0")
    assert "cannot be bound" in one_line_exit_2(capsys, "serve", str(runs), "--host",
                                                "no-such-host.invalid", "--port", "0")
    out = tmp_path / "new-run"
    assert "out of range" in one_line_exit_2(capsys, "train", "--out", str(out), "--serve",
                                             "99999", "--quiet")
    assert not out.exists()  # nothing written


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads every folder")
def test_an_unreadable_runs_folder_is_bad_input(capsys, tmp_path):
    d = tmp_path / "locked"
    d.mkdir(mode=0)
    try:
        assert "not readable" in one_line_exit_2(capsys, "serve", str(d))
    finally:
        d.chmod(0o755)


def test_unreadable_runs_folder_for_root_too(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    assert "not readable" in one_line_exit_2(capsys, "serve", str(tmp_path))


def test_onearm_serve_prints_its_address_serves_and_ends_on_ctrl_c(runs):
    proc = subprocess.Popen([sys.executable, "-m", "onearm", "serve", str(runs), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith(f"onearm serve: runs in {runs.resolve()} at http://127.0.0.1:")
        url = line.split(" at ")[1].strip()
        assert len(url.split("?token=")[1]) >= 32
        r = httpx.get(url.split("/?")[0] + "/api/runs")
        assert [x["name"] for x in r.json()["runs"]] == ["done"]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)


def test_one_run_folder_is_served_alone(runs):
    from onearm.cli.serve import parse_address, runs_root

    assert runs_root(runs / "done") == (runs.resolve(), "done")
    assert runs_root(runs) == (runs.resolve(), None)
    assert parse_address("8080") == ("127.0.0.1", 8080)
    assert parse_address("0.0.0.0:80") == ("0.0.0.0", 80)
    assert parse_address("[::1]:9000") == ("::1", 9000)
