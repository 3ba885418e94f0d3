"""Helpers the serve tests share (test_serve.py, test_serve_attacks.py,
test_serve_browser.py): real runs made or replayed with the real RunLog, training processes
started and stopped, waiting, server-sent events, a test client. Nothing here imports the
serve extra until it is called: the test files skip without it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

from onearm.config import load_json_config
from onearm.records import RunLog, lock_holder, read_rows

TOKEN = "test-token-123"
#: A kinematic run that goes on for minutes (tiny learning rate, tiny tolerance): for Stop.
LONG = ["train", "--hidden", "2", "--lr", "0.0005", "--tolerance", "0.00001",
        "--max-generations", "100000000", "--quiet"]


def make_run(folder: Path, generations: int = 12, **settings) -> Path:
    """A real finished run, made in-process (by default the paper's Case 1 on the
    kinematic robot)."""
    from onearm.config import RunConfig
    from onearm.learner.loop import train

    case1 = {"hidden": 2, "lr": 0.8, "tolerance": 1.0}
    cfg = RunConfig.from_dict({**(case1 if settings.get("task", "target") == "target" else {}),
                               "max_generations": generations, **settings})
    train(cfg, folder)
    return folder


class Replay:
    """Writes a finished run's generations again into a new folder with the real RunLog,
    one :meth:`step` at a time: a training run at the pace the test chooses."""

    def __init__(self, source: Path, folder: Path):
        self.source, self.folder = source, folder
        meta = json.loads((source / "config.json").read_text())
        self.rows = read_rows(source)
        self.records = [json.loads(x) for x in (source / "networks.jsonl").read_text().splitlines()]
        self.log = RunLog.create(folder, load_json_config(source / "config.json"),
                                 meta["columns"])
        self.done = 0

    def step(self, n: int = 1) -> int:
        for _ in range(n):
            self.log.append(self.rows[self.done], self.records[self.done])
            self.done += 1
        return self.done

    def finish(self) -> None:
        while self.done < len(self.rows):
            self.step()
        self.log.write_result(json.loads((self.source / "result.json").read_text()))
        self.log.close()

    def close(self) -> None:
        self.log.close()


def wait_for(predicate, timeout: float = 20.0, what: str = "condition"):
    """The first true value of ``predicate()``, asked every 50 ms for ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = predicate()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def start_long(runs: Path, name: str, *extra: str,
               limit_s: float = 300.0) -> subprocess.Popen:
    """``onearm train`` of a LONG run into ``runs/name``, as a real process, killed after
    ``limit_s`` s if still running: a run that ignores its stop fails the test (its
    stderr ends) instead of holding the suite forever."""
    proc = subprocess.Popen([sys.executable, "-m", "onearm", *LONG, "--out", str(runs / name),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timer = threading.Timer(limit_s, proc.kill)
    timer.daemon = True
    timer.start()
    return proc


def end(proc: subprocess.Popen, run_dir: Path | None = None) -> None:
    """Stop a training process (and any process that resumed ``run_dir``)."""
    if run_dir is not None and (pid := lock_holder(run_dir)) not in (None, proc.pid):
        os.kill(pid, signal.SIGINT)
        wait_for(lambda: lock_holder(run_dir) is None, what="the resumed run to stop")
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)


def sse_events(response, wanted: int, timeout: float = 20.0):
    """Read events from an open SSE response until ``wanted`` have come."""
    out, kind, end = [], None, time.monotonic() + timeout
    for line in response.iter_lines():
        if line.startswith("event: "):
            kind = line[7:]
        elif line.startswith("data: "):
            out.append((kind, json.loads(line[6:])))
            if len(out) >= wanted:
                return out
        if time.monotonic() > end:
            break
    return out


def base(server) -> str:
    """A live server's address without its token."""
    return server.url.split("/?")[0]


def client_for(runs: Path, *hosts: str):
    """A Starlette test client of the page over ``runs`` answering to ``hosts`` (by default
    the test client's own name), with TOKEN."""
    with warnings.catch_warnings():  # starlette's note about httpx's successor
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient

    from onearm.serve.app import Hosts, create_app

    return TestClient(create_app(runs, TOKEN, hosts=Hosts(hosts or ("testserver",))),
                      raise_server_exceptions=False)
