"""Reading a run's records back: config.json, generations.csv and result.json, for every report, figure, animation and the live page."""

from __future__ import annotations

import json
import math
from pathlib import Path

from onearm.errors import BadInput
from onearm.learner.runlog import CONFIG, RESULT, read_rows


def load_run(run_dir: str | Path) -> tuple[dict, list[dict[str, str]], dict | None]:
    """(config.json contents, generations.csv rows, result.json or None)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise BadInput(f"{str(run_dir)!r} is not a directory: give a run directory")
    try:
        meta = json.loads((run_dir / CONFIG).read_text())
    except FileNotFoundError:
        raise BadInput(f"{str(run_dir)!r} holds no config.json: not an onearm run") from None
    except (OSError, json.JSONDecodeError):
        raise BadInput(f"{str(run_dir / CONFIG)!r} is corrupt: restore it from a copy; "
                       "without it the run cannot be read") from None
    rows = read_rows(run_dir)
    _check_rows(run_dir, rows)
    result = None
    if (run_dir / RESULT).exists():
        try:
            result = json.loads((run_dir / RESULT).read_text())
        except (OSError, json.JSONDecodeError):
            result = None
    return meta, rows, result



def _check_rows(run_dir: Path, rows: list[dict[str, str]]) -> None:
    """Every row numbered 1, 2, ... with a number (or nothing) in each column; else one
    BadInput naming the file, the row and the column."""
    path = str(run_dir / "generations.csv")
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


def floats(rows: list[dict[str, str]], col: str) -> list[float]:
    return [float(r[col]) if r.get(col, "") != "" else math.nan for r in rows]

