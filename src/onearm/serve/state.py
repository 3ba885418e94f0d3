"""What the live page shows of a run, read from its records on disk only.

A run's state, decided from its files:

* ``running``        a process holds the run's lock (:func:`onearm.records.lock_holder`);
* ``converged`` / ``not_converged`` / ``cannot_reach``   result.json says so (the run ended;
  ``cannot_reach``: the robot cannot make the requested stroke, so Resume would only end
  the same way; the page says so, with the search's reason when result.json has one);
* ``hardware_fault`` stop.json says a device failed (the CLI writes it, then stops safely);
* ``stopped``        anything else: stopped by Ctrl-C, SIGTERM or the page (stop.json), or
  killed; the records are complete up to the last generation and ``--resume`` continues;
* ``damaged``        the records cannot be read as onearm writes them (config.json not an
  object of settings, a row with too few cells, a generation out of order, a record that
  is a link): the page says which file and what is wrong, and shows nothing else of it.

Every file is opened inside the run folder without following a symlink (``O_NOFOLLOW``,
folder by folder) and refused when it has other hard links (``st_nlink > 1``) or is not a
plain file: a link planted in a run cannot make the server read or write outside it.

:class:`RunWatch` follows one run: each :meth:`RunWatch.poll` reads only the bytes
appended since the last one (a torn last line waits for its newline), at most
``CHUNK_BYTES`` at a time, and keeps at most ``MAX_POINTS`` rows for the figures (every
``stride``-th generation) and the generation table's rows: a run of any size costs the
server a bounded memory. :class:`RunList` keeps the run list between calls.
"""

from __future__ import annotations

import csv
import errno
import json
import math
import os
import re
import stat
import threading
import time
from pathlib import Path
from typing import Any, BinaryIO

from onearm.errors import BadInput
from onearm.records import CONFIG, CSV, LOCK, NETS, RESULT, STOP, lock_holder
from onearm.reports.figures import tolerances
from onearm.reports.pose import (
    PLATE_XY,
    arm_geometry,
    make_stroke,
    pose_of_angles,
    side_views,
)
from onearm.reports.records import LineTooLong, Tail
from onearm.reports.run_report import PAPER_ROWS, summary, table_cells, table_columns

#: Files of a run's report/ folder the page shows (made by onearm report / animate).
REPORT_FILES = ("evolution.png", "errors.png", "crawl.gif", "crawl.mp4", "frames.png")
#: At most this many frames of the last stroke are sent to the page.
STROKE_FRAMES = 40
#: The last stroke is read and drawn again at most this often (s): its record is the
#: biggest line of a run (~50 kB of traces in the simulator); a real stroke takes ~1.1 s.
STROKE_EVERY_S = 0.5
#: Rows kept for the figures: beyond, every 2nd (4th, ...) generation, so that a run of
#: a million generations costs the server and the page as much as one of MAX_POINTS.
MAX_POINTS = 2000
#: Bytes of a growing record read at once (the rest at the next step of the same poll).
CHUNK_BYTES = 4 << 20
#: config.json, result.json and stop.json over this size (bytes) are damaged records.
MAX_JSON_BYTES = 4 << 20
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,199}")
ENDED = ("converged", "not_converged", "cannot_reach")
#: Settings summary() and the figures read from every config.
_SETTINGS = ("robot", "task", "hidden", "lr", "tolerance", "optimizer", "schedule",
             "angle_range", "seed")
_TASK_SETTINGS = {"target": ("target",), "crawl": ("heading_tolerance_deg", "gradient"),
                  "turn": ("turn_deg", "gradient")}


class Damaged(Exception):
    """A run's records that cannot be read as onearm writes them; the message names the
    file and what is wrong with it."""


def is_run(folder: Path) -> bool:
    """A folder holds a run when it has config.json (written last when a run is made)."""
    return os.path.lexists(folder / CONFIG)


def looks_like_run(folder: Path) -> bool:
    """Holds a run's files, with or without config.json."""
    return any((folder / n).exists() for n in (CONFIG, CSV, NETS, LOCK))


