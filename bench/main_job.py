"""The main job's task over many seeds: crawl 4 cm per stroke, heading within 5 degrees.

    .venv/bin/python bench/main_job.py --seeds 20

Each seed is `onearm train --robot sim --task crawl --seed S` (the CLI's defaults, through
`RunConfig.from_dict`), records on /dev/shm. Prints how many converged, the strokes they
took (exploration, probes and confirmation repeats included), the generations, the true
displacement of the final stroke and of the trained stroke replayed 10 times on a fresh
robot (mean; the learner only ever saw the IMU's estimate), and how many of those are
within the tolerance in truth.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def one(seed: int) -> tuple[str, int, int, float, float, float]:
    from onearm.config import RunConfig
    from onearm.learner.loop import train
    from onearm.records import read_rows
    from onearm.robots.sim.robot import SimRobot

    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        cfg = RunConfig.from_dict({"robot": "sim", "task": "crawl", "seed": seed})
        r = train(cfg, f"{tmp}/run")
        last = read_rows(f"{tmp}/run")[-1]
    robot = SimRobot(seed=seed + 1000, trace=False)
    cmd = [float(last["command1_deg"]), float(last["command2_deg"])]
    replay = float(np.mean([robot.perform(cmd).true_dx_cm for _ in range(10)]))
    return (r.status, r.trials, r.generations, float(last["true_dx_cm"]),
            float(last["true_dheading_deg"]), replay)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--ray", metavar="ADDRESS", help="run the seeds as Ray tasks (auto, "
                    "local, HOST:PORT), as onearm sweep --ray")
    args = ap.parse_args()
    t0 = time.perf_counter()
    from parallel import run_jobs

    res = run_jobs(one, list(range(args.seeds)), args.jobs, args.ray)
    ok = [r for r in res if r[0] == "converged"]
    q = lambda v: "{:.0f} [{:.0f}, {:.0f}]".format(*np.percentile(v, [50, 10, 90]))  # noqa: E731
    where = f"Ray {args.ray}" if args.ray else f"{args.jobs} processes"
    print(f"seeds 0..{args.seeds - 1}, {where}, {time.perf_counter() - t0:.0f} s\n")
    print("| converged | strokes, median [p10, p90] | generations, median [p10, p90] | "
          "final stroke's true dx cm, median [min, max] | its true heading change deg, max abs | "
          "trained stroke replayed 10 x: true dx cm, median [min, max] | within 4 +- 0.5 cm in truth |")
    print("|---|---|---|---|---|---|---|")
    dx, rep = [r[3] for r in ok], [r[5] for r in ok]
    good = sum(abs(v - 4.0) <= 0.5 for v in rep)
    print(f"| {len(ok)}/{len(res)} | {q([r[1] for r in ok])} | {q([r[2] for r in ok])} | "
          f"{np.median(dx):.2f} [{min(dx):.2f}, {max(dx):.2f}] | "
          f"{max(abs(r[4]) for r in ok):.2f} | {np.median(rep):.2f} [{min(rep):.2f}, "
          f"{max(rep):.2f}] | {good}/{len(ok)} |")


if __name__ == "__main__":
    main()
