"""onearm serve tried as an attacker and a careless user would: another name for the
server (DNS rebinding), another page (framing, cross-origin calls), links planted in the
runs folder, code planted for the Resume child, oversized and unfinished requests, slow
reads, huge and damaged records, symlink loops, a bind other machines reach."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="needs the serve extra: pip install 'onearm[serve]'")
pytest.importorskip("uvicorn", reason="needs the serve extra: pip install 'onearm[serve]'")
httpx = pytest.importorskip("httpx", reason="needs httpx (the test extra)")

from servetools import (  # noqa: E402
    TOKEN,
    Replay,
    base,
    sse_events,
    wait_for,
)

import onearm.serve.http as http  # noqa: E402
import onearm.serve.state as state  # noqa: E402
from onearm.cli.serve import Server, bind  # noqa: E402
from onearm.records import mark_stopped, read_rows  # noqa: E402
from onearm.serve.app import Hosts  # noqa: E402
from onearm.serve.state import RunList, RunWatch, run_state  # noqa: E402


def raw(server, request: bytes, timeout: float = 10.0) -> bytes:
    """Send raw bytes to the live server; everything it answers until it closes (or the
    timeout: then b"TIMEOUT" is appended)."""
    host, port = server.sock.getsockname()[:2]
    with socket.create_connection((host, port), timeout=timeout) as s:
        s.sendall(request)
        out = b""
        try:
            while chunk := s.recv(65536):
                out += chunk
        except TimeoutError:
            out += b"TIMEOUT"
        return out


# -- DNS rebinding: Host and Origin ------------------------------------------------------------
def test_a_host_name_not_of_this_server_is_refused(client):
    for url in ("/", "/api/runs", "/api/run?run=done", "/api/events", "/static/app.js",
                "/api/file?run=done&name=errors.png"):
        r = client.get(url, headers={"host": "evil.example"})
        assert r.status_code == 403, url
        assert "evil.example" in r.json()["error"] and "--allow-host" in r.json()["error"]
        assert b"done" not in r.content
    r = client.post("/api/stop", data={"run": "done", "token": TOKEN},
                    headers={"host": "evil.example:8765"})
    assert r.status_code == 403
    assert client.get("/api/runs").status_code == 200  # its own name: served


def test_the_allowed_hosts_of_each_bind():
    loop = Hosts.for_bind("127.0.0.1")
    assert all(loop.allows(h) for h in ("127.0.0.1:8765", "localhost:1", "LOCALHOST.",
                                        "[::1]:8765"))
    assert not any(loop.allows(h) for h in ("evil.example", "10.0.0.5:8765", "", "[::2]"))
    lan = Hosts.for_bind("192.168.1.20", ["robot.lan"])
    assert lan.allows("192.168.1.20:8765") and lan.allows("robot.lan:8765")
    assert not lan.allows("localhost") and not lan.allows("10.0.0.1")
    every = Hosts.for_bind("0.0.0.0")
    assert every.allows("10.1.2.3:8765") and every.allows(f"{socket.gethostname()}:1")
    assert every.allows("[fe80::1]:8765") and not every.allows("evil.example")


def test_allow_host_names_a_host_the_server_answers_to(runs):
    proc = subprocess.Popen([sys.executable, "-m", "onearm", "serve", str(runs), "--port", "0",
                             "--allow-host", "robot.example"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().split(" at ")[1].strip().split("/?")[0]
        for host, code in (("robot.example", 200), ("evil.example", 403)):
            assert httpx.get(f"{url}/api/runs", headers={"host": host}).status_code == code
    finally:
        proc.terminate()
        proc.wait(15)


def test_a_call_from_another_page_is_refused(client):
    for origin in ("http://127.0.0.1:9999", "http://evil.example", "null"):
        r = client.post("/api/stop", data={"run": "done", "token": TOKEN},
                        headers={"origin": origin})
        assert r.status_code == 403 and "refused" in r.json()["error"], origin
        assert client.get("/api/runs", headers={"origin": origin}).status_code == 403
    r = client.post("/api/stop", data={"run": "done", "token": TOKEN},
                    headers={"origin": "http://testserver"})
    assert r.status_code == 409  # its own page: heard (the run is not running)


def test_no_answer_may_be_framed_or_sniffed(client):
    for url in ("/", "/api/runs", "/static/app.js", "/static/style.css", "/nowhere",
                "/api/run?run=nosuch"):
        for host in ("testserver", "evil.example"):
            h = client.get(url, headers={"host": host}).headers
            assert h["x-frame-options"] == "DENY", url
            assert "frame-ancestors 'none'" in h["content-security-policy"], url
            assert h["x-content-type-options"] == "nosniff", url
            assert h["referrer-policy"] == "no-referrer", url


# -- links planted in the runs folder -----------------------------------------------------------
def test_a_symlinked_config_or_stop_marker_is_not_followed(client, runs, tmp_path, finished):
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = json.loads((finished / "config.json").read_text())
    secret["config"]["robot"] = "SECRET-ROBOT"
    (outside / "config.json").write_text(json.dumps(secret))
    (outside / "stop.json").write_text(json.dumps({"reason": "hardware_fault",
                                                   "message": "SECRET-MESSAGE"}))
    shutil.copytree(finished, runs / "cfg")
    (runs / "cfg" / "config.json").unlink()
    (runs / "cfg" / "config.json").symlink_to(outside / "config.json")
    rep = Replay(finished, runs / "stp")
    rep.step(3)
    rep.close()
    (runs / "stp" / "stop.json").symlink_to(outside / "stop.json")
    listed = {r["name"]: r for r in client.get("/api/runs").json()["runs"]}
    assert listed["cfg"]["state"] == "damaged" and "symlink" in listed["cfg"]["why"]
    assert listed["stp"]["state"] == "damaged" and "stop.json" in listed["stp"]["why"]
    for name in ("cfg", "stp"):
        r = client.get("/api/run", params={"run": name})
        assert r.status_code == 422 and r.json()["state"] == "damaged"
        assert b"SECRET" not in r.content
    assert b"SECRET" not in client.get("/api/runs").content


def test_a_hard_linked_report_file_is_not_served(client, runs, tmp_path):
    (tmp_path / "private.png").write_bytes(b"\x89PNG PRIVATE-BYTES")
    (runs / "done" / "report").mkdir()
    os.link(tmp_path / "private.png", runs / "done" / "report" / "errors.png")
    r = client.get("/api/file", params={"run": "done", "name": "errors.png"})
    assert r.status_code == 403 and b"PRIVATE" not in r.content
    assert client.get("/api/run", params={"run": "done"}).json()["report"] == []
    (runs / "done" / "report" / "errors.png").unlink()
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "errors.png").write_bytes(b"\x89PNG PRIVATE-BYTES")
    (runs / "done" / "report").rmdir()
    (runs / "done" / "report").symlink_to(tmp_path / "report")  # the folder a link
    r = client.get("/api/file", params={"run": "done", "name": "errors.png"})
    assert r.status_code == 403 and b"PRIVATE" not in r.content


def test_resume_writes_no_log_through_a_link(client, runs, tmp_path, finished):
    rep = Replay(finished, runs / "stp")
    rep.step(3)
    rep.close()
    mark_stopped(runs / "stp", "stopped", "Ctrl-C")
    victim = tmp_path / "victim.txt"
    victim.write_text("untouched\n")
    (runs / "stp" / "serve-resume.log").symlink_to(victim)
    r = client.post("/api/resume", data={"run": "stp", "token": TOKEN})
    assert r.status_code == 409 and "serve-resume.log" in r.json()["error"]
    assert victim.read_text() == "untouched\n"
    (runs / "stp" / "serve-resume.log").unlink()
    os.link(victim, runs / "stp" / "serve-resume.log")  # a hard link: refused as well
    r = client.post("/api/resume", data={"run": "stp", "token": TOKEN})
    assert r.status_code == 409 and victim.read_text() == "untouched\n"
    assert run_state(runs / "stp")[0] == "stopped"  # nothing started


def test_the_resume_child_imports_nothing_from_the_runs_folder(client, runs, tmp_path,
                                                               finished):
    rep = Replay(finished, runs / "stp")
    rep.step(3)
    rep.close()
    mark_stopped(runs / "stp", "stopped", "Ctrl-C")
    marker = tmp_path / "PLANTED-CODE-RAN"
    for where in (runs, runs / "stp"):
        for pkg in ("numpy", "onearm"):
            (where / pkg).mkdir()
            (where / pkg / "__init__.py").write_text(
                f"open({str(marker)!r}, 'a').write({str(where / pkg)!r} + '\\n')\n")
    r = client.post("/api/resume", data={"run": "stp", "token": TOKEN})
    assert r.status_code == 202
    wait_for(lambda: run_state(runs / "stp")[0] == "not_converged", timeout=60,
             what="the resumed run to end")
    assert [int(x["generation"]) for x in read_rows(runs / "stp")] == list(range(1, 13))
    assert not marker.exists(), marker.read_text()


def test_a_symlink_loop_does_not_break_the_list(client, runs, live):
    (runs / "loop").symlink_to(runs / "loop")
    (runs / "a").symlink_to(runs / "b")
    (runs / "b").symlink_to(runs / "a")
    r = client.get("/api/runs")
    assert r.status_code == 200 and [x["name"] for x in r.json()["runs"]] == ["done"]
    assert client.get("/api/run", params={"run": "loop"}).status_code == 400
    with httpx.Client(timeout=20) as c, c.stream("GET", f"{base(live)}/api/events") as s:
        assert s.status_code == 200
        kind, data = sse_events(s, 1)[0]
        assert kind == "runs" and [x["name"] for x in data["runs"]] == ["done"]


# -- oversized, unfinished and many requests ----------------------------------------------------
def test_a_huge_body_is_refused_before_it_is_read(live):
    head = (b"POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
            b"application/x-www-form-urlencoded\r\nContent-Length: 400000000\r\n")
    out = raw(live, head + b"\r\n" + b"x" * 1000)  # the rest never comes
    assert out.startswith(b"HTTP/1.1 413") and b"TIMEOUT" not in out
    out = raw(live, head + b"X-Onearm-Token: wrong\r\n\r\n")  # the token first
    assert out.startswith(b"HTTP/1.1 403") and b"TIMEOUT" not in out
    chunked = (b"POST /api/stop HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
               b"\r\n" + b"4000\r\n" + b"x" * 0x4000 + b"\r\n" + b"4000\r\n" + b"x" * 0x4000
               + b"\r\n")  # 32 kB sent, more promised
    out = raw(live, chunked)
    assert out.startswith(b"HTTP/1.1 413") and b"TIMEOUT" not in out


@pytest.fixture
def strict(runs, monkeypatch):
    """A live server with a 0.5 s header deadline and at most 6 connections."""
    monkeypatch.setattr(http, "HEADER_TIMEOUT_S", 0.5)
    monkeypatch.setattr(http, "MAX_CONNECTIONS", 6)
    server = Server(runs, None, bind("127.0.0.1", 0), "127.0.0.1").start()
    yield server
    server.stop()


def test_unfinished_headers_are_dropped_and_connections_capped(strict):
    host, port = strict.sock.getsockname()[:2]
    half = []
    for _ in range(10):
        s = socket.create_connection((host, port), timeout=10)
        s.sendall(b"GET /api/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
        half.append(s)
    try:
        for s in half:  # every one closed: at once over the cap, the rest at the deadline
            try:
                assert s.recv(100) == b""
            except ConnectionResetError:
                pass
    finally:
        for s in half:
            s.close()
    with socket.create_connection((host, port), timeout=10) as s:  # an idle keep-alive too
        s.sendall(b"GET /api/runs HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        got = b""
        while b'"single"' not in got:
            got += s.recv(65536)
        s.sendall(b"GET /api/runs HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # half the next one
        while chunk := s.recv(65536):
            got += chunk
    r = httpx.get(f"{base(strict)}/api/runs")
    assert r.status_code == 200 and r.json()["runs"][0]["name"] == "done"


def test_a_slow_read_does_not_hold_up_other_requests(live, runs, monkeypatch):
    release = threading.Event()
    slow_poll = RunWatch.poll

    def poll(self):
        if self.folder.name == "done":
            release.wait(30)
        return slow_poll(self)

    monkeypatch.setattr(RunWatch, "poll", poll)
    got = {}
    t = threading.Thread(target=lambda: got.update(
        r=httpx.get(f"{base(live)}/api/run", params={"run": "done"}, timeout=60)))
    t.start()
    try:
        time.sleep(0.3)  # the slow read has started
        r = httpx.get(f"{base(live)}/api/runs", timeout=10)  # answered meanwhile
        assert r.status_code == 200 and not got
    finally:
        release.set()
        t.join(60)
    assert got["r"].status_code == 200 and len(got["r"].json()["rows"]) == 12


# -- big and damaged records --------------------------------------------------------------------
def grow(folder: Path, generations: int) -> None:
    """Append generations (copies of the last row, renumbered) to a run's CSV."""
    lines = (folder / "generations.csv").read_text().splitlines()
    last = lines[-1].split(",")
    with open(folder / "generations.csv", "a") as f:
        for g in range(len(lines), generations + 1):
            f.write(",".join([str(g)] + last[1:]) + "\n")


