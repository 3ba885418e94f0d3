"""Trials until a stroke crawls 90 % of the best: onearm's network learner vs baselines.

    .venv/bin/python bench/crawl_learning.py --seeds 20 --budget 150 --jobs 2

The target is the best stroke of an exhaustive grid (``bench/sim_analysis.grid_search``, 5 degree
steps, true displacement, |true heading change| <= ``--heading-tol``), cached as JSON
under /tmp. Threshold = 0.9 x its true dx. Every learner, for every seed, gets a fresh
``SimRobot`` (sensor noise seeded ``[seed, 1]``, as ``onearm train`` does) that is never
reset, and at most ``--budget`` strokes (probes included); it learns from the IMU
estimate only. A run succeeds at the first stroke whose TRUE dx >= threshold with
|true heading change| <= the tolerance; runs that never do are counted as budget + 1 in
the percentiles (shown as ``>budget``).

Learners: onearm's generation loop (``learn.train`` in "crawl as far as possible" mode,
the crawl task defaults, through ``parts=`` with a recording robot that sees every
stroke), its ``fd`` and ``spsa`` gradients, the paper's configuration (H = 20, gd,
lr 0.3) and gd at a smaller rate, and the baselines of ``onearm.baselines``. A learner
whose loop stops before the budget (onearm's convergence rule) keeps whatever it found.
Also writes docs/img/crawl_learning.png (median over seeds of the best true dx so far).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOT_STREAM = 1  # onearm.factory.ROBOT_STREAM: the robot's noise stream per seed

#: label -> ("onearm", RunConfig overrides) or ("baseline", name)
LEARNERS: dict[str, tuple[str, object]] = {
    "onearm (crawl defaults: H20, gd lr 0.03, model gradient, explore 16, trust region)": (
        "onearm", {}),
    "onearm, lm lr 0.01": ("onearm", {"optimizer": "lm", "lr": 0.01, "max_step": 0.05,
                                      "probe_step": 0.1}),
    "onearm, no exploration": ("onearm", {"explore_strokes": 0}),
    "onearm, gradient fd": ("onearm", {"gradient": "fd"}),
    "onearm, gradient spsa": ("onearm", {"gradient": "spsa"}),
    "onearm, paper: H20, gd, lr 0.3, no exploration or trust region": (
        "onearm", {"optimizer": "gd", "lr": 0.3, "explore_strokes": 0, "trust_region": False}),
    "Q-learning (CS188 style, 9x9)": ("baseline", "qlearning"),
    "CMA-ES": ("baseline", "cmaes"),
    "random search": ("baseline", "random"),
}


def _sim_key() -> str:
    """Hash of the files that decide a stroke's true motion: a changed model re-runs the grid."""
    import hashlib

    pkg = ROOT / "src" / "onearm"
    h = hashlib.sha256()
    for rel in ("robots/sim.py", "gaits.py", "assets/onearm.xml"):
        h.update((pkg / rel).read_bytes())
    return h.hexdigest()[:12]


def grid_best(heading_tol: float, step: float = 5.0) -> dict:
    path = (Path(tempfile.gettempdir())
            / f"onearm_grid_step{step:g}_heading{heading_tol:g}_{_sim_key()}.json")
    if path.exists():
        return json.loads(path.read_text())
    from sim_analysis import grid_search

    t0 = time.perf_counter()
    rows = grid_search(step_deg=step, max_abs_dheading_deg=heading_tol)
    best = dict(rows[0], grid_step_deg=step, strokes=len(rows),
                wall_s=time.perf_counter() - t0)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(best))
    os.replace(tmp, path)
    return best


def _robot(seed: int):
    from onearm.robots.sim.robot import SimRobot

    return SimRobot(rng=np.random.default_rng([seed, ROBOT_STREAM]), trace=False)


def run_onearm(overrides: dict, seed: int, budget: int, heading_tol: float):
    """onearm's own loop on a recording robot; returns (records, status, gens per trial)."""
    from onearm.baselines.common import BudgetExhausted, RecordingRobot
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map, make_task
    from onearm.learner.loop import train

    cfg = RunConfig.from_dict(dict(robot="sim", task="crawl", required_dx_cm=None,
                                   heading_tolerance_deg=heading_tol, seed=seed,
                                   max_generations=10 * budget, patience=budget,
                                   **overrides))
    robot = RecordingRobot(_robot(seed), budget)
    amap = make_angle_map(cfg, robot)
    task = make_task(cfg, amap, robot)
    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        try:
            status = train(cfg, Path(tmp) / "run", parts=(amap, robot, task)).status
        except BudgetExhausted:
            status = "budget"
        except Exception as exc:  # e.g. gd diverging: the run ends, its strokes count
            status = type(exc).__name__
        # generation of each trial, from the run's own log
        import csv

        gen_of_trial: list[int] = []
        with open(Path(tmp) / "run" / "generations.csv", newline="") as f:
            for row in csv.DictReader(f):
                gen_of_trial += [int(row["generation"])] * (int(row["trials"]) - len(gen_of_trial))
    return robot.records, status, gen_of_trial


