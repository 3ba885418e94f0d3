"""Reading a run's records back: config.json, generations.csv and result.json, for every report, figure, animation and the live page."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from onearm.errors import BadInput
from onearm.records import CONFIG, CSV, NETS, RESULT, read_rows


def load_run(run_dir: str | Path) -> tuple[dict, list[dict[str, str]], dict | None]:
    """(config.json contents, generations.csv rows, result.json or None)."""
    run_dir = Path(run_dir)
    meta = load_meta(run_dir)
    rows = read_rows(run_dir)
    _check_rows(run_dir, rows)
    return meta, rows, load_result(run_dir)


def load_meta(run_dir: str | Path) -> dict:
    """config.json of a run (the config, its columns, the onearm version)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise BadInput(f"{str(run_dir)!r} is not a directory: give a run directory")
    try:
        return json.loads((run_dir / CONFIG).read_text())
    except FileNotFoundError:
        raise BadInput(f"{str(run_dir)!r} holds no config.json: not an onearm run") from None
    except (OSError, json.JSONDecodeError):
        raise BadInput(f"{str(run_dir / CONFIG)!r} is corrupt: restore it from a copy; "
                       "without it the run cannot be read") from None


def load_result(run_dir: str | Path) -> dict | None:
    """result.json of a run that ended, else None (also for an unreadable one)."""
    try:
        return json.loads((Path(run_dir) / RESULT).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _check_rows(run_dir: Path, rows: list[dict[str, str]]) -> None:
    """Every row numbered 1, 2, ... with a number (or nothing) in each column; else one
    BadInput naming the file, the row and the column."""
    path = str(run_dir / CSV)
    for k, r in enumerate(rows, start=1):
        if None in r or any(v is None for v in r.values()):
            raise BadInput(f"{path!r} row {k} has {'more' if None in r else 'fewer'} cells than "
                           "columns: the records were edited or damaged; restore the file or "
                           "start a new run")
        for col, v in r.items():
            ok = True
            if v != "":
                try:
                    float(v)
                except ValueError:
                    ok = False
            if col == "generation":
                ok = v.isdigit() and int(v) == k
            if not ok:
                raise BadInput(f"{path!r} row {k}: {col} {v!r} is not a number"
                               f"{' in order' if col == 'generation' else ''}: the records "
                               "were edited or damaged; restore the file or start a new run")


def load_strokes(run_dir: str | Path) -> dict[int, list[dict]]:
    """Every stroke of a run by generation, in the order made, from networks.jsonl's
    ``measured`` lists: ``{generation: [{"kind": "explore" | "main" | "probe" | "confirm",
    "command_deg": [a1, a2], "measured": [dx_cm, dy_cm, dheading_deg]}, ...]}`` (None for
    a motion the robot could not measure). Empty for runs whose records hold no strokes
    (the kinematic robot) or no networks.jsonl; a torn last line is left out."""
    out: dict[int, list[dict]] = {}
    try:
        f = open(Path(run_dir) / NETS, encoding="utf-8")
    except OSError:
        return out
    with f:
        for line in f:
            if not line.endswith("\n"):
                break  # a line still being written
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                break
            if isinstance(rec, dict) and rec.get("measured"):
                out[int(rec["generation"])] = rec["measured"]
    return out


def floats(rows: list[dict[str, str]], col: str) -> list[float]:
    return [float(r[col]) if r.get(col, "") != "" else math.nan for r in rows]


class LineTooLong(ValueError):
    """A line longer than a :class:`Tail`'s ``chunk_bytes``."""


class Tail:
    """Reads the complete lines appended to a growing file since the last call, without
    reading a byte twice; a torn last line waits until its newline arrives. A file replaced
    (another inode) or cut shorter (a run's records repaired when it is resumed) is read
    again from its start, and :meth:`read` says so.

    ``opener`` opens the file for reading in binary (default ``open(path, "rb")``; the live
    page's opens it inside the run folder, refusing links); ``chunk_bytes`` caps the bytes
    one call reads (None: all that is there)."""

    def __init__(self, path: Path, opener: Callable[[], BinaryIO] | None = None,
                 chunk_bytes: int | None = None):
        self.path = path
        self.opener = opener or (lambda: open(self.path, "rb"))
        self.chunk_bytes = chunk_bytes
        self.offset = 0
        self.ino: int | None = None

    def read(self, keep_last_only: bool = False) -> tuple[list[bytes], bool, bool]:
        """(new complete lines, restarted, more to read: the chunk was full). With
        ``keep_last_only`` only the last new line is returned (read backwards from the
        end: the rest is skipped unread). LineTooLong if a chunk holds no newline."""
        try:
            f = self.opener()
        except FileNotFoundError:
            restarted = self.ino is not None
            self.offset, self.ino = 0, None
            return [], restarted, False
        with f:
            st = os.fstat(f.fileno())
            restarted = self.ino is not None and (st.st_ino != self.ino
                                                  or st.st_size < self.offset)
            if restarted or self.ino is None:
                self.offset, self.ino = 0, st.st_ino
            if st.st_size == self.offset:
                return [], restarted, False
            if keep_last_only:
                return self._last_line(f, st.st_size), restarted, False
            want = st.st_size - self.offset
            f.seek(self.offset)
            data = f.read(want if self.chunk_bytes is None else min(self.chunk_bytes, want))
        full = len(data) == self.chunk_bytes
        end = data.rfind(b"\n") + 1
        if end == 0 and full:
            raise LineTooLong(f"{self.path.name} has a line over {self.chunk_bytes} bytes")
        self.offset += end
        return data[:end].splitlines(), restarted, full

    def _last_line(self, f: BinaryIO, size: int) -> list[bytes]:
        """The last complete line in bytes [offset, size) of ``f``; moves the offset past
        it."""
        start = self.offset
        block, pos, buf = 1 << 16, size, b""
        while pos > start:  # find the last newline, then the one before it
            step = min(block, pos - start)
            pos -= step
            f.seek(pos)
            buf = f.read(step) + buf
            last = buf.rfind(b"\n")
            if last < 0:
                continue
            prev = buf.rfind(b"\n", 0, last)
            if prev >= 0 or pos == start:
                self.offset = pos + last + 1
                return [buf[prev + 1:last]]
        return []