def test_a_huge_table_is_sampled_and_read_in_chunks(runs, monkeypatch):
    monkeypatch.setattr(state, "MAX_POINTS", 100)
    monkeypatch.setattr(state, "CHUNK_BYTES", 4096)
    grow(runs / "done", 5000)
    w = RunWatch(runs / "done")
    w.poll()
    snap = w.snapshot()
    assert snap["generations"] == 5000 and len(snap["rows"]) <= 100
    gens = [int(r[0]) for r in snap["rows"]]
    assert gens[0] == 1 and all(b - a == snap["stride"] for a, b in zip(gens, gens[1:]))
    assert [r[0] for r in snap["table"]["rows"]] == [
        "1", "2", "3", "4", "5", "10", "15", "20", "30", "50", "75", "100", "5000"]
    grow(runs / "done", 5100)
    ch = w.poll()
    assert ch["generations"] == 5100 and len(w.plot_rows) <= 100


def test_the_run_list_is_read_once_then_kept(runs, finished):
    for k in range(30):
        shutil.copytree(finished, runs / f"r{k:02d}")
    rl = RunList(runs)
    first = rl.runs()
    assert len(first) == 31 and rl.reads == 31
    assert rl.runs() == first and rl.reads == 31  # nothing changed: nothing read
    grow(runs / "r05", 20)
    (runs / "r07" / "result.json").unlink()
    rl.runs()
    assert rl.reads == 33
    rep = Replay(finished, runs / "going")
    rep.step(2)
    assert {r["name"]: r["state"] for r in rl.runs()}["going"] == "running"
    rep.close()  # the lock released, no file changed: a running run is always asked again
    assert {r["name"]: r["state"] for r in rl.runs()}["going"] == "stopped"


