"""Simulator speed: strokes/s, real-time factor, and our overhead over raw mj_step.

Run: .venv/bin/python bench/sim_speed.py [--strokes 40] [--repeats 5]
Each repeat performs the same strokes with SimRobot (with and without the trace, and
without the trace at a 2 ms step for comparison), then runs raw ``mujoco.mj_step`` for
the same number of physics steps on the same model (constant ctrl), in the same process.
Times are the process's CPU time (``time.process_time``), so a machine shared with other
work does not inflate them; medians over repeats; prints a markdown table.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np


def main() -> None:
    import mujoco

    from onearm.robots.sim.robot import SimRobot

    ap = argparse.ArgumentParser()
    ap.add_argument("--strokes", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cmds = rng.uniform(0, 180, (args.strokes, 2))
    rows: dict[str, list[float]] = {"trace": [], "notrace": [], "2ms": [], "raw": []}
    sim_s = 0.0
    for _ in range(args.repeats):
        for key, tr, dt in (("2ms", False, 0.002), ("trace", True, None),
                            ("notrace", False, None)):
            r = SimRobot(seed=0, trace=tr, timestep_s=dt)
            t0 = time.process_time()
            sim_s = sum(r.perform(c).duration_s for c in cmds)
            rows[key].append(time.process_time() - t0)
        m = r.physics.model
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        n = int(round(sim_s / m.opt.timestep))
        t0 = time.process_time()
        for _ in range(n):
            mujoco.mj_step(m, d)
        rows["raw"].append(time.process_time() - t0)
    med = {k: float(np.median(v)) for k, v in rows.items()}
    print(f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"MuJoCo {mujoco.__version__}; {args.strokes} random strokes ({sim_s:.1f} s simulated, "
          f"{n} steps of {m.opt.timestep * 1e3:g} ms), median of {args.repeats} repeats\n")
    print("| what | CPU s | strokes/s | real-time factor | x raw mj_step |")
    print("|---|---:|---:|---:|---:|")
    for key, name in (("trace", "SimRobot.perform, with trace"),
                      ("notrace", "SimRobot.perform, no trace"),
                      ("2ms", "SimRobot.perform, no trace, 2 ms step (not converged)"),
                      ("raw", "raw mj_step, same steps (1 ms)")):
        w = med[key]
        print(f"| {name} | {w:.3f} | {args.strokes / w:.1f} | {sim_s / w:.1f} | {w / med['raw']:.2f} |")


if __name__ == "__main__":
    main()