def job(args: tuple) -> dict:
    label, seed, budget, heading_tol, threshold = args
    from onearm.baselines import LEARNERS as BASELINES
    from onearm.baselines.common import trials_to_success

    kind, what = LEARNERS[label]
    t0 = time.perf_counter()
    gens: list[int] = []
    if kind == "onearm":
        records, status, gens = run_onearm(what, seed, budget, heading_tol)
    else:
        records = BASELINES[what](_robot(seed), budget, np.random.default_rng(seed), heading_tol)
        status = "budget"
    hit = trials_to_success(records, threshold, heading_tol)
    best, curve = -np.inf, []
    for r in records:
        if abs(r.true_dheading_deg) <= heading_tol:
            best = max(best, r.true_dx_cm)
        curve.append(best)
    curve += [best] * (budget - len(curve))  # a stopped learner keeps what it found
    return {"label": label, "seed": seed, "trials": hit, "status": status,
            "generation": gens[hit - 1] if hit and hit <= len(gens) else None,
            "strokes": len(records), "final_true_dx": records[-1].true_dx_cm,
            "best_true_dx": best, "curve": curve, "wall_s": time.perf_counter() - t0}


def summarize(results: list[dict], labels: list[str], budget: int, seeds: int) -> str:
    lines = ["| learner | successes / seeds | median trials to 90% | p25 | p75 | "
             "median generations to 90% | median final true dx cm | median best true dx cm | "
             "stopped early |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]

    def fmt(v: float) -> str:
        return f">{budget}" if v > budget else f"{v:.0f}"

    for label in labels:
        rs = [r for r in results if r["label"] == label]
        t = np.array([r["trials"] if r["trials"] else budget + 1 for r in rs], dtype=float)
        ok = sum(r["trials"] is not None for r in rs)
        g = [r["generation"] for r in rs if r["generation"] is not None]
        gmed = f"{np.median(g):.0f} (of successes)" if g else ""
        early = sum(r["strokes"] < budget for r in rs)
        lines.append(
            f"| {label} | {ok}/{len(rs)} | {fmt(np.median(t))} | {fmt(np.percentile(t, 25))} | "
            f"{fmt(np.percentile(t, 75))} | {gmed} | "
            f"{np.median([r['final_true_dx'] for r in rs]):.2f} | "
            f"{np.median([r['best_true_dx'] for r in rs]):.2f} | {early} |")
    return "\n".join(lines)


def plot(results: list[dict], labels: list[str], threshold: float, best: float,
         path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.8))
    for label in labels:
        c = np.array([r["curve"] for r in results if r["label"] == label], dtype=float)
        c = np.where(np.isfinite(c), c, np.nan)
        with np.errstate(all="ignore"):
            med = np.nanmedian(c, axis=0)
        ax.plot(np.arange(1, c.shape[1] + 1), med, label=label)
    ax.axhline(threshold, color="k", ls="--", lw=1, label=f"90% of grid best ({threshold:.2f} cm)")
    ax.axhline(best, color="k", ls=":", lw=1, label=f"grid best ({best:.2f} cm)")
    ax.set_xlabel("trials (strokes, probes included)")
    ax.set_ylabel("best true dx so far, cm (heading in tolerance)")
    ax.set_title("Crawl learning on the MuJoCo robot: median over seeds")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def _commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=int, default=150)
    ap.add_argument("--heading-tol", type=float, default=2.0)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--learners", nargs="*", default=None,
                    help="substrings of learner labels to run (default: all)")
    ap.add_argument("--figure", default=str(ROOT / "docs" / "img" / "crawl_learning.png"))
    ap.add_argument("--json", default=None, help="also write every run's result here")
    args = ap.parse_args()
    labels = [k for k in LEARNERS
              if not args.learners or any(s.lower() in k.lower() for s in args.learners)]
    t0 = time.perf_counter()
    best = grid_best(args.heading_tol)
    threshold = 0.9 * best["dx_cm"]
    print(f"command: {' '.join([Path(sys.executable).name, *sys.argv])}")
    print(f"commit: {_commit()}, sim files {_sim_key()}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or ''}"
          f" Python {platform.python_version()}, {args.jobs} processes")
    print(f"grid best (step {best['grid_step_deg']:g} deg, {best['strokes']} strokes, "
          f"|true heading| <= {args.heading_tol:g} deg): shoulder {best['shoulder_deg']:g}, "
          f"elbow {best['elbow_deg']:g}, true dx {best['dx_cm']:.2f} cm; threshold "
          f"{threshold:.2f} cm")
    print(f"seeds 0..{args.seeds - 1}, budget {args.budget} strokes per run (probes "
          f"included), failures counted as >{args.budget}\n")
    jobs = [(lb, s, args.budget, args.heading_tol, threshold)
            for lb in labels for s in range(args.seeds)]
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        results = list(ex.map(job, jobs))
    print(summarize(results, labels, args.budget, args.seeds))
    statuses = {lb: sorted({r["status"] for r in results if r["label"] == lb}) for lb in labels}
    print("\nhow runs ended: " + "; ".join(f"{lb}: {', '.join(s)}" for lb, s in statuses.items()))
    plot(results, labels, threshold, best["dx_cm"], Path(args.figure))
    if args.json:
        Path(args.json).write_text(json.dumps(results))
    print(f"\nwall time {time.perf_counter() - t0:.0f} s; figure {args.figure}")


if __name__ == "__main__":
    main()