def run_folder(root: Path, name: str) -> Path:
    """The run folder ``name`` inside the runs folder ``root``: one plain folder name (no
    ``..``, no separator, no absolute path), whose resolved path (symlinks followed) is
    still inside ``root``. BadInput naming the value otherwise (a symlink loop too)."""
    if not isinstance(name, str) or not _NAME.fullmatch(name) or name in (".", ".."):
        raise BadInput(f"run {name!r} is not a run name: give a folder name from the list")
    try:
        root = root.resolve()
        path = (root / name).resolve()
    except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13)
        raise BadInput(f"run {name!r} is a symlink loop: not served") from None
    if path.parent != root:
        raise BadInput(f"run {name!r} points outside the runs folder: not served")
    return path


def refused(exc: OSError) -> bool:
    """The error :func:`open_in_run` gives for a link or a special file."""
    return exc.errno in (errno.ELOOP, errno.EMLINK, errno.ENOTDIR, errno.EPERM)


def open_in_run(folder: Path, *parts: str, append: bool = False) -> BinaryIO:
    """The file ``folder/parts...`` opened for reading (or for appending, created if
    needed), every part below ``folder`` opened without following a symlink, and refused
    (OSError, :func:`refused` true) unless it is a plain file with one hard link."""
    dfd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        for p in parts[:-1]:
            sub = os.open(p, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC,
                          dir_fd=dfd)
            os.close(dfd)
            dfd = sub
        flags = os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK  # a FIFO must not block us
        flags |= (os.O_WRONLY | os.O_APPEND | os.O_CREAT) if append else os.O_RDONLY
        fd = os.open(parts[-1], flags, 0o644, dir_fd=dfd)
    finally:
        os.close(dfd)
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        os.close(fd)
        raise OSError(errno.EMLINK if stat.S_ISREG(st.st_mode) else errno.EPERM,
                      "not a plain file of the run (a hard link or a special file)")
    return os.fdopen(fd, "ab" if append else "rb")


def _why(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "is a symlink: not followed"
    if refused(exc):
        return "is a hard link or not a plain file: not read"
    return f"cannot be read ({exc.strerror})"


def read_json(folder: Path, name: str) -> Any:
    """The JSON of the run's file ``name``, or None if there is no such file; Damaged if
    it is a link, unreadable, too big or not JSON."""
    try:
        with open_in_run(folder, name) as f:
            raw = f.read(MAX_JSON_BYTES + 1)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise Damaged(f"{name} {_why(exc)}") from None
    if len(raw) > MAX_JSON_BYTES:
        raise Damaged(f"{name} is over {MAX_JSON_BYTES} bytes: not onearm's")
    try:
        return json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        raise Damaged(f"{name} is not JSON: restore it from a copy") from None


def load_meta(folder: Path) -> dict:
    """config.json of a run, checked to hold what the page reads (its settings, its
    columns); Damaged naming what is missing otherwise."""
    meta = read_json(folder, CONFIG)
    if meta is None:
        raise Damaged(f"{CONFIG} is missing")
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
        raise Damaged(f"{CONFIG} holds no settings (no \"config\" object): restore it from "
                      "a copy")
    cols = meta.get("columns")
    if (not isinstance(cols, list) or not all(isinstance(c, str) for c in cols)
            or cols[:3] != ["generation", "servo1_deg", "servo2_deg"] or "loss" not in cols):
        raise Damaged(f"{CONFIG} has no list of onearm's columns: restore it from a copy")
    cfg = meta["config"]
    missing = [k for k in _SETTINGS + _TASK_SETTINGS.get(cfg.get("task"), ()) if k not in cfg]
    if missing:
        raise Damaged(f"{CONFIG} lacks the settings {', '.join(missing)}: restore it from "
                      "a copy")
    return meta


def _lock_is_plain(folder: Path) -> bool:
    try:
        st = os.lstat(folder / LOCK)
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and st.st_nlink == 1


def run_state(folder: Path) -> tuple[str, str]:
    """(state, why) of a run: see the module's docstring."""
    if _lock_is_plain(folder):
        pid = lock_holder(folder)
        if pid is not None:
            return "running", f"process {pid}"
    try:
        result = read_json(folder, RESULT)
        stop = read_json(folder, STOP)
    except Damaged as exc:
        return "damaged", str(exc)
    if isinstance(result, dict) and result.get("status") in ENDED:
        if result["status"] != "cannot_reach":
            return result["status"], ""
        why = result.get("why")  # the search's reason, when it has one (result.json)
        return "cannot_reach", "this robot cannot make the requested stroke" + (
            f": {why}" if isinstance(why, str) and why else "")
    if isinstance(stop, dict) and stop.get("reason") == "hardware_fault":
        return "hardware_fault", str(stop.get("message", ""))
    return "stopped", "" if not isinstance(stop, dict) else str(stop.get("message", ""))


def load_result(folder: Path) -> dict | None:
    """result.json of a run that ended, else None (Damaged if it is not readable)."""
    result = read_json(folder, RESULT)
    return result if isinstance(result, dict) else None


_counts: dict[Path, tuple[int, int, int]] = {}


def _count_lines(folder: Path, name: str) -> int:
    """Complete lines of a growing record; only the bytes added since the last call are
    read (the count is kept per path, by inode and size)."""
    path = folder / name
    try:
        with open_in_run(folder, name) as f:
            st = os.fstat(f.fileno())
            ino, size, n = _counts.get(path, (st.st_ino, 0, 0))
            if ino != st.st_ino or st.st_size < size:
                size, n = 0, 0
            f.seek(size)
            for chunk in iter(lambda: f.read(1 << 20), b""):
                n += chunk.count(b"\n")
                size += len(chunk)
    except OSError:
        return 0
    _counts[path] = (st.st_ino, size, n)
    return n


def _stat_key(path: Path | str) -> tuple | None:
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns, st.st_nlink, st.st_mode


def _list_signature(folder: str) -> tuple | None:
    """What changes when a run's list entry may: the folder (files made, replaced or
    removed: result.json, stop.json, a resumed run's repaired records), the growing
    generations.csv and the lock file (rewritten by each process taking the lock)."""
    try:
        st = os.stat(folder)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode):
        return None
    sep = os.sep
    return (st.st_mtime_ns, st.st_ino) + tuple(_stat_key(folder + sep + n)
                                               for n in (CONFIG, CSV, LOCK))


