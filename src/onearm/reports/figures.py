"""Figures like the paper's, drawn from run records with headless matplotlib.

On a physical robot (sim, pi) a generation makes more than one stroke: the exploration
strokes before the first generation, the gradient probes after a generation's stroke, the
confirmation repeats of a stroke inside the tolerance band. networks.jsonl records each
one (its ``measured`` list); the figures draw every stroke, each kind with its own marker,
the strokes of a generation spread across it in the order they were made (the
generation's own stroke on the whole number). A stroke inside the band that did not end
the run is ringed, with the reason (a repeat outside the band, the repeats' mean off
centre) written beside it.
"""

from __future__ import annotations

import math
from pathlib import Path

from onearm.errors import require
from onearm.records import atomic_path, error_columns
from onearm.reports.records import floats
from onearm.tasks.physical import CENTRES, MOTION_STREAK, TARGET_CENTRE

#: The strokes of a generation other than its own lie within this distance of it on the
#: generation axis (those made before it to the left, after it to the right).
SPREAD = 0.42

#: How each kind of stroke is drawn: (legend label, marker, colour, size).
KINDS = {"explore": ("exploration stroke", "x", "0.45", 22),
         "probe": ("gradient probe", "^", "tab:purple", 20),
         "confirm": ("confirmation repeat", "D", "tab:green", 18)}

#: Axis and legend labels of the error columns, with units.
ERROR_LABELS = {"error1_deg": "servo 1 error, required - reached (°)",
                "error2_deg": "servo 2 error, required - reached (°)",
                "error_dx_cm": "forward error, required - measured (cm)",
                "error_heading_deg": "heading error, required - measured (°)"}

#: The measured quantity of each physical error column: (row column, index in a stroke's
#: ``measured`` list, words, unit).
MEASURED = {"error_dx_cm": ("dx_cm", 0, "forward displacement per stroke", "cm"),
            "error_heading_deg": ("dheading_deg", 2, "heading change per stroke", "°")}

#: At most this many ringed strokes get their reason written beside them.
MAX_NOTES = 3


def _plt():
    mpl = require("matplotlib", "plots")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _integer_ticks(ax) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def stroke_positions(strokes: list[dict], g: int) -> list[float]:
    """Where each stroke of generation ``g`` goes on the generation axis: the main stroke
    at ``g``, those before it evenly in [g - SPREAD, g), those after it in (g, g + SPREAD]."""
    main = next((i for i, s in enumerate(strokes) if s["kind"] == "main"), len(strokes))
    before, after = main, len(strokes) - main - 1
    pos = []
    for i in range(len(strokes)):
        if i < main:
            pos.append(g - SPREAD * (before - i) / before)
        elif i == main:
            pos.append(float(g))
        else:
            pos.append(g + SPREAD * (i - main) / max(after, 1))
    return pos


def _value(stroke: dict, index: int) -> float:
    v = stroke["measured"][index]
    return math.nan if v is None else float(v)


def not_ended_reason(cfg: dict, row: dict[str, str], strokes: list[dict], tols: dict,
                     err_cols: list[str]) -> str | None:
    """Why generation ``row``'s stroke, inside the tolerance band on every error, did not
    end the run (None if it is outside the band, ended the run, or has no measured
    strokes). The reasons are the loop's
    (:func:`onearm.learner.strategies.confirm.confirm`): a repeat outside the band, a
    repeat that could not be measured, the mean of the stroke and its repeats further from
    the request than the task's bound (``tasks.physical.CENTRES``) of the tolerance; else
    the motion input's streak."""
    cols = [c for c in err_cols if c in MEASURED and row.get(MEASURED[c][0], "") != ""]
    errs = {c: float(row[c]) if row.get(c, "") != "" else math.nan for c in cols}
    if not cols or not all(math.isfinite(e) and abs(e) <= tols[c] for c, e in errs.items()):
        return None
    required = {c: float(row[MEASURED[c][0]]) + errs[c] for c in cols}
    confirms = [s for s in strokes if s["kind"] == "confirm"]
    scaled = [[errs[c] / tols[c] for c in cols]]
    for k, s in enumerate(confirms, start=1):
        e = [required[c] - _value(s, MEASURED[c][1]) for c in cols]
        if not all(math.isfinite(v) for v in e):
            continue
        for c, v in zip(cols, e):
            if abs(v) > tols[c]:
                unit = MEASURED[c][3]
                return (f"repeat {k} outside the band: {required[c] - v:.2f} {unit}"
                        if unit == "cm" else f"repeat {k} outside the band: heading "
                        f"{required[c] - v:.2f}°")
        scaled.append([v / tols[c] for c, v in zip(cols, e)])
    if confirms and len(scaled) - 1 < int(cfg.get("confirm_strokes", 0)):
        return "a repeat could not be measured"
    if len(scaled) > 1:
        centres = CENTRES.get(cfg.get("task"), {})
        for j, c in enumerate(cols):
            mean = sum(s[j] for s in scaled) / len(scaled)
            centre = centres.get(c, TARGET_CENTRE)
            if abs(mean) > centre:
                unit = MEASURED[c][3]
                return (f"the mean of the stroke and its {len(scaled) - 1} repeats is "
                        f"{abs(mean) * tols[c]:.2f} {unit} off, beyond ±{centre * tols[c]:g}"
                        f" {unit}")
    if cfg.get("input_mode") == "motion":
        return f"the motion input ends a run after {MOTION_STREAK} such generations in a row"
    return "inside the band but not confirmed"