DAMAGE = {
    "short row": lambda f: open(f / "generations.csv", "a").write("13,41.2\n"),
    "generation not a number": lambda f: open(f / "generations.csv", "a").write(
        "x" + (f / "generations.csv").read_text().splitlines()[-1][2:] + "\n"),
    "a cell not a number": lambda f: (f / "generations.csv").write_text(
        (f / "generations.csv").read_text().replace("\n1,", "\n1,abc", 1)),
    "config a list": lambda f: (f / "config.json").write_text("[1, 2]"),
    "config without settings": lambda f: (f / "config.json").write_text(
        json.dumps({k: v for k, v in json.loads((f / "config.json").read_text()).items()
                    if k != "config"})),
    "config without a setting": lambda f: (f / "config.json").write_text(json.dumps(
        {**json.loads((f / "config.json").read_text()), "config": {"task": "target"}})),
    "config not json": lambda f: (f / "config.json").write_text("{torn"),
    "result not json": lambda f: (f / "result.json").write_text("{torn"),
}


@pytest.mark.parametrize("damage", DAMAGE)
def test_damaged_records_are_a_damaged_state_never_a_500(client, runs, damage):
    DAMAGE[damage](runs / "done")
    r = client.get("/api/run", params={"run": "done"})
    assert r.status_code == 422, r.text
    assert r.json()["state"] == "damaged" and r.json()["why"] and "Traceback" not in r.text
    listed = client.get("/api/runs").json()["runs"]  # rows: damaged once the run is read
    assert listed[0]["name"] == "done" and listed[0]["state"] == "damaged"
    w = RunWatch(runs / "done")
    assert w.poll()["state"] == "damaged"
    assert w.snapshot() == {"name": "done", "state": "damaged", "why": w.damaged,
                            "ready": False}
    assert client.post("/api/resume", data={"run": "done", "token": TOKEN}).status_code \
        in (404, 409)


