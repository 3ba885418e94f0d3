"""The run directory: config, per-generation records, network snapshots, resume.

Layout of a run directory::

    config.json       the whole RunConfig plus the onearm version (written once)
    generations.csv   one row per generation: generation, servo1_deg, servo2_deg,
                      <task error columns>, loss, lr, step_scale, input, trials,
                      command1_deg, command2_deg, time_s (seconds since the process
                      started or resumed the run), <task columns>
    networks.jsonl    one JSON line per generation: the network that produced it and the
                      learner's state after its update (network, optimizer, generator,
                      robot, task) -- the source of truth for --resume
    network.json      the trained network (only when the run converged)
    result.json       how the run ended (converged / not_converged); absent while a run
                      is going or was interrupted (resumable)

A generation is *complete* when its networks.jsonl line is; its CSV row is written and
fsynced just before. Whatever instant a run is killed at, the records hold every completed
generation, and :meth:`RunLog.resume` drops at most the one half-written generation.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import os
import signal
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from onearm import __version__
from onearm.config import RunConfig, load_json_config
from onearm.errors import BadInput

CONFIG = "config.json"
CSV = "generations.csv"
NETS = "networks.jsonl"
TRAINED = "network.json"
RESULT = "result.json"
LOCK = ".lock"


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp"):
    """Yield a temporary path beside ``path`` to write to; when the block ends without an
    error the file is fsynced and renamed onto ``path`` (so a reader sees the old file or
    the new one, never half of one); on an error it is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; records are for reading
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def atomic_write(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def append_csv_row(f, cells) -> None:
    """Write one CSV row to the open file ``f`` and make it reach the disk (flush, fsync)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    f.write(buf.getvalue())
    f.flush()
    os.fsync(f.fileno())


def fmt(v: Any) -> str:
    """CSV cell: floats written with repr so they read back exactly; NaN as empty."""
    if isinstance(v, float):
        return "" if v != v else repr(v)
    return str(v)


@dataclass
class Resumed:
    """What :meth:`RunLog.resume` recovered."""

    config: RunConfig
    completed: int
    """Number of completed generations."""
    state: dict[str, Any] | None
    """Learner state after the last completed generation (None if there is none)."""
    result: dict[str, Any] | None
    """result.json, if the run had already ended."""
    last: dict[str, Any] | None = None
    """The last completed generation's networks.jsonl record."""


def _lock(folder: Path):
    """An exclusive lock on the run directory, or BadInput if another process holds it."""
    f = open(folder / LOCK, "a")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise BadInput(f"run directory {str(folder)!r} is in use by another onearm "
                       "process: wait for it or stop it first") from None
    return f


class RunLog:
    """Append-only writer of one run's records. Use :meth:`create` or :meth:`resume`."""

    def __init__(self, folder: Path, columns: list[str], lock):
        self.folder = folder
        self.columns = columns
        self._lock = lock
        self._csv = open(folder / CSV, "a", encoding="utf-8", newline="")
        self._nets = open(folder / NETS, "a", encoding="utf-8")

    # -- opening ----------------------------------------------------------------------
    @classmethod
    def create(cls, folder: str | Path, config: RunConfig, columns: list[str]) -> "RunLog":
        """Start a new run in ``folder``, which must not exist or be empty."""
        folder = Path(folder)
        if folder.exists():
            if not folder.is_dir():
                raise BadInput(f"output {str(folder)!r} is a file: give a directory with --out")
            if any(folder.iterdir()):
                if (folder / CONFIG).exists():
                    raise BadInput(f"output directory {str(folder)!r} already holds a run: "
                                   f"use --resume {folder} to continue it, or give a new --out")
                raise BadInput(f"output directory {str(folder)!r} is not empty: give a new "
                               "--out, or an empty directory")
        folder.mkdir(parents=True, exist_ok=True)
        log = cls(folder, columns, _lock(folder))
        log._write_csv_line(columns)
        # config.json last: a directory that has it has the rest (a kill before it leaves
        # a directory without a run, which --out reports as not empty)
        atomic_write(folder / CONFIG, json.dumps(
            {"onearm_version": __version__, "columns": columns, "config": config.to_dict()},
            indent=2) + "\n")
        return log

    @classmethod
    def resume(cls, folder: str | Path) -> tuple["RunLog | None", Resumed]:
        """Reopen a run. Returns (None, info) if it had already ended."""

        folder = Path(folder)
        if not folder.is_dir():
            raise BadInput(f"--resume {str(folder)!r}: no such run directory")
        config = load_json_config(folder / CONFIG)
        columns = json.loads((folder / CONFIG).read_text())["columns"]
        lock = _lock(folder)  # before anything is read or repaired
        try:
            result = None
            if (folder / RESULT).exists():
                try:
                    result = json.loads((folder / RESULT).read_text())
                except (OSError, json.JSONDecodeError):
                    raise BadInput(f"{str(folder / RESULT)!r} is corrupt: delete it to "
                                   "resume the run") from None
                if result.get("status") in ("converged", "not_converged", "cannot_reach"):
                    lock.close()
                    states = _complete_lines(folder / NETS)
                    return None, Resumed(config, len(states), None, result)
            states = _complete_lines(folder / NETS)
            if states and states[-1]["generation"] != len(states):
                raise BadInput(f"{str(folder / NETS)!r} is out of order: the run's records "
                               "were edited; start a new run")
            _repair(folder, columns, states)
            log = cls(folder, columns, lock)
        except BaseException:
            lock.close()
            raise
        last = states[-1] if states else None
        return log, Resumed(config, len(states), last and last["after"], result, last)

    # -- writing ----------------------------------------------------------------------
    def append(self, row: dict[str, Any], record: dict[str, Any]) -> None:
        """Write one generation: its CSV row, then its networks.jsonl line; each reaches
        the disk (flush + fsync) before this returns. Ctrl-C and SIGTERM are held off
        while the two are written, so a stop never leaves a generation half-recorded."""
        with _signals_deferred():
            self._append(row, record)

    def _append(self, row: dict[str, Any], record: dict[str, Any]) -> None:
        self._write_csv_line([fmt(row.get(c, "")) for c in self.columns])
        self._nets.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._nets.flush()
        os.fsync(self._nets.fileno())

    def _write_csv_line(self, cells: list[str]) -> None:
        append_csv_row(self._csv, cells)

    def save_trained(self, network_json: str) -> Path:
        atomic_write(self.folder / TRAINED, network_json)
        return self.folder / TRAINED

    def write_result(self, result: dict[str, Any]) -> None:
        atomic_write(self.folder / RESULT, json.dumps(result, indent=2) + "\n")

    def close(self) -> None:
        for f in (self._csv, self._nets, self._lock):
            if not f.closed:
                f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT and SIGTERM while a generation is written, then act on them.

    The handlers are swapped for ones that only note the signal (a signal the C level
    caught just before is also handled by the swapped handler, since Python looks the
    handler up when it runs it); afterwards the original handlers are restored and called.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, Any]] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in sigs}
    for s in sigs:
        signal.signal(s, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        for s in sigs:
            signal.signal(s, old[s])
        for signum, frame in caught[:1]:
            handler = old[signum]
            if callable(handler):
                handler(signum, frame)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


def _complete_lines(path: Path) -> list[dict[str, Any]]:
    """Every complete, parseable line of networks.jsonl (a torn last line is dropped)."""
    if not path.exists():
        return []
    out = []
    with open(path, "rb") as f:
        for raw in f:
            if not raw.endswith(b"\n"):
                break  # torn by a kill mid-write
            try:
                out.append(json.loads(raw))
            except json.JSONDecodeError:
                raise BadInput(f"{str(path)!r} has a corrupt line {len(out) + 1}: the run's "
                               "records were damaged; start a new run") from None
    return out


def _repair(folder: Path, columns: list[str], states: list[dict[str, Any]]) -> None:
    """Cut the records back to the completed generations (atomically)."""
    n = len(states)
    nets = folder / NETS
    if nets.exists():
        lines = nets.read_bytes().splitlines(keepends=True)
        if len(lines) != n or (lines and not lines[-1].endswith(b"\n")):
            atomic_write(nets, b"".join(lines[:n]).decode())
    raw = (folder / CSV).read_bytes() if (folder / CSV).exists() else b""  # b"": killed
    rows = _parse_rows(raw.decode("utf-8"))                                # while created
    if len(rows) != n or not raw.endswith(b"\n"):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(columns)
        for r in rows[:n]:
            w.writerow([r.get(c, "") for c in columns])
        atomic_write(folder / CSV, buf.getvalue())


def read_rows(folder: str | Path) -> list[dict[str, str]]:
    """generations.csv as dicts of strings; a torn last row is dropped."""
    path = Path(folder) / CSV
    if not path.exists():
        raise BadInput(f"{str(path)!r} is missing: not an onearm run directory")
    return _parse_rows(path.read_text(encoding="utf-8"))


def _parse_rows(text: str) -> list[dict[str, str]]:
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return list(csv.DictReader(io.StringIO(text)))