def write_figures(meta: dict, rows: list[dict[str, str]], out: Path,
                  strokes: dict[int, list[dict]] | None = None,
                  result: dict | None = None) -> list[Path]:
    """evolution.png (servo angles per generation against the required ones, Figs 7 and 9;
    on physical robots also the task's measured motion of every stroke) and errors.png
    (generation-error scatter plot, Figs 8 and 10, every stroke's error). ``strokes``
    (:func:`onearm.reports.records.load_strokes`) and ``result`` (result.json) add the
    strokes besides each generation's own and the run's end."""
    plt = _plt()
    cfg = meta["config"]
    strokes = strokes or {}
    gens = floats(rows, "generation")
    cols = meta["columns"]
    err_cols = error_columns(cols)
    tols = tolerances(cfg, err_cols)
    physical = "dx_cm" in cols
    motion_cols = [c for c in err_cols if c in MEASURED and physical]
    # the task's own quantity: the crawl's distance, the turn's heading
    shown = motion_cols[:1] if cfg["task"] != "turn" else [c for c in motion_cols
                                                           if c == "error_heading_deg"]
    reasons = {int(r["generation"]): not_ended_reason(cfg, r, strokes.get(int(r["generation"]),
                                                                          []), tols, err_cols)
               for r in rows} if physical else {}
    if result is not None and result.get("status") == "converged" and rows:
        reasons.pop(int(rows[-1]["generation"]), None)  # it ended the run
    reasons = {g: why for g, why in reasons.items() if why is not None}
    paths = []

    n_panels = 1 + len(shown)
    fig, axes = plt.subplots(n_panels, 1, figsize=(7.5, 4.2 + 3.4 * len(shown)), sharex=True,
                             squeeze=False)
    ax = axes[0, 0]
    reached = "" if cfg.get("robot", "kinematic") == "kinematic" else " reached"
    for k, color in ((1, "tab:blue"), (2, "tab:orange")):
        ax.plot(gens, floats(rows, f"servo{k}_deg"), "o-", ms=3, color=color,
                label=f"servo {k}{reached}")
        if cfg["task"] == "target":
            ax.axhline(cfg["target"][k - 1], color=color, ls="--", lw=1,
                       label=f"required {k}: {cfg['target'][k - 1]:g}°")
    ax.set_ylabel(f"servo angle{reached} (degrees)")
    ax.set_title(f"Evolution of the neural network (H={cfg['hidden']}, lr={cfg['lr']}, "
                 f"{cfg['optimizer']}, tolerance={cfg['tolerance']:g})")
    ax.grid(alpha=0.3)
    _legend(ax)
    for i, c in enumerate(shown, start=1):
        _motion_panel(axes[i, 0], cfg, rows, gens, strokes, c, tols[c], reasons, result)
    axes[-1, 0].set_xlabel(_generation_label(strokes))
    _integer_ticks(axes[-1, 0])
    paths.append(_save(fig, out / "evolution.png"))

    fig, axes = plt.subplots(len(err_cols) if physical else 1, 1, squeeze=False, sharex=True,
                             figsize=(7.5, 3.4 * len(err_cols) if physical else 4.2))
    for i, (c, marker) in enumerate(zip(err_cols, ("o", "s", "^", "v"))):
        ax = axes[i if physical else 0, 0]
        ax.scatter(gens, floats(rows, c), s=14, marker=marker, zorder=3,
                   label=("the generation's stroke" if c in MEASURED
                          else ERROR_LABELS.get(c, c)))
        if c in MEASURED:
            _other_strokes(ax, rows, strokes, c, error=True)
            _ring(ax, rows, reasons, c)
        ax.axhline(0, color="k", lw=0.8)
        if i == 0 or physical:
            unit = "cm" if c.endswith("_cm") else "°"
            ax.axhspan(-tols[c], tols[c], color="tab:green", alpha=0.15,
                       label=f"tolerance ±{tols[c]:g} {unit}")
        ax.set_ylabel("error, required - reached (degrees)" if not physical
                      else ERROR_LABELS.get(c, c))
        ax.grid(alpha=0.3)
        _legend(ax)
    axes[0, 0].set_title("Generation error scatter plot")
    axes[-1, 0].set_xlabel(_generation_label(strokes))
    _integer_ticks(axes[-1, 0])
    paths.append(_save(fig, out / "errors.png"))
    plt.close("all")
    return paths


