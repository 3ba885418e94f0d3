"""The motion envelope: true dx and heading change of every stroke of a grid over the servo
box, on the nominal robot and on variants, as a figure (docs/simulator.md).

    nice .venv/bin/python bench/sim_envelope.py [--grid 15] [--variants 10] [--jobs 2]
        [--robot-config FILE.toml] [--out docs/img/envelope.png]

Left and middle: the nominal robot's dx and heading change over (shoulder, elbow). Right:
every stroke of every robot as a point (dx, heading change), the nominal robot's in black.
Prints the range of each robot's heading change and its best dx.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def grid(job) -> np.ndarray:
    """Rows (shoulder, elbow, true dx cm, true dheading deg) of one robot's grid."""
    variant, step_deg, config = job
    from sim_analysis import stroke_grid

    from onearm.robots.sim.params import load_robot_config

    rows = [(s, e, o.true_dx_cm, o.true_dheading_deg)
            for s, e, (o,) in stroke_grid(load_robot_config(config, variant), step_deg)]
    return np.array(rows)


def summary(r: np.ndarray) -> str:
    """One robot's grid (rows of :func:`grid`) in a sentence: its turning and crawl strokes."""
    turns = r[np.abs(r[:, 3]) >= 3.0]
    crawl = r[(r[:, 2] >= 4.0) & (np.abs(r[:, 3]) <= 5.0)]
    out = f"nominal robot: {len(turns)} strokes turn it by 3 deg or more"
    if len(turns):
        t = r[int(np.argmax(np.abs(r[:, 3])))]
        out += f" (most {t[3]:+.2f} deg at ({t[0]:g}, {t[1]:g}), dx {t[2]:.2f} cm)"
    out += f"; {len(crawl)} go 4 cm or more within 5 deg of turn"
    if len(crawl):
        c = crawl[int(np.argmin(np.abs(crawl[:, 3])))]
        out += f" (the straightest: ({c[0]:g}, {c[1]:g}), dx {c[2]:.2f} cm, {c[3]:+.2f} deg)"
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=float, default=15.0)
    ap.add_argument("--variants", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--robot-config", default=None)
    ap.add_argument("--out", type=Path, default=Path("docs/img/envelope.png"))
    args = ap.parse_args()
    jobs = [(v, args.grid, args.robot_config) for v in range(args.variants + 1)]
    with ProcessPoolExecutor(args.jobs) as pool:
        res = list(pool.map(grid, jobs))
    print("| robot | best dx cm (stroke) | heading change min / max, deg |")
    print("|---|---|---|")
    for v, r in enumerate(res):
        i = int(np.argmax(r[:, 2]))
        print(f"| {'nominal' if v == 0 else f'variant {v}'} | {r[i, 2]:.2f} ({r[i, 0]:g}, "
              f"{r[i, 1]:g}) | {r[:, 3].min():+.2f} / {r[:, 3].max():+.2f} |")
    print()
    print(summary(res[0]))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nom = res[0]
    axis = np.unique(nom[:, 0])
    n = len(axis)
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    for a, col, title, cmap in ((ax[0], 2, "true dx, cm (nominal robot)", "viridis"),
                                (ax[1], 3, "true heading change, deg (nominal robot)", "coolwarm")):
        z = nom[:, col].reshape(n, n).T  # rows: elbow, columns: shoulder
        lim = np.abs(z).max() if col == 3 else None
        im = a.imshow(z, origin="lower", extent=(axis[0], axis[-1], axis[0], axis[-1]),
                      cmap=cmap, vmin=-lim if lim else None, vmax=lim, aspect="equal")
        fig.colorbar(im, ax=a)
        a.set(xlabel="shoulder command, deg", ylabel="elbow command, deg", title=title)
    for v, r in enumerate(res[1:], 1):
        ax[2].scatter(r[:, 2], r[:, 3], s=6, alpha=0.5, label="variants 1..%d" % args.variants
                      if v == 1 else None, color="tab:orange")
    ax[2].scatter(nom[:, 2], nom[:, 3], s=10, color="k", label="nominal")
    ax[2].set(xlabel="true dx per stroke, cm", ylabel="true heading change per stroke, deg",
              title=f"every stroke of a {args.grid:g} deg grid")
    ax[2].axhline(0, color="0.7", lw=0.8)
    ax[2].legend(loc="best")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"\nfigure: {args.out}")


if __name__ == "__main__":
    main()