def _entry(name: str, folder: Path) -> dict[str, Any]:
    out = {"name": name, "task": None, "robot": None, "generations": 0,
           "mtime": _mtime(folder)}
    try:
        cfg = load_meta(folder)["config"]
    except Damaged as exc:
        return {**out, "state": "damaged", "why": str(exc)}
    state, why = run_state(folder)
    return {**out, "state": state, "why": why, "task": cfg.get("task"),
            "robot": cfg.get("robot"), "generations": _count_lines(folder, NETS)}


class RunList:
    """The runs in ``root`` (or just ``only``) for the page, kept between calls: a run's
    entry is read again only when its signature (:func:`_list_signature`) changed or it
    was running, so listing thousands of ended runs costs a few stats each."""

    def __init__(self, root: Path, only: str | None = None):
        self.root, self.only = Path(root), only
        self._entries: dict[str, tuple[tuple, dict[str, Any]]] = {}
        self._damaged: dict[str, tuple[tuple | None, str]] = {}
        self._lock = threading.Lock()
        self.reads = 0  # entries read from the files (the rest came from the cache)

    def note_damaged(self, name: str, folder: Path, why: str) -> None:
        """A run found damaged when it was read whole (:class:`RunWatch`: a row the list
        does not read): listed as damaged until its files change."""
        with self._lock:
            self._damaged[name] = (_list_signature(str(folder)), why)

    def runs(self) -> list[dict[str, Any]]:
        """Every run: name, state, why, generations, task, robot, mtime; newest first."""
        with self._lock:
            return self._scan()

    def _names(self) -> list[tuple[str, bool]]:
        """(name, is a symlink) of each entry of the runs folder (or the one run)."""
        if self.only is not None:
            return [(self.only, True)]
        try:
            with os.scandir(self.root) as it:
                return sorted((e.name, e.is_symlink()) for e in it)
        except OSError:
            return []

    def _scan(self) -> list[dict[str, Any]]:
        try:
            real = str(self.root.resolve())
        except (OSError, RuntimeError):
            return []
        fresh: dict[str, tuple[tuple, dict[str, Any]]] = {}
        for name, link in self._names():
            if link or not _NAME.fullmatch(name):  # a link: resolved and checked
                try:
                    where = str(run_folder(self.root, name))
                except BadInput:
                    continue
            else:
                where = real + os.sep + name
            sig = _list_signature(where)
            if sig is None or sig[2] is None:  # not a folder, or no config.json: not a run
                continue
            old = self._entries.get(name)
            if old is not None and old[0] == sig and old[1]["state"] != "running":
                fresh[name] = old
                continue
            self.reads += 1
            fresh[name] = (sig, _entry(name, Path(where)))
        for name, (sig, why) in list(self._damaged.items()):
            if name in fresh and fresh[name][0] == sig:
                fresh[name] = (sig, {**fresh[name][1], "state": "damaged", "why": why})
            else:
                del self._damaged[name]  # changed since (repaired?): read as it is now
        self._entries = fresh
        out = [e for _, e in fresh.values()]
        out.sort(key=lambda r: (-r["mtime"], r["name"]))
        return out


