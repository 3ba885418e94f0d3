"""Is the physics step converged? Reference strokes' true displacement at 2, 1 and 0.5 ms,
and how far the rubber tip sinks into the floor at rest.

    .venv/bin/python bench/sim_timestep.py

Reference strokes: the best stroke of the nominal robot's grid and strokes around it,
plus two mid-range ones (each from the settled home pose). "change" = dx at the step /
dx at half the step - 1. The model's step (assets/onearm.xml) must change the reference
strokes by < 2 % when halved.
"""

from __future__ import annotations

import numpy as np

from onearm.robots.sim.physics import SimPhysics
from onearm.robots.sim.robot import SimRobot

REFS = [(170, 170), (180, 180), (160, 170), (150, 160), (140, 170), (160, 150), (170, 140)]
STEPS_S = (0.002, 0.001, 0.0005)


def main() -> None:
    dx = {}
    for dt in STEPS_S:
        row = []
        for c in REFS:
            r = SimRobot(seed=0, trace=False, timestep_s=dt)
            row.append(r.perform(c).true_dx_cm)
        dx[dt] = np.array(row)
    print("| stroke (shoulder, elbow) deg | " + " | ".join(f"dx at {dt * 1e3:g} ms, cm" for dt in STEPS_S)
          + " | change 2 -> 1 ms | change 1 -> 0.5 ms |")
    print("|---|" + "---:|" * (len(STEPS_S) + 2))
    for i, c in enumerate(REFS):
        a, b, h = (dx[dt][i] for dt in STEPS_S)
        print(f"| {c} | {a:.3f} | {b:.3f} | {h:.3f} | {100 * (a / b - 1):+.1f} % | "
              f"{100 * (b / h - 1):+.1f} % |")
    a, b, h = (dx[dt] for dt in STEPS_S)
    print(f"| largest |change| | | | | {100 * np.max(np.abs(a / b - 1)):.1f} % | "
          f"{100 * np.max(np.abs(b / h - 1)):.1f} % |")
    ph = SimPhysics()
    ph.set_targets_deg([150.0, 90.0])  # tip planted ahead, carrying the front
    ph.advance(1.0)
    d, m = ph.data, ph.model
    tip = m.geom("tip").id
    sink = max(-d.contact[i].dist for i in range(d.ncon)
               if tip in (d.contact[i].geom1, d.contact[i].geom2))
    wheels = max(-d.contact[i].dist for i in range(d.ncon)
                 if tip not in (d.contact[i].geom1, d.contact[i].geom2))
    print(f"\nat rest (model step {ph.dt * 1e3:g} ms): tip sinks {sink * 1e3:.3f} mm, "
          f"wheels {wheels * 1e3:.3f} mm")


if __name__ == "__main__":
    main()
