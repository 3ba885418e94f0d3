"""Figures like the paper's, drawn from run records with headless matplotlib."""

from __future__ import annotations

from pathlib import Path

from .errors import require
from .report import floats


def _plt():
    mpl = require("matplotlib", "plots")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_figures(meta: dict, rows: list[dict[str, str]], out: Path) -> list[Path]:
    """evolution.png (servo angles per generation against the required ones, Figs 7 and 9)
    and errors.png (generation-error scatter plot, Figs 8 and 10)."""
    plt = _plt()
    from .runlog import atomic_write  # noqa: F401  (figures are saved via temp + rename)

    cfg = meta["config"]
    gens = floats(rows, "generation")
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, color in ((1, "tab:blue"), (2, "tab:orange")):
        ax.plot(gens, floats(rows, f"servo{k}_deg"), color=color, label=f"servo {k}")
        if cfg["task"] == "target":
            ax.axhline(cfg["target"][k - 1], color=color, ls="--", lw=1,
                       label=f"required {k}: {cfg['target'][k - 1]:g}°")
    ax.set_xlabel("generation")
    ax.set_ylabel("servo angle (°)")
    ax.set_title(f"Evolution of the neural network (H={cfg['hidden']}, lr={cfg['lr']}, "
                 f"tolerance={cfg['tolerance']:g})")
    ax.grid(alpha=0.3)
    ax.legend()
    paths.append(_save(fig, out / "evolution.png"))

    err_cols = [c for c in meta["columns"][3:meta["columns"].index("loss")]]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for c, marker in zip(err_cols, ("o", "s", "^", "v")):
        ax.scatter(gens, floats(rows, c), s=10, marker=marker, label=c)
    ax.axhline(0, color="k", lw=0.8)
    tol = cfg["tolerance"]
    ax.axhspan(-tol, tol, color="tab:green", alpha=0.15, label=f"tolerance ±{tol:g}")
    ax.set_xlabel("generation")
    ax.set_ylabel("error (required - actual)")
    ax.set_title("Generation error scatter plot")
    ax.grid(alpha=0.3)
    ax.legend()
    paths.append(_save(fig, out / "errors.png"))
    plt.close("all")
    return paths


def _save(fig, path: Path) -> Path:
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path
