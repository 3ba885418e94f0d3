"""The learner over a population of simulated robots: converged means converged in truth.

    nice -n 10 .venv/bin/python bench/population.py --variants 100 --jobs 2
    .venv/bin/python bench/population.py --variants 100 --ray auto   # on a Ray cluster

For each variant N (1..V; the draws of robots/sim/params.py) with the default settings of
the main job (`onearm train --robot sim --task crawl --variant N --seed N`):

* can it make the request at all: its best true dx (bench/sim_analysis.best_stroke: a 20 deg
  grid, then 5 deg around the two best) reaches required - tolerance (3.5 cm for the
  default 4 cm; ``--distance 6`` asks for more than some variants can do);
* the run's end: converged, cannot_reach (told so) or not_converged, and its strokes;
* for a converged run, the true dx of the trained stroke: the mean of 10 replays of its
  final command on a fresh copy of the variant (the learner only saw IMU estimates).

Prints the table of BENCHMARKS.md ("Population of robots"). The variants run on ``--jobs``
local processes or, with ``--ray ADDRESS``, as Ray tasks (bench/parallel.py, as
stroke_benchmark.py and ``onearm sweep --ray``); the results are the same either way.
``--coarse-deg`` and ``--max-generations`` make a small population quick (the tests').
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))


def one(job: tuple[int, float, float, int | None]) -> dict:
    """One variant: (variant, required dx cm, the best-stroke grid's coarse step deg, the
    run's generation limit or None for the default) -> its row of the table."""
    variant, distance, coarse_deg, max_generations = job
    from sim_analysis import best_stroke

    from onearm.config import RunConfig
    from onearm.learner.loop import train
    from onearm.records import read_rows
    from onearm.robots.sim.params import make_params
    from onearm.robots.sim.robot import SimRobot

    params = make_params(variant)
    best = best_stroke(params, coarse_deg=coarse_deg)
    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        settings = {"robot": "sim", "task": "crawl", "seed": variant, "variant": variant,
                    "required_dx_cm": distance}
        if max_generations is not None:
            settings["max_generations"] = max_generations
        cfg = RunConfig.from_dict(settings)
        r = train(cfg, f"{tmp}/run")
        last = read_rows(f"{tmp}/run")[-1]
    replay = None
    if r.status == "converged":
        robot = SimRobot(seed=variant, trace=False, params=params)
        cmd = [float(last["command1_deg"]), float(last["command2_deg"])]
        replay = float(np.mean([robot.perform(cmd).true_dx_cm for _ in range(10)]))
    return {"variant": variant, "best_dx": best["dx_cm"], "grid_strokes": best["strokes"],
            "status": r.status, "trials": r.trials, "generations": r.generations,
            "replay_dx": replay, "required": cfg.required_dx_cm, "tol": cfg.tolerance,
            "best_measured": (r.best or {}).get("dx_cm")}


def population(variants: int, distance: float = 4.0, jobs: int = 1, ray: str | None = None,
               coarse_deg: float = 20.0, max_generations: int | None = None) -> list[dict]:
    """The rows of variants 1..``variants`` (see :func:`one`), in order, run on ``jobs``
    local processes or on the Ray cluster at ``ray``."""
    from parallel import run_jobs

    work = [(v, distance, coarse_deg, max_generations) for v in range(1, variants + 1)]
    return run_jobs(one, work, jobs, ray)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2, help="local worker processes")
    ap.add_argument("--ray", metavar="ADDRESS", help="run the variants as Ray tasks (auto, "
                    "local, HOST:PORT), as onearm sweep --ray; every node needs onearm and "
                    "this checkout at the same path")
    ap.add_argument("--distance", type=float, default=4.0, help="required cm per stroke")
    ap.add_argument("--coarse-deg", type=float, default=20.0,
                    help="coarse step of each variant's best-stroke grid, degrees")
    ap.add_argument("--max-generations", type=int, default=None,
                    help="each run's generation limit (default: the main job's)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = population(args.variants, args.distance, args.jobs, args.ray, args.coarse_deg,
                     args.max_generations)
    wall = time.perf_counter() - t0
    req, tol = res[0]["required"], res[0]["tol"]
    can = [r for r in res if r["best_dx"] >= req - tol]
    cannot = [r for r in res if r["best_dx"] < req - tol]
    conv = [r for r in can if r["status"] == "converged"]
    truth = [r for r in conv if abs(r["replay_dx"] - req) <= tol]
    told = [r for r in cannot if r["status"] == "cannot_reach"]
    pct = lambda a, b: f"{len(a)}/{len(b)} ({100 * len(a) / max(1, len(b)):.0f} %)"  # noqa: E731
    q = lambda v: "{:.0f} [{:.0f}, {:.0f}]".format(*np.percentile(v, [50, 10, 90])) if v else "-"  # noqa: E731
    where = f"Ray {args.ray}" if args.ray else f"{args.jobs} processes"
    print(f"variants 1..{args.variants}, {where}, {wall:.0f} s "
          f"(request {req:g} +- {tol:g} cm)\n")
    print(f"| variants | can make it (grid best >= {req - tol:g} cm) | of those converged | of those within "
          "tolerance in truth (mean of 10 replays) | strokes of converged runs, median [p10, p90] |"
          " cannot make it: told so | their strokes, median |")
    print("|---|---|---|---|---|---|---|")
    print(f"| {len(res)} | {len(can)} | {pct(conv, can)} | {pct(truth, conv)} | "
          f"{q([r['trials'] for r in conv])} | {pct(told, cannot)} | "
          f"{q([r['trials'] for r in told])} |")
    print()
    others = [r for r in res if r not in conv and r not in told]
    for r in others + [r for r in conv if r not in truth]:
        rep = "-" if r["replay_dx"] is None else f"{r['replay_dx']:.2f}"
        print(f"variant {r['variant']}: grid best {r['best_dx']:.2f} cm, {r['status']}, "
              f"{r['trials']} strokes, replayed true dx {rep}, best measured "
              f"{r['best_measured']}")
    bd = np.array([r["best_dx"] for r in res])
    print(f"\ngrid best dx over the variants: median {np.median(bd):.2f} cm, "
          f"[{bd.min():.2f}, {bd.max():.2f}]; grid strokes per variant {res[0]['grid_strokes']}")


if __name__ == "__main__":
    main()
