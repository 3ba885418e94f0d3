"""Writing one run's records (:mod:`onearm.records.layout`), resuming and repairing them.

A generation is *complete* when its networks.jsonl line is (with state.json: when
state.json is); its CSV row is written and fsynced just before. Whatever instant a run is
killed at, the records hold every completed generation, and :meth:`RunLog.resume` drops at
most the one half-written generation.

The writer does not know the settings' class: it saves ``config.to_dict()`` and reads
config.json back with the loader the caller gives (``onearm.config.load_json_config``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Callable, Protocol

from onearm import __version__
from onearm.errors import BadInput
from onearm.records.files import append_csv_row, atomic_write, fmt, parse_csv, take_lock
from onearm.records.layout import (COMPACT_PARAMS, CONFIG, CSV, LOCK, NETS, RESULT,
                                   SNAPSHOT_EVERY, STATE, STOP, TRAINED, compact, is_full,
                                   lock_holder)
from onearm.stopping import signals_deferred


class Settings(Protocol):
    """A run's settings as the writer needs them (``onearm.config.RunConfig`` is one)."""

    def to_dict(self) -> dict[str, Any]: ...


#: Reads a run's config.json (given its path) into its settings, or raises BadInput.
ConfigLoader = Callable[[Path], Settings]


@dataclass
class Resumed:
    """What :meth:`RunLog.resume` recovered."""

    config: Any
    """The run's settings, as the loader given to :meth:`RunLog.resume` read them."""
    completed: int
    """Number of completed generations."""
    state: dict[str, Any] | None
    """Learner state after the last completed generation (None if there is none)."""
    result: dict[str, Any] | None
    """result.json, if the run had already ended."""
    last: dict[str, Any] | None = None
    """The last completed generation's networks.jsonl record."""
    records: list[dict[str, Any]] | None = None
    """Every completed generation's networks.jsonl record (None for an ended run)."""


def lock_run(folder: Path) -> IO[str]:
    """An exclusive lock on the run directory (its .lock file, holding this pid), or
    BadInput if another process holds it."""
    f = take_lock(folder / LOCK)
    if f is None:
        raise BadInput(f"run directory {str(folder)!r} is in use by another onearm "
                       "process: wait for it or stop it first")
    return f


