"""Where the best stroke of ``--distance max`` lies, by distance and by forward speed.

    .venv/bin/python bench/max_objective.py --robots 0 1 2 3 10000 10001 10002 10003 --workers 2

For each robot of ``bench/crawl_learning.py`` (its ``_params``: the simulator's variant of
that id), a ``--grid-step`` grid of strokes over both servos, each from the settled home
pose, ground truth, then ``crawl_learning.REFINE`` degrees around each best found. For
each ``--heading-tol`` it prints three bests and where each lies in the servo box (corner,
edge, inside):

* **by dx**: the highest true dx (cm) with |true heading| <= the tolerance
  (``crawl_learning.grid_best``'s rule, the robot's best in that benchmark);
* **by speed**: the highest forward speed, true dx over the stroke's duration (cm/s,
  the duration the simulator reports for the whole stroke), within the same bound; the
  objective issue 17 item 5 suggests, if its best lay inside the box;
* **soft**: the highest of the benchmark's own quality of a stroke
  (``onearm.baselines.common.true_value``: true dx minus 1 cm per degree of |true
  heading| beyond the tolerance), with no bound, as a fraction of the best by dx: above 1
  when a stroke that turns beyond the tolerance scores more than the robot's best.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "bench"))

from crawl_learning import REFINE, _strokes, where  # noqa: E402  (beside this file)


def bests(rows, tol: float) -> dict[str, tuple]:
    """The strokes (shoulder, elbow, dx, dheading, duration) best by dx and by speed
    within ``tol`` (deg), and best by the soft quality; rows as ``_strokes`` gives them
    with durations."""
    ok = [r for r in rows if abs(r[3]) <= tol]
    return {"dx": max(ok, key=lambda r: r[2]), "speed": max(ok, key=lambda r: r[2] / r[4]),
            "soft": max(rows, key=lambda r: soft(r, tol))}


def soft(r, tol: float) -> float:
    """The benchmark's quality of a stroke (cm): ``true_value`` on a row."""
    from types import SimpleNamespace

    from onearm.baselines.common import true_value

    return true_value(SimpleNamespace(true_dx_cm=r[2], true_dheading_deg=r[3]), tol)


def main(argv=None) -> int:
    from onearm.robots.sim.robot import SimRobot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", required=True, help="robot ids")
    ap.add_argument("--grid-step", type=float, default=10.0, help="degrees")
    ap.add_argument("--heading-tol", type=float, nargs="+", default=[2.0, 5.0], help="degrees")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if args.grid_step <= 0:
        ap.error(f"--grid-step {args.grid_step:g} is invalid: give degrees > 0")
    lim = SimRobot(seed=0, trace=False).limits_deg
    axes = [np.arange(lo, hi + 1e-9, args.grid_step) for lo, hi in lim]
    rows: dict[int, list] = {i: [] for i in args.robots}
    with ProcessPoolExecutor(args.workers) as pool:
        jobs = [(i, [(s, e) for e in axes[1]], True) for i in args.robots for s in axes[0]]
        for (i, *_), part in zip(jobs, pool.map(_strokes, jobs)):
            rows[i].extend(part)
        d = REFINE * np.arange(-2, 3)
        fine = []
        for i in args.robots:
            seen = {(r[0], r[1]) for r in rows[i]}
            near = {(float(s), float(e)) for tol in args.heading_tol
                    for s0, e0, *_ in bests(rows[i], tol).values()
                    for s in np.clip(s0 + d, *lim[0]) for e in np.clip(e0 + d, *lim[1])}
            fine.append((i, sorted(near - seen), True))
        for (i, *_), part in zip(fine, pool.map(_strokes, fine)):
            rows[i].extend(part)

    def show(r) -> str:
        return (f"{r[0]:5.1f}/{r[1]:5.1f} deg ({where(r[0], r[1], lim)}), dx {r[2]:5.2f} cm, "
                f"heading {r[3]:+5.2f} deg, {r[4]:.2f} s, {r[2] / r[4]:.2f} cm/s")

    tally: dict[tuple, dict[str, int]] = {}
    same = {tol: 0 for tol in args.heading_tol}
    for i in args.robots:
        top = next(r for r in rows[i] if (r[0], r[1]) == tuple(lim[:, 1]))
        print(f"robot {i} ({len(rows[i])} strokes; max |true heading| "
              f"{max(abs(r[3]) for r in rows[i]):.1f} deg); corner {show(top)}")
        for tol in args.heading_tol:
            b = bests(rows[i], tol)
            same[tol] += (b["speed"][0], b["speed"][1]) == (b["dx"][0], b["dx"][1])
            for k, r in b.items():
                tally.setdefault((tol, k), {}).setdefault(where(r[0], r[1], lim), 0)
                tally[(tol, k)][where(r[0], r[1], lim)] += 1
                extra = (f"; {soft(r, tol) / b['dx'][2]:.2f} of the best by dx" if k == "soft"
                         else "")
                print(f"  tol {tol:g} deg, best by {k:5s}: {show(r)}{extra}")
    n = len(args.robots)
    for tol in args.heading_tol:
        print(f"tol {tol:g} deg over {n} robots: "
              + "; ".join(f"by {k}: " + ", ".join(f"{c} {v}" for c, v in
                                                   sorted(tally[(tol, k)].items()))
                          for k in ("dx", "speed", "soft"))
              + f"; the best by speed is the best by dx on {same[tol]}/{n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