def test_a_damaged_run_read_again_once_repaired(runs, finished):
    good = (runs / "done" / "generations.csv").read_text()
    DAMAGE["short row"](runs / "done")
    w = RunWatch(runs / "done")
    assert w.poll()["state"] == "damaged"
    (runs / "done" / "generations.csv").write_text(good)
    assert w.poll()["reset"] and w.snapshot()["generations"] == 12


def test_the_list_says_damaged_once_the_rows_are_read_and_not_once_repaired(client, runs):
    good = (runs / "done" / "generations.csv").read_text()
    DAMAGE["short row"](runs / "done")
    assert client.get("/api/runs").json()["runs"][0]["state"] == "not_converged"  # unread
    assert client.get("/api/run", params={"run": "done"}).status_code == 422
    assert client.get("/api/runs").json()["runs"][0]["state"] == "damaged"
    (runs / "done" / "generations.csv").write_text(good)
    assert client.get("/api/runs").json()["runs"][0]["state"] == "not_converged"


def test_cannot_reach_is_a_state_of_its_own_and_not_resumable(client, runs):
    res = json.loads((runs / "done" / "result.json").read_text())
    (runs / "done" / "result.json").write_text(json.dumps({**res, "status": "cannot_reach",
                                                           "reason": "cannot_reach"}))
    assert run_state(runs / "done") == ("cannot_reach",
                                        "this robot cannot make the requested stroke")
    assert client.get("/api/runs").json()["runs"][0]["state"] == "cannot_reach"
    r = client.post("/api/resume", data={"run": "done", "token": TOKEN})
    assert r.status_code == 409 and "cannot reach" in r.json()["error"]
    why = "its dx jumps across the requested 4 cm on the lines to (0.85, 1) (from 2.00 to 6.00 cm)"
    tmp = runs / "done" / "result.json.tmp"  # replaced as onearm writes it (the list's
    tmp.write_text(json.dumps({**res, "status": "cannot_reach", "reason": "cannot_reach",
                               "why": why}))  # signature is the folder's)
    os.replace(tmp, runs / "done" / "result.json")
    listed = client.get("/api/runs").json()["runs"][0]
    assert listed["why"] == "this robot cannot make the requested stroke: " + why