def mark_stopped(folder: str | Path, reason: str, message: str) -> None:
    """Write stop.json (``reason``: ``stopped`` or ``hardware_fault``) into a run folder
    that holds a run; nothing is written for a folder without one."""
    folder = Path(folder)
    if (folder / CONFIG).exists():
        try:
            done = (folder / NETS).read_bytes().count(b"\n")
        except OSError:
            done = 0
        atomic_write(folder / STOP, json.dumps(
            {"reason": reason, "message": message, "generations": done}, indent=2) + "\n")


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
    def create(cls, folder: str | Path, config: Settings, columns: list[str],
               more: dict[str, Any] | None = None) -> "RunLog":
        """Start a new run in ``folder``, which must not exist or be empty; config.json
        holds ``more``'s keys after the version, the columns and the config (a sim run:
        the robot it runs on)."""
        folder = Path(folder)
        if folder.exists():
            if not folder.is_dir():
                raise BadInput(f"output {str(folder)!r} is a file: give a directory with --out")
            if any(folder.iterdir()):
                if (folder / CONFIG).exists():
                    pid = lock_holder(folder)
                    if pid is not None:
                        raise BadInput(f"output directory {str(folder)!r} holds a run that "
                                       f"onearm process {pid} is writing now: give a new --out "
                                       "(or wait for that run to end)")
                    raise BadInput(f"output directory {str(folder)!r} already holds a run: "
                                   f"use --resume {folder} to continue it, or give a new --out")
                raise BadInput(f"output directory {str(folder)!r} is not empty: give a new "
                               "--out, or an empty directory")
        made = next((p for p in [*reversed(folder.parents), folder] if not p.exists()), None)
        log = None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            log = cls(folder, columns, lock_run(folder))
            log._made = made
            log._write_csv_line(columns)
            # config.json last: a directory that has it has the rest (a kill before it
            # leaves a directory without a run, which --out reports as not empty)
            atomic_write(folder / CONFIG, json.dumps(
                {"onearm_version": __version__, "columns": columns, "config": config.to_dict(),
                 **(more or {})}, indent=2) + "\n")
        except OSError as exc:
            if log is not None:  # we hold the lock: the files in the folder are ours
                for name in (CSV, NETS, LOCK):
                    with contextlib.suppress(OSError):
                        (folder / name).unlink()
                log.close()
            _remove_made(folder, made)  # only what this call made, and only if empty
            raise BadInput(f"--out {str(folder)!r} cannot be made or written "
                           f"({(exc.strerror or type(exc).__name__).lower()}): give a folder "
                           "you can write to, e.g. --out runs/mine") from None
        return log

    @classmethod
    def resume(cls, folder: str | Path, load_config: ConfigLoader, reopen: bool = False
               ) -> tuple["RunLog | None", Resumed]:
        """Reopen a run, its config.json read by ``load_config``. Returns (None, info) if
        it had already ended, unless ``reopen`` (an ended run to extend: see
        :meth:`restart`)."""

        folder = Path(folder)
        if not folder.is_dir():
            raise BadInput(f"--resume {str(folder)!r}: no such run directory")
        config = load_config(folder / CONFIG)
        columns = json.loads((folder / CONFIG).read_text())["columns"]
        lock = lock_run(folder)  # before anything is read or repaired
        try:
            result = None
            if (folder / RESULT).exists():
                try:
                    result = json.loads((folder / RESULT).read_text())
                except (OSError, json.JSONDecodeError):
                    raise BadInput(f"{str(folder / RESULT)!r} is corrupt: delete it to "
                                   "resume the run") from None
                if result.get("status") in ("converged", "not_converged", "cannot_reach") \
                        and not reopen:
                    lock.close()
                    states = _complete_lines(folder / NETS)
                    return None, Resumed(config, len(states), None, result)
            states = _complete_lines(folder / NETS)
            if states and states[-1]["generation"] != len(states):
                raise BadInput(f"{str(folder / NETS)!r} is out of order: the run's records "
                               "were edited; start a new run")
            states = _with_state(folder, states)
            _repair(folder, columns, states)
            (folder / STOP).unlink(missing_ok=True)  # going again
            log = cls(folder, columns, lock)
        except BaseException:
            lock.close()
            raise
        last = states[-1] if states else None
        return log, Resumed(config, len(states), last and last["after"], result, last, states)

    def restart(self, config: Settings, records: list[dict[str, Any]]) -> Resumed:
        """Go on with a (possibly ended) run under ``config`` (a larger max_generations,
        another tolerance), from the first ``len(records)`` generations of its records.

        Each step leaves a resumable run if the process is killed between two: result.json
        and network.json go first (the run is then merely interrupted), the records are
        cut back next (state.json, if kept, just before; they replay exactly under the old
        config), config.json last."""
        if records and not is_full(records[-1]):
            raise BadInput(f"generation {len(records)} of {str(self.folder)!r} has no saved "
                           f"learner state (networks of more than {COMPACT_PARAMS} parameters "
                           f"keep it every {SNAPSHOT_EVERY} generations), so the run cannot go "
                           "on from there: start a new run with these settings")
        for name in (RESULT, TRAINED):
            (self.folder / name).unlink(missing_ok=True)
        if (self.folder / STATE).exists():  # first: the records after it are not complete
            if records:
                atomic_write(self.folder / STATE, json.dumps(records[-1], separators=(",", ":")))
            else:
                (self.folder / STATE).unlink()
        self._csv.close()
        self._nets.close()
        _repair(self.folder, self.columns, records)
        self._csv = open(self.folder / CSV, "a", encoding="utf-8", newline="")
        self._nets = open(self.folder / NETS, "a", encoding="utf-8")
        self.save_config(config)
        last = records[-1] if records else None
        return Resumed(config, len(records), last and last["after"], None, last, records)

    def save_config(self, config: Settings, more: dict[str, Any] | None = None) -> None:
        """Rewrite config.json with ``config``, and ``more``'s keys set (a new key at the
        end); every other key, and the order of the keys, stays."""
        meta = json.loads((self.folder / CONFIG).read_text())
        meta["config"] = config.to_dict()
        meta.update(more or {})
        atomic_write(self.folder / CONFIG, json.dumps(meta, indent=2) + "\n")

    # -- writing ----------------------------------------------------------------------
    def append(self, row: dict[str, Any], record: dict[str, Any], full: bool = True,
               keep_state: bool = False) -> None:
        """Write one generation: its CSV row, then its networks.jsonl line (the whole
        record if ``full``, else without the networks: see :func:`compact`), then with
        ``keep_state`` the whole record into state.json; each reaches the disk (flush +
        fsync) before this returns. Ctrl-C and SIGTERM are held off while they are
        written, so a stop never leaves a generation half-recorded."""
        with signals_deferred():
            self._append(row, record, full, keep_state)

    def _append(self, row: dict[str, Any], record: dict[str, Any], full: bool = True,
                keep_state: bool = False) -> None:
        self._write_csv_line([fmt(row.get(c, "")) for c in self.columns])
        line = record if full else compact(record)
        self._nets.write(json.dumps(line, separators=(",", ":")) + "\n")
        self._nets.flush()
        os.fsync(self._nets.fileno())
        if keep_state:
            atomic_write(self.folder / STATE, json.dumps(record, separators=(",", ":")))

    def _write_csv_line(self, cells: list[str]) -> None:
        append_csv_row(self._csv, cells)

    def save_trained(self, network_json: str) -> Path:
        atomic_write(self.folder / TRAINED, network_json)
        return self.folder / TRAINED

    def write_result(self, result: dict[str, Any]) -> None:
        atomic_write(self.folder / RESULT, json.dumps(result, indent=2) + "\n")

    def discard(self) -> None:
        """Remove a new run that made no generation: its files, and the folders
        :meth:`create` made for it (a folder that was there stays, empty)."""
        self.close()
        for name in (CSV, NETS, CONFIG, STATE, LOCK):
            with contextlib.suppress(OSError):
                (self.folder / name).unlink()
        _remove_made(self.folder, getattr(self, "_made", None))

    def close(self) -> None:
        for f in (self._csv, self._nets, self._lock):
            if not f.closed:
                f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _remove_made(folder: Path, made: Path | None) -> None:
    """Remove ``folder`` and its parents up to ``made`` (the first one that did not
    exist before), each only if it is empty: what another process put there stays."""
    if made is None:
        return
    for p in [folder, *folder.parents]:
        try:
            p.rmdir()
        except OSError:
            return
        if p == made:
            return


def _with_state(folder: Path, states: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The completed generations of a run whose lines may be compact: with state.json,
    those up to its generation (later lines were cut by a kill before it was written),
    the last one whole."""
    path = folder / STATE
    if not path.exists():
        if states and not is_full(states[-1]):
            raise BadInput(f"{str(path)!r} is missing: the run's records were damaged; "
                           "start a new run")
        return states
    try:
        st = json.loads(path.read_text(encoding="utf-8"))
        g = int(st["generation"])
    except (OSError, ValueError, KeyError, TypeError):
        raise BadInput(f"{str(path)!r} is corrupt: the run's records were damaged; start a "
                       "new run") from None
    if g > len(states) or not is_full(st):
        raise BadInput(f"{str(path)!r} does not match {NETS}: the run's records were "
                       "edited or damaged; start a new run")
    return states[:g - 1] + [st] if g else []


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
    rows = parse_csv(raw.decode("utf-8"))                                  # while created
    if len(rows) != n or not raw.endswith(b"\n"):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(columns)
        for r in rows[:n]:
            w.writerow([r.get(c, "") for c in columns])
        atomic_write(folder / CSV, buf.getvalue())
