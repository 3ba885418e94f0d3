"""What the strokes that fail the step test (bench/sim_timestep.py) answer to other
numerics: for each setting, the failing strokes and a control sample of passing ones,
performed at the setting's step and at half of it, from the settled home pose.

    nice .venv/bin/python bench/sim_timestep.py --jobs 2 --save /tmp/fails.json
    nice .venv/bin/python bench/sim_step_probes.py /tmp/fails.json --jobs 2

A stroke fails as in sim_timestep.py (dx within max(2 %, 0.05 cm), heading within 0.2
deg, of the half step's). Prints per setting: failing of the strokes that failed, failing
of the control sample, and CPU ms per stroke at the setting's step (the cost; the control
strokes and the failing ones together). Every setting but "as is" names its integrator:
the model's own was `RK4` 1 ms (2 ms in the air) before 2026-12-17, the probes of then
are run again as they were.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

#: name -> (physics step s, steps taken as one in the air, changes to the model)
SETTINGS: dict[str, tuple[float, int, dict]] = {
    "as is: Euler 0.25 ms while the tip is near the floor, RK4 2 ms in the air":
        (2.5e-4, 8, {}),
    # the model before 2026-12-17 (RK4 1 ms, 2 ms in the air), and changes to it
    "RK4 1 ms, 2 ms in the air (the model before)": (1e-3, 2, {"integrator": 1}),
    "RK4 0.5 ms while the tip is near the floor, 2 ms in the air":
        (5e-4, 4, {"integrator": 1}),
    "implicitfast 0.5 ms, 1 ms in the air": (5e-4, 2, {"integrator": 3, "air_integrator": 3}),
    "noslip_iterations 10": (1e-3, 2, {"integrator": 1, "noslip_iterations": 10}),
    "solver tolerance 1e-12, 500 iterations": (1e-3, 2, {"integrator": 1, "tolerance": 1e-12,
                                                         "iterations": 500}),
    "pyramidal cone": (1e-3, 2, {"integrator": 1, "cone": 0}),
    "tip solref 3 ms (stiffer)": (1e-3, 2, {"integrator": 1, "tip_solref": 0.003}),
    "tip solref 12 ms (softer)": (1e-3, 2, {"integrator": 1, "tip_solref": 0.012}),
    "tip solimp 0.95 0.99 0.001 (harder)": (1e-3, 2, {"integrator": 1,
                                                      "tip_solimp": (0.95, 0.99, 0.001)}),
    "implicitfast 0.5 ms while the tip is near the floor, RK4 2 ms in the air":
        (5e-4, 4, {"integrator": 3, "air_integrator": 1}),
    "RK4 0.5 ms while the tip is within 3 mm of the floor, 2 ms in the air":
        (5e-4, 4, {"integrator": 1, "clearance_m": 0.003}),
    "implicitfast 0.25 ms while the tip is near the floor, RK4 2 ms in the air":
        (2.5e-4, 8, {"integrator": 3, "air_integrator": 1}),
    "Euler 0.25 ms while the tip is near the floor, RK4 2 ms in the air":
        (2.5e-4, 8, {"integrator": 0, "air_integrator": 1}),
    "RK4 0.5 ms while the tip is near the floor, 4 ms in the air":
        (5e-4, 8, {"integrator": 1}),
    "Euler 0.125 ms while the tip is near the floor, RK4 2 ms in the air":
        (1.25e-4, 16, {"integrator": 0, "air_integrator": 1}),
}


class _AirIntegrator:
    """MuJoCo's functions, with ``mj_step`` switching to ``integrator`` for the coarse
    steps the robot takes in the air (a probe: the model has one integrator)."""

    def __init__(self, mj, fine_dt: float, integrator: int):
        self._mj, self._dt, self._air = mj, fine_dt, integrator

    def __getattr__(self, name):
        return getattr(self._mj, name)

    def mj_step(self, m, d):
        if m.opt.timestep > 1.5 * self._dt:
            fine, m.opt.integrator = m.opt.integrator, self._air
            self._mj.mj_step(m, d)
            m.opt.integrator = fine
        else:
            self._mj.mj_step(m, d)


def _robot(variant: int, timestep_s: float, air_ticks: int, changes: dict):
    from onearm.robots.sim.params import make_params
    from onearm.robots.sim.robot import SimRobot

    robot = SimRobot(seed=0, trace=False, params=make_params(variant), timestep_s=timestep_s)
    ph = robot.physics
    ph.air_ticks = air_ticks
    m = ph.model
    for k, v in changes.items():
        if k == "tip_solref":
            m.geom_solref[m.geom("tip").id, 0] = v
        elif k == "tip_solimp":
            m.geom_solimp[m.geom("tip").id, :3] = v
        elif k == "air_integrator":
            ph._mj = _AirIntegrator(ph._mj, ph.dt, v)
        elif k == "clearance_m":
            ph._tip_clear_z = float(m.geom_size[m.geom("tip").id, 0]) + v
        else:
            setattr(m.opt, k, v)
    ph.reset()
    return robot


def run(job) -> tuple[np.ndarray, float]:
    """(setting, variant, strokes) -> rows (dx, dheading at the step, at half of it) and
    the CPU seconds of the strokes at the step."""
    from sim_analysis import from_home

    name, variant, strokes = job
    dt, air, changes = SETTINGS[name]
    out, cpu = [], 0.0
    for h in (dt, dt / 2):
        t0 = time.process_time()
        outs = from_home(_robot(variant, h, air, changes), strokes)
        if h == dt:
            cpu = time.process_time() - t0
        out.append([(o.true_dx_cm, o.true_dheading_deg) for (o,) in outs])
    a, b = np.asarray(out[0]), np.asarray(out[1])
    return np.column_stack((a, b)), cpu


def main() -> None:
    from parallel import run_jobs
    from sim_timestep import failing

    from onearm.robots.sim.physics import SimPhysics

    ap = argparse.ArgumentParser()
    ap.add_argument("fails", type=Path, help="bench/sim_timestep.py --save's file")
    ap.add_argument("--control", type=int, default=3, help="passing strokes per robot")
    ap.add_argument("--grid", type=float, default=15.0, help="the grid of sim_timestep")
    ap.add_argument("--settings", nargs="*", help="only settings whose name has one of these")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--ray", metavar="ADDRESS")
    args = ap.parse_args()
    rows = json.loads(args.fails.read_text())
    robots = sorted({int(r[0]) for r in rows} | set(range(11)))
    lo, hi = SimPhysics().limits_deg.T
    grid = [(float(s), float(e)) for s in np.arange(lo[0], hi[0] + 1e-9, args.grid)
            for e in np.arange(lo[1], hi[1] + 1e-9, args.grid)]
    rng = np.random.default_rng(0)
    strokes, n_fail = {}, {}
    for v in robots:
        bad = [(r[1], r[2]) for r in rows if int(r[0]) == v]
        ok = [g for g in grid if g not in bad]
        ctl = [ok[i] for i in rng.choice(len(ok), args.control, replace=False)]
        strokes[v], n_fail[v] = bad + ctl, len(bad)
    names = [n for n in SETTINGS if not args.settings or any(k in n for k in args.settings)]
    jobs = [(n, v, strokes[v]) for n in names for v in robots]
    res = dict(zip([(n, v) for n, v, _ in jobs], run_jobs(run, jobs, args.jobs, args.ray)))
    total_f = sum(n_fail.values())
    total_c = sum(len(strokes[v]) - n_fail[v] for v in robots)
    print(f"{total_f} strokes that fail at the model's step (the --save file's) and "
          f"{total_c} passing ones (control), {len(robots)} robots\n")
    print("| setting | of the failing: failing | of the control: failing | CPU ms per "
          "stroke at the setting's step |")
    print("|---|---:|---:|---:|")
    for n in names:
        f = c = 0
        cpu = 0.0
        for v in robots:
            r, t = res[(n, v)]
            cpu += t
            bad = failing(np.column_stack((np.zeros((len(r), 2)), r[:, :2])),
                          np.column_stack((np.zeros((len(r), 2)), r[:, 2:])))
            f += int(bad[:n_fail[v]].sum())
            c += int(bad[n_fail[v]:].sum())
        print(f"| {n} | {f} / {total_f} | {c} / {total_c} | "
              f"{1e3 * cpu / (total_f + total_c):.1f} |")


if __name__ == "__main__":
    main()