def _mtime(folder: Path) -> float:
    times = [os.lstat(folder / n).st_mtime for n in (CONFIG, CSV, NETS)
             if os.path.lexists(folder / n)]
    return max(times, default=0.0)


def _plot_columns(meta: dict) -> list[str]:
    cols = meta["columns"]
    err = cols[3:cols.index("loss")]
    extra = [c for c in ("dx_cm", "true_dx_cm", "dheading_deg", "true_dheading_deg")
             if c in cols]
    return ["generation", "servo1_deg", "servo2_deg"] + err + extra


def figure_spec(meta: dict) -> dict[str, Any]:
    """What the page's Figs 7-10 draw besides the rows: required angles or displacement,
    the error columns and their tolerances (as onearm report's figures), and each
    column's label in words with its unit (the generation table's titles)."""
    cfg, cols = meta["config"], meta["columns"]
    err = cols[3:cols.index("loss")]
    req = cfg.get("required_dx_cm") if cfg.get("task") == "crawl" else None
    head, _ = table_cells(meta, [])
    labels = dict(zip(table_columns(meta), head))
    return {"errors": err, "tolerances": tolerances(cfg, err),
            "target": cfg.get("target") if cfg.get("task") == "target" else None,
            "required_dx_cm": req, "tolerance": cfg.get("tolerance"),
            "physical": "dx_cm" in cols, "task": cfg.get("task"),
            "labels": {c: labels.get(c, c) for c in _plot_columns(meta)},
            "title": f"H={cfg.get('hidden')}, lr={cfg.get('lr')}, {cfg.get('optimizer')}, "
                     f"tolerance={cfg.get('tolerance')}"}


def stroke_view(rec: dict[str, Any], row: dict[str, str] | None) -> dict[str, Any] | None:
    """The last main stroke of a generation's record as side-view frames (m) for the page:
    the traced stroke subsampled to at most STROKE_FRAMES frames, or the arm held at the
    measured angles for a robot that traces no motion."""
    main = [d for d in rec.get("strokes", []) if (d.get("trace") or {}).get("time_s")]
    main = [d for d in main if d.get("kind") == "main"] or main[-1:]
    if main:
        tr = main[-1]["trace"]
        s = make_stroke(int(rec["generation"]), main[-1], 0, tr,
                        None if "tip_xyz_m" in tr else arm_geometry())
    else:
        angles = rec.get("angles_deg") or []
        if len(angles) < 2 or any(a is None for a in angles[:2]):
            return None
        s = pose_of_angles(int(rec["generation"]), angles)
    step = max(1, math.ceil(s.n / STROKE_FRAMES))
    idx = list(range(0, s.n, step))
    if idx[-1] != s.n - 1:
        idx.append(s.n - 1)
    key = s.key_sample()
    views = side_views(s, idx)

    def num(k: str) -> float | None:
        try:
            v = float(row[k]) if row and row.get(k, "") != "" else None
        except ValueError:
            return None
        return v if v is None or math.isfinite(v) else None

    return {"generation": s.generation, "traced": s.n > 1, "posed": s.posed,
            "frames": [{**{k: v[j] for k, v in views.items()}, "t": round(float(s.t[i]), 3),
                        "contact": bool(s.contact[i]),
                        "servo_deg": [round(float(v), 2) for v in s.servo_deg[i]],
                        "x": round(float(s.chassis[i, 0]), 5)} for j, i in enumerate(idx)],
            "key": idx.index(min(idx, key=lambda i: abs(i - key))),
            "angles_deg": [num("servo1_deg"), num("servo2_deg")],
            "dx_cm": num("dx_cm"), "true_dx_cm": num("true_dx_cm"),
            "dheading_deg": num("dheading_deg"), "true_dheading_deg": num("true_dheading_deg"),
            "plate_m": PLATE_XY}


