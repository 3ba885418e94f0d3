"""Is the physics step converged on every stroke? The true displacement and heading change
of every stroke of a grid over the servo box, at the model's step and at half of it, on
the nominal robot and on variants; and how far the rubber tip sinks into the floor at rest.

    nice .venv/bin/python bench/sim_timestep.py [--grid 15] [--variants 10] [--jobs 2]

Each stroke starts from the robot's settled home pose (a fresh state). "Half the step"
halves the model's ``timestep`` and with it the coarse step taken while the tip is in the
air (``AIR_TICKS`` steps). A stroke passes when its dx at the step is within 2 % of the
half step's (or 0.05 cm, whichever is larger: 0.5 mm is below the estimator's own error,
docs/simulator.md) and its heading change within 0.2 deg. Prints a markdown table per
robot and the CPU time per stroke at each step; exit code 1 if any stroke fails.

Each failing stroke is then performed again at the model's step with tiny perturbations
(``PERTURBATIONS``: both commands 0.1 deg up, 0.1 deg down, the tip friction 1e-6 higher).
A smooth stroke moves by far less than the tolerance under them (dx changes by a few
hundredths of a cm per degree of command); a stroke that moves by more than the tolerance
is at a bifurcation of the model itself (when the tip sticks or slips, lets go or not), and
no step converges it. The failing strokes are counted per class (forward, backward,
hardly moving) with how many of them are so sensitive.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REL_TOL, ABS_TOL_CM, HEADING_TOL_DEG = 0.02, 0.05, 0.2
#: (name, command offset deg, relative change of the tip friction)
PERTURBATIONS = (("command +0.1 deg", 0.1, 0.0), ("command -0.1 deg", -0.1, 0.0),
                 ("tip friction +1e-6", 0.0, 1e-6))


def failing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which rows of grid ``a`` (at the step) differ from ``b`` (another run of the same
    strokes) by more than the tolerance."""
    ddx, dh = np.abs(a[:, 2] - b[:, 2]), np.abs(a[:, 3] - b[:, 3])
    return (ddx > np.maximum(REL_TOL * np.abs(b[:, 2]), ABS_TOL_CM)) | (dh > HEADING_TOL_DEG)


def grid(variant: int, step_deg: float, timestep_s: float | None) -> tuple[np.ndarray, float]:
    """Rows (shoulder, elbow, true dx cm, true dheading deg) and the CPU seconds they took."""
    from sim_analysis import stroke_grid

    from onearm.robots.sim.params import make_params

    t0 = time.process_time()
    rows = [(s, e, o.true_dx_cm, o.true_dheading_deg)
            for s, e, (o,) in stroke_grid(make_params(variant), step_deg, timestep_s)]
    return np.array(rows), time.process_time() - t0


def _task(args):
    return args, grid(*args)


def perturbed(job) -> np.ndarray:
    """The strokes ``job = (variant, [(shoulder, elbow), ...])`` under each of
    ``PERTURBATIONS``, at the model's step: an array (perturbation, stroke, (dx, dheading))."""
    from sim_analysis import from_home

    from onearm.robots.sim.params import make_params
    from onearm.robots.sim.robot import SimRobot

    variant, strokes = job
    base = make_params(variant)
    out = np.empty((len(PERTURBATIONS), len(strokes), 2))
    for i, (_, dcmd, dfric) in enumerate(PERTURBATIONS):
        fixed = {"tip_friction": base["tip_friction"] * (1 + dfric)} if dfric else None
        robot = SimRobot(seed=0, trace=False, params=make_params(variant, fixed))
        outs = from_home(robot, [(s + dcmd, e + dcmd) for s, e in strokes])
        out[i] = [(o.true_dx_cm, o.true_dheading_deg) for (o,) in outs]
    return out


def sensitivity(fails: dict[int, tuple[np.ndarray, np.ndarray]], args) -> None:
    """Print how the failing strokes (per robot: their rows at the step and at half of it)
    answer ``PERTURBATIONS``, per class of stroke."""
    from parallel import run_jobs

    jobs = [(v, [(float(s), float(e)) for s, e in a[:, :2]]) for v, (a, _) in fails.items()
            if len(a)]
    res = dict(zip([v for v, _ in jobs], run_jobs(perturbed, jobs, args.jobs, args.ray)))
    rows = []  # (class, sensitive?, step change, largest perturbed change)
    for v, (a, b) in fails.items():
        if not len(a):
            continue
        sens = np.zeros(len(a), bool)
        spread = np.zeros(len(a))
        for p in res[v]:
            sens |= failing(a, np.column_stack((a[:, :2], p)))
            spread = np.maximum(spread, np.abs(p[:, 0] - a[:, 2]))
        for i in range(len(a)):
            dx = b[i, 2]
            cls = "forward (dx > 0.5 cm)" if dx > 0.5 else (
                "backward (dx < -0.5 cm)" if dx < -0.5 else "hardly moving (|dx| <= 0.5 cm)")
            rows.append((cls, bool(sens[i]), abs(a[i, 2] - b[i, 2]), spread[i]))
    print("\nThe failing strokes under tiny perturbations at the model's step ("
          + "; ".join(name for name, _, _ in PERTURBATIONS) + "); sensitive = some "
          "perturbation changes dx or heading by more than the tolerance:\n")
    print("| class of stroke | failing | of those sensitive | dx change at half the step "
          "no larger than under a perturbation | dx change at half the step, median cm | "
          "largest dx change under a perturbation, median cm |")
    print("|---|---:|---:|---:|---:|---:|")
    for cls in sorted({r[0] for r in rows}) + ["all"]:
        rs = [r for r in rows if cls in ("all", r[0])]
        print(f"| {cls} | {len(rs)} | {sum(r[1] for r in rs)} | "
              f"{sum(r[2] <= r[3] for r in rs)} | "
              f"{np.median([r[2] for r in rs]):.3f} | {np.median([r[3] for r in rs]):.3f} |")


