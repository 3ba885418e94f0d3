"""Reports made from a run directory alone: the paper's generation table and figures."""

from __future__ import annotations

from pathlib import Path

from onearm.errors import BadInput
from onearm.records import BASE_COLUMNS, atomic_write, error_columns
from onearm.reports.figures import write_figures
from onearm.reports.records import load_run, load_strokes

#: The generations Tables 3 and 4 of the paper show (plus the last one).
PAPER_ROWS = (1, 2, 3, 4, 5, 10, 15, 20, 30, 50, 75, 100)

_TITLES = {"servo1_deg": "Servo 1 (°)", "servo2_deg": "Servo 2 (°)",
           "error1_deg": "Error 1 (°)", "error2_deg": "Error 2 (°)",
           "error_dx_cm": "Error dx (cm)", "error_heading_deg": "Error heading (°)",
           "dx_cm": "dx measured (cm)", "true_dx_cm": "dx true (cm)",
           "dheading_deg": "heading measured (°)", "true_dheading_deg": "heading true (°)",
           "trials": "Strokes"}

#: Columns of physical tasks shown beside the errors: what the IMU measured, the truth.
_MOTION = ("dx_cm", "true_dx_cm", "dheading_deg", "true_dheading_deg", "trials")


def table_columns(meta: dict) -> list[str]:
    cols = meta["columns"]
    return (BASE_COLUMNS + error_columns(cols)
            + [c for c in _MOTION if c in cols and "dx_cm" in cols])


def _title(col: str, meta: dict) -> str:
    """A column's title; on robots with real servos (sim, pi) the servo angles are the
    reached ones, which may differ from the network's command."""
    robot = meta.get("config", {}).get("robot", "kinematic")
    if robot != "kinematic" and col in ("servo1_deg", "servo2_deg"):
        return f"Servo {col[5]} reached (°)"
    return _TITLES.get(col, col)


def _cell(v: str) -> str:
    if v == "":
        return ""
    if v.lstrip("-").isdigit():  # counts: generations, strokes
        return v
    try:
        return f"{float(v):.3f}"
    except ValueError:
        return v


def table_cells(meta: dict, rows: list[dict[str, str]]) -> tuple[list[str], list[list[str]]]:
    """(header, rows of cells) of the generation table: the paper's rows (1-5, 10, 15,
    20, 30, 50, 75, 100) and the last one; shared by the text report and the live page."""
    cols = table_columns(meta)
    head = ["Generation"] + [_title(c, meta) for c in cols[1:]]
    if not rows:
        return head, []
    last = int(rows[-1]["generation"])
    wanted = [g for g in PAPER_ROWS if g < last] + [last]
    # generation g is row g - 1 in a run's records; looked up only if that does not hold
    dense = all(rows[g - 1]["generation"] == str(g) for g in wanted if g <= len(rows))
    by_gen = ({g: rows[g - 1] for g in wanted} if dense and last == len(rows)
              else {int(r["generation"]): r for r in rows})
    return head, [[str(g)] + [_cell(by_gen[g][c]) for c in cols[1:]] for g in wanted]


def generation_table(meta: dict, rows: list[dict[str, str]]) -> str:
    """Markdown table of the paper's rows (1-5, 10, 15, 20, 30, 50, 75, 100, last)."""
    if not rows:
        return "(no generation completed yet)\n"
    head, body = table_cells(meta, rows)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines) + "\n"


def summary(meta: dict, rows: list[dict[str, str]], result: dict | None) -> str:
    c = meta["config"]
    head = (f"run: robot {c['robot']}, task {c['task']}, hidden {c['hidden']}, lr {c['lr']}, "
            f"tolerance {c['tolerance']}, optimizer {c['optimizer']}, schedule {c['schedule']}, "
            f"angle range {c['angle_range']}, seed {c['seed']}")
    if c["task"] == "target":
        head += f", target {c['target'][0]:g} {c['target'][1]:g} deg"
    elif c["task"] == "crawl":
        req = c.get("required_dx_cm")
        head += (f", distance {'max' if req is None else f'{req:g} cm'} per stroke, heading "
                 f"within {c['heading_tolerance_deg']:g} deg, gradient {c['gradient']}")
    elif c["task"] == "turn":
        head += f", turn {c['turn_deg']:g} deg per stroke, gradient {c['gradient']}"
    if result is None:
        end = f"in progress or interrupted after {len(rows)} generations (resumable)"
    else:
        n = result["generations"]
        gens = f"{n} generation{'s' if n != 1 else ''}"
        end = (f"trained in {gens} ({result['trials']} strokes)"
               if result["status"] == "converged"
               else f"{result['status'].replace('_', ' ')} after {gens}"
               + (": the network saturated (an output pinned at 0 or 1)"
                  if result.get("reason") == "saturated" else "")
               + (f": {result['why']}" if result["status"] == "cannot_reach"
                  and isinstance(result.get("why"), str) and result["why"] else ""))
    return head + "\n" + end + "\n"


def report(run_dir: str | Path, plots: bool = True) -> str:
    """The text report; with ``plots``, also writes DIR/report/*.png and table.md."""
    run_dir = Path(run_dir)
    meta, rows, result = load_run(run_dir)
    text = summary(meta, rows, result) + "\n" + generation_table(meta, rows)
    if plots and rows:
        out = run_dir / "report"
        try:
            out.mkdir(exist_ok=True)
            atomic_write(out / "table.md", text)
            paths = write_figures(meta, rows, out, load_strokes(run_dir), result)
        except OSError as exc:
            raise BadInput(f"the report cannot be written into {str(out)!r} "
                           f"({(exc.strerror or type(exc).__name__).lower()}): make it a folder "
                           "you can write to, or give --no-plots") from None
        text += "\nfigures: " + ", ".join(str(p) for p in paths) + "\n"
    return text