class Follow(Tail):
    """The complete lines appended to one of a run's growing records since the last call
    (:class:`onearm.reports.records.Tail`), at most CHUNK_BYTES a call, opened with
    :func:`open_in_run`; Damaged for a link, a special file or a line over CHUNK_BYTES."""

    def __init__(self, folder: Path, name: str):
        super().__init__(folder / name, self._open, CHUNK_BYTES)
        self.folder, self.name = folder, name

    def _open(self) -> BinaryIO:
        try:
            return open_in_run(self.folder, self.name)
        except FileNotFoundError:
            raise
        except OSError as exc:
            raise Damaged(f"{self.name} {_why(exc)}") from None

    def read(self, keep_last_only: bool = False) -> tuple[list[bytes], bool, bool]:
        try:
            return super().read(keep_last_only)
        except LineTooLong:
            raise Damaged(f"{self.name} has a line over {self.chunk_bytes} bytes: not "
                          "onearm's") from None


class RunWatch:
    """Follows one run folder; :meth:`poll` says what changed since the last call."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.meta: dict | None = None
        self.stroke: dict[str, Any] | None = None
        self.state: tuple[str, str] = ("stopped", "")
        self.result: dict | None = None
        self.report: list[dict[str, Any]] = []
        self.damaged: str | None = None
        self._nets = Follow(folder, NETS)
        self._stat: tuple = ()
        self._stroke_at = -math.inf
        self._stroke_due = False
        self._restart()

    def _restart(self, reader: bool = True) -> None:
        if reader:
            self._csv = Follow(self.folder, CSV)
        self.header: list[str] | None = None
        self.n = 0  # complete generation rows read
        self.stride = 1  # every stride-th generation is kept for the figures
        self.plot_rows: list[list[str]] = []
        self.table_rows: dict[int, dict[str, str]] = {}  # the paper's rows, by generation
        self.last_row: dict[str, str] | None = None

    def _signature(self) -> tuple:
        return tuple(_stat_key(self.folder / n) for n in (CONFIG, CSV, NETS, RESULT, STOP,
                                                           LOCK))

    def poll(self) -> dict[str, Any] | None:
        """None if nothing changed; else ``{"reset": bool, "rows": [...new plot rows...],
        ...}`` with the fields of :meth:`snapshot` that changed (``reset`` means the rows
        start over: the records were rewritten, thinned out or found damaged)."""
        sig = self._signature()
        if self.damaged is not None:
            if sig == self._stat:
                return None
            self.damaged, self.meta = None, None  # changed: read again from the start
            self._restart()
        try:
            return self._poll(sig)
        except Damaged as exc:
            self.damaged, self.meta, self._stat = str(exc), None, sig
            self.state, self.stroke = ("damaged", self.damaged), None
            self._restart()
            return {"reset": True, "rows": [], "state": "damaged", "why": self.damaged}

    def _poll(self, sig: tuple) -> dict[str, Any] | None:
        state = run_state(self.folder) if is_run(self.folder) else ("starting", "")
        if state[0] == "damaged":
            raise Damaged(state[1])
        report = self._report_files()
        now = time.monotonic()
        stroke_now = self._stroke_due and now - self._stroke_at >= STROKE_EVERY_S
        if (sig == self._stat and state == self.state and report == self.report
                and not stroke_now):
            return None
        if sig[2] != (self._stat[2] if self._stat else None):
            self._stroke_due = True
        stroke_now = self._stroke_due and now - self._stroke_at >= STROKE_EVERY_S
        self._stat = sig
        out: dict[str, Any] = {"reset": False, "rows": []}
        if self.meta is None:
            if not is_run(self.folder):
                self.state = state
                return {"reset": False, "rows": [], "state": state[0], "why": state[1]}
            self.meta = load_meta(self.folder)
            out["reset"] = True
        first = len(self.plot_rows)
        more = True
        while more:
            lines, restarted, more = self._csv.read()
            if restarted:  # read again from the start: these lines are its first
                self._restart(reader=False)
                first = 0
                out["reset"] = True
            if lines and self.header is None:
                self.header = next(csv.reader([lines[0].decode("utf-8", errors="replace")]))
                if self.header[:1] != ["generation"]:
                    raise Damaged(f"{CSV} has no header line of onearm's columns")
                lines = lines[1:]
            if lines and self._take(lines):
                out["reset"] = True
        if not out["reset"]:
            out["rows"] = self.plot_rows[first:]
        self._stroke(stroke_now, now, out)
        self.state, self.result, self.report = state, load_result(self.folder), report
        out.update(self._head())
        return out

    def _row(self, line: bytes, k: int) -> dict[str, str]:
        """Generation k's row, checked: as many cells as columns, the generation k, a
        number (or nothing) in every other cell."""
        cells = next(csv.reader([line.decode("utf-8", errors="replace")]), [])
        if len(cells) != len(self.header):
            raise Damaged(f"{CSV} row {k} has {len(cells)} cells for {len(self.header)} "
                          "columns: the records were edited or damaged; restore the file "
                          "or start a new run")
        if cells[0] != str(k):
            raise Damaged(f"{CSV} row {k}: generation {cells[0]!r} is not {k}: the records "
                          "were edited or damaged; restore the file or start a new run")
        for col, v in zip(self.header[1:], cells[1:]):
            if v != "":
                try:
                    float(v)
                except ValueError:
                    raise Damaged(f"{CSV} row {k}: {col} {v!r} is not a number: the records "
                                  "were edited or damaged; restore the file or start a new "
                                  "run") from None
        return dict(zip(self.header, cells))

    def _take(self, lines: list[bytes]) -> bool:
        """Read new generation lines; only the rows kept (figures, table, the last) are
        parsed. True if the figures' rows were thinned out (sent again whole)."""
        thinned = False
        cols = _plot_columns(self.meta)
        last = len(lines) - 1
        for j, line in enumerate(lines):
            k = self.n + 1
            plot = (k - 1) % self.stride == 0
            if plot or j == last or k in PAPER_ROWS:
                row = self._row(line, k)
                if plot:
                    self.plot_rows.append([row.get(c, "") for c in cols])
                if k in PAPER_ROWS:
                    self.table_rows[k] = row
                if j == last:
                    self.last_row = row
            self.n = k
            if len(self.plot_rows) > MAX_POINTS:
                self.stride *= 2
                self.plot_rows = [r for r in self.plot_rows
                                  if (int(r[0]) - 1) % self.stride == 0]
                thinned = True
        return thinned

    def _stroke(self, stroke_now: bool, now: float, out: dict[str, Any]) -> None:
        nets: list[bytes] = []
        if stroke_now:  # only the last complete line, read backwards from the end
            nets, _, _ = self._nets.read(keep_last_only=True)
            self._stroke_due = False
            if nets:
                self._stroke_at = now
        if not nets:
            return
        try:
            rec = json.loads(nets[-1])
            g = int(rec["generation"])
            row = self.last_row if g == self.n else self.table_rows.get(g)
            self.stroke = stroke_view(rec, row)
            out["stroke"] = self.stroke
        except (ValueError, KeyError, TypeError, IndexError, AttributeError):
            pass  # a line written by something else than onearm: not drawn

    def _head(self) -> dict[str, Any]:
        rows = [self.table_rows[g] for g in sorted(self.table_rows) if g < self.n]
        rows += [self.last_row] if self.last_row is not None and self.n else []
        try:
            head, body = table_cells(self.meta, rows)
            text = summary(self.meta, range(self.n), self.result)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise Damaged(f"{CONFIG} or {RESULT} does not hold what onearm writes "
                          f"({type(exc).__name__}: {exc})") from None
        return {"state": self.state[0], "why": self.state[1], "summary": text,
                "table": {"head": head, "rows": body}, "report": self.report,
                "generations": self.n, "stride": self.stride}

    def snapshot(self) -> dict[str, Any]:
        """Everything the page shows of the run (after a :meth:`poll`)."""
        if self.meta is None:
            return {"name": self.folder.name, "state": self.state[0], "why": self.state[1],
                    "ready": False}
        return {"name": self.folder.name, "ready": True, "config": self.meta["config"],
                "onearm_version": self.meta.get("onearm_version"),
                "columns": _plot_columns(self.meta), "figure": figure_spec(self.meta),
                "rows": self.plot_rows, "stroke": self.stroke, **self._head()}

    def _report_files(self) -> list[dict[str, Any]]:
        out = []
        for n in REPORT_FILES:
            try:
                st = os.lstat(self.folder / "report" / n)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode) and st.st_nlink == 1:
                out.append({"name": n, "version": st.st_mtime_ns})
        return out