def main() -> int:
    from onearm.robots.sim.physics import SimPhysics

    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=float, default=15.0, help="grid step, degrees")
    ap.add_argument("--variants", type=int, default=10, help="variants 1..N besides the nominal")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--ray", metavar="ADDRESS", help="run the grids as Ray tasks (auto, "
                    "local, HOST:PORT), as onearm sweep --ray")
    ap.add_argument("--save", type=Path, help="write the failing strokes here (JSON: robot, "
                    "shoulder, elbow, dx and heading at the step and at half of it)")
    args = ap.parse_args()
    dt = SimPhysics().dt
    robots = list(range(args.variants + 1))
    tasks = [(v, args.grid, h) for v in robots for h in (dt, dt / 2)]
    from parallel import run_jobs

    done = dict(run_jobs(_task, tasks, args.jobs, args.ray))
    print(f"{args.grid:g} deg grid ({len(done[tasks[0]][0])} strokes per robot), model step "
          f"{dt * 1e3:g} ms against {dt * 500:g} ms; pass: |change of dx| <= max(2 % of dx, "
          f"{ABS_TOL_CM} cm) and |change of heading| <= {HEADING_TOL_DEG} deg\n")
    print("| robot | strokes failing | largest dx change, cm (stroke, dx at the step / half) "
          "| largest relative dx change where |dx| > 0.5 cm | largest heading change, deg "
          "| largest |dx| cm | largest |dheading| deg |")
    print("|---|---:|---|---:|---:|---:|---:|")
    n_failing, cpu, fails = 0, {dt: 0.0, dt / 2: 0.0}, {}
    for v in robots:
        (a, ta), (b, tb) = done[(v, args.grid, dt)], done[(v, args.grid, dt / 2)]
        cpu[dt] += ta
        cpu[dt / 2] += tb
        ddx, dh = np.abs(a[:, 2] - b[:, 2]), np.abs(a[:, 3] - b[:, 3])
        bad = failing(a, b)
        fails[v] = a[bad], b[bad]
        n_failing += int(bad.sum())
        i = int(np.argmax(ddx))
        big = np.abs(b[:, 2]) > 0.5
        rel = float(np.max(ddx[big] / np.abs(b[big, 2]))) if big.any() else 0.0
        name = "nominal" if v == 0 else f"variant {v}"
        print(f"| {name} | {int(bad.sum())} | {ddx[i]:.3f} ({a[i, 0]:g}, {a[i, 1]:g}: "
              f"{a[i, 2]:.3f} / {b[i, 2]:.3f}) | {100 * rel:.1f} % | {dh.max():.3f} | "
              f"{np.abs(b[:, 2]).max():.2f} | {np.abs(b[:, 3]).max():.2f} |")
    n = len(robots) * len(done[tasks[0]][0])
    print(f"\n{n_failing} of {n} strokes fail. CPU per stroke: {1e3 * cpu[dt] / n:.1f} ms at "
          f"the model's step, {1e3 * cpu[dt / 2] / n:.1f} ms at half of it.")
    if args.save:
        args.save.write_text(json.dumps([[v, *a[i].tolist(), *b[i, 2:].tolist()]
                                         for v, (a, b) in fails.items() for i in range(len(a))]))
    if n_failing:
        sensitivity(fails, args)
    ph = SimPhysics()
    ph.set_targets_deg([150.0, 90.0])  # tip planted ahead, carrying the front
    ph.advance(1.0)
    d, m = ph.data, ph.model
    tip = m.geom("tip").id
    sink = max(-d.contact[i].dist for i in range(d.ncon)
               if tip in (d.contact[i].geom1, d.contact[i].geom2))
    wheels = max(-d.contact[i].dist for i in range(d.ncon)
                 if tip not in (d.contact[i].geom1, d.contact[i].geom2))
    print(f"\nat rest: tip sinks {sink * 1e3:.3f} mm, wheels {wheels * 1e3:.3f} mm")
    return 1 if n_failing else 0


if __name__ == "__main__":
    sys.exit(main())
