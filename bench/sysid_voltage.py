"""Is the supply voltage identifiable from one crawl run? The fit's objective against the
voltage, on the run tests/robots/sim/test_sysid.py records.

    nice .venv/bin/python bench/sysid_voltage.py

A robot with supply voltage 4.4 V and tip friction 0.85 (everything else nominal) makes one
crawl run (seed 3); the mean squared error (dx cm, heading deg at 1 cm per deg) of all its
measured strokes against the simulated robot's is printed for a range of voltages at the
true tip friction, then for three voltages over a range of tip frictions (BENCHMARKS.md,
"System identification").
"""

from __future__ import annotations

import tempfile

import numpy as np


def main() -> None:
    from onearm.cli.main import main as onearm
    from onearm.robots.sim import sysid
    from onearm.robots.sim.params import make_params

    with tempfile.TemporaryDirectory(dir="/dev/shm") as d:
        with open(f"{d}/known.toml", "w") as f:
            f.write("[params]\nsupply_voltage_v = 4.4\ntip_friction = 0.85\n")
        assert onearm(["train", "--task", "crawl", "--robot-config", f"{d}/known.toml",
                       "--seed", "3", "--quiet", "--out", f"{d}/run"]) == 0
        strokes = sysid.load_strokes([f"{d}/run"])
    cmds = [s.command_deg for s in strokes]
    meas = np.array([(s.dx_cm, s.dheading_deg) for s in strokes])

    def mse(volts, friction):
        e = sysid.predict(make_params(0, {"supply_voltage_v": volts,
                                          "tip_friction": friction}), cmds) - meas
        return float(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))

    print(f"{len(strokes)} measured strokes; at tip friction 0.85:")
    for v in (4.0, 4.2, 4.4, 4.6, 4.8, 5.0, 5.2):
        print(f"  {v} V: {mse(v, 0.85):.4f}")
    for v in (4.4, 4.8, 5.15):
        print(f"{v} V: " + ", ".join(f"tip friction {t}: {mse(v, t):.4f}"
                                     for t in (0.5, 0.7, 0.85, 1.0, 1.3, 1.8, 2.4)))


if __name__ == "__main__":
    main()