def _generation_label(strokes: dict) -> str:
    if any(len(v) > 1 for v in strokes.values()):
        return "generation (its other strokes beside it, in the order made)"
    return "generation"


def _motion_panel(ax, cfg: dict, rows, gens, strokes, col: str, tol: float, reasons: dict,
                  result: dict | None) -> None:
    """The measured motion of the task (every stroke), the truth, the request's band, the
    strokes inside the band that did not end the run, and how the run ended."""
    value, _, words, unit = MEASURED[col]
    ax.plot(gens, floats(rows, value), "o-", ms=4, zorder=3, color="tab:blue",
            label="the generation's stroke, measured (IMU)")
    ax.plot(gens, floats(rows, "true_" + value), "s--", ms=3, alpha=0.6, color="tab:cyan",
            label="the generation's stroke, true")
    _other_strokes(ax, rows, strokes, col, error=False)
    required = [v + e for v, e in zip(floats(rows, value), floats(rows, col))]
    known = [r for r in required if math.isfinite(r)]
    if known and cfg.get("input_mode") != "motion":
        req = known[-1]
        ax.axhspan(req - tol, req + tol, color="tab:green", alpha=0.15,
                   label=f"required {req:g} ± {tol:g} {unit}")
    elif known:  # the motion input: a request per generation
        ax.errorbar(gens, required, yerr=tol, fmt="none", ecolor="tab:green", alpha=0.6,
                    capsize=3, label=f"this generation's request ± {tol:g} {unit}")
    _ring(ax, rows, reasons, col, notes=True)
    if result is not None and rows:
        last = rows[-1]
        status = result.get("status", "")
        label = {"converged": "ended: converged", "not_converged": "ended: not converged",
                 "cannot_reach": "ended: cannot reach"}.get(status, f"ended: {status}")
        ax.plot([float(last["generation"])], [float(last[value]) if last[value] else math.nan],
                "*", ms=15, color="gold" if status == "converged" else "tab:red",
                mec="k", zorder=4, label=label)
    ax.set_ylabel(f"{words} ({'degrees' if unit == '°' else unit})")
    ax.grid(alpha=0.3)
    _legend(ax)


def _legend(ax) -> None:
    """The legend beside the axes, where it hides no stroke."""
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)


def _other_strokes(ax, rows, strokes: dict, col: str, error: bool) -> None:
    """Every stroke of each generation besides its own, a marker per kind; as its error
    against the generation's request when ``error``, else as measured."""
    value, index, _, _ = MEASURED[col]
    by_kind: dict[str, tuple[list[float], list[float]]] = {k: ([], []) for k in KINDS}
    for r in rows:
        g = int(r["generation"])
        made = strokes.get(g, [])
        err = float(r[col]) if r.get(col, "") != "" else math.nan
        req = float(r[value]) + err if r.get(value, "") != "" else math.nan
        for s, x in zip(made, stroke_positions(made, g)):
            if s["kind"] not in by_kind:
                continue
            v = _value(s, index)
            by_kind[s["kind"]][0].append(x)
            by_kind[s["kind"]][1].append(req - v if error else v)
    for kind, (xs, ys) in by_kind.items():
        if xs:
            label, marker, color, size = KINDS[kind]
            ax.scatter(xs, ys, marker=marker, color=color, s=size, alpha=0.8, zorder=2,
                       label=label)


def _ring(ax, rows, reasons: dict, col: str, notes: bool = False) -> None:
    """A red ring round each generation's stroke inside the band that did not end the
    run; with ``notes``, the reason beside the first MAX_NOTES of them."""
    if not reasons:
        return
    value = MEASURED[col][0]
    source = value if notes else col
    pts = [(int(r["generation"]), float(r[source])) for r in rows
           if int(r["generation"]) in reasons and r.get(source, "") != ""]
    if not pts:
        return
    gs, ys = zip(*pts)
    ax.scatter(gs, ys, s=170, facecolors="none", edgecolors="tab:red", linewidths=1.5,
               zorder=5, label="inside the band, did not end the run")
    if notes:  # under the axis label: why each ringed stroke did not end the run
        lines = [f"generation {g}: {reasons[g]}" for g, _ in pts[:MAX_NOTES]]
        if len(pts) > MAX_NOTES:
            lines.append(f"and {len(pts) - MAX_NOTES} more ringed generations")
        ax.text(0.0, -0.2, "ringed, did not end the run:\n" + "\n".join(lines),
                transform=ax.transAxes, va="top", fontsize=8, color="tab:red")


def tolerances(cfg: dict, err_cols: list[str]) -> dict[str, float]:
    """The tolerance band of each error column (the crawl's heading has its own)."""
    out = {}
    for c in err_cols:
        if c == "error_heading_deg" and cfg["task"] == "crawl":
            out[c] = cfg["heading_tolerance_deg"]
        else:
            out[c] = cfg["tolerance"]
    return out


def _save(fig, path: Path) -> Path:

    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    return path
