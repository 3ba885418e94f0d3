"""How much the best stroke moves when each physical parameter moves across its plausible
range (the table of docs/simulator.md).

    nice -n 10 .venv/bin/python bench/sim_sensitivity.py --jobs 2

For each parameter of robots/sim/params.py, the robot with that one parameter at the low
and at the high end of its plausible range (``clip``), every other nominal: its best
stroke (bench/sim_analysis.best_stroke: 20 deg grid, then 5 deg around the two best;
true dx, |heading| <= 5 deg). The IMU's parameters change what is measured, not how the
robot moves, and are not listed.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from onearm.robots.sim.params import PARAMS  # noqa: E402

MOTION = [k for k, p in PARAMS.items() if not k.startswith("imu_")]


def one(job):
    from sim_analysis import best_stroke

    from onearm.robots.sim.params import make_params

    name, value = job
    fixed = {} if name is None else {name: value}
    b = best_stroke(make_params(0, fixed))
    return job, b


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--ray", metavar="ADDRESS", help="run the robots as Ray tasks (auto, "
                    "local, HOST:PORT), as onearm sweep --ray")
    args = ap.parse_args()
    from parallel import run_jobs

    jobs = [(None, None)] + [(k, PARAMS[k].clip[i]) for k in MOTION for i in (0, 1)]
    res = dict(run_jobs(one, jobs, args.jobs, args.ray))
    nom = res[(None, None)]
    print(f"nominal best stroke: ({nom['shoulder_deg']:.0f}, {nom['elbow_deg']:.0f}) deg, "
          f"dx {nom['dx_cm']:.2f} cm\n")
    print("| parameter | nominal | plausible range | best dx at low / high, cm | "
          "best stroke at low / high, deg |")
    print("|---|---:|---|---|---|")
    for k in MOTION:
        p = PARAMS[k]
        lo, hi = res[(k, p.clip[0])], res[(k, p.clip[1])]
        print(f"| {k} | {p.nominal:g} {p.unit} | {p.clip[0]:g}..{p.clip[1]:g} | "
              f"{lo['dx_cm']:.2f} / {hi['dx_cm']:.2f} | "
              f"({lo['shoulder_deg']:.0f}, {lo['elbow_deg']:.0f}) / "
              f"({hi['shoulder_deg']:.0f}, {hi['elbow_deg']:.0f}) |")


if __name__ == "__main__":
    main()