# -- binds other machines reach -----------------------------------------------------------------
def started_stderr(*args: str) -> str:
    """stderr of ``onearm ARGS`` up to the moment it serves (then it is killed)."""
    proc = subprocess.Popen([sys.executable, "-m", "onearm", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if args[0] == "serve":  # the address on stdout, then serving
            url = proc.stdout.readline().split(" at ")[1].strip().split("/?")[0]
            port = url.rsplit(":", 1)[1]
            wait_for(lambda: _answers(f"http://127.0.0.1:{port}/api/runs"), timeout=30,
                     what="the server")
            proc.kill()
            return proc.communicate(timeout=20)[1]
        err = ""
        while " at http://" not in err and proc.poll() is None:  # train --serve: stderr
            err += proc.stderr.readline()
        return err
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=20)


def _answers(url: str) -> bool:
    try:
        return httpx.get(url, timeout=2).status_code == 200
    except httpx.HTTPError:
        return False


def test_a_bind_other_machines_reach_is_warned_of(runs, tmp_path):
    err = started_stderr("serve", str(runs), "--host", "0.0.0.0", "--port", "0")
    assert "warning: serving on 0.0.0.0, reachable from other machines" in err
    assert "plain http" in err and "127.0.0.1" in err
    try:
        bind("::", 0).close()
    except Exception:  # noqa: BLE001 (no IPv6 on this machine)
        pass
    else:
        err = started_stderr("serve", str(runs), "--host", "::", "--port", "0")
        assert "warning: serving on ::" in err
    assert "warning" not in started_stderr("serve", str(runs), "--port", "0")
    err = started_stderr("train", "--hidden", "2", "--lr", "0.0005", "--tolerance", "0.00001",
                         "--max-generations", "100000000", "--quiet", "--out",
                         str(tmp_path / "t"), "--serve", "0.0.0.0:0")
    assert "warning: serving on 0.0.0.0" in err and "plain http" in err
