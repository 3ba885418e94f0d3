"""Simulator speed: strokes/s, real-time factor, and our overhead over raw mj_step.

Run: .venv/bin/python bench/sim_speed.py [--strokes 40] [--repeats 5]
Each repeat performs the same strokes with SimRobot (with and without the trace), then
runs raw ``mujoco.mj_step`` for the same number of physics steps on the same model
(constant ctrl), in the same process. Medians over repeats; prints a markdown table.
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
    rows: dict[str, list[float]] = {"trace": [], "notrace": [], "raw": []}
    sim_s = 0.0
    for _ in range(args.repeats):
        for key, tr in (("trace", True), ("notrace", False)):
            r = SimRobot(seed=0, trace=tr)
            t0 = time.perf_counter()
            sim_s = sum(r.perform(c).duration_s for c in cmds)
            rows[key].append(time.perf_counter() - t0)
        m = r.physics.model
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        n = int(round(sim_s / m.opt.timestep))
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        rows["raw"].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in rows.items()}
    print(f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"MuJoCo {mujoco.__version__}; {args.strokes} random strokes ({sim_s:.1f} s simulated, "
          f"{n} steps of {m.opt.timestep * 1e3:g} ms), median of {args.repeats} repeats\n")
    print("| what | wall s | strokes/s | real-time factor | x raw mj_step |")
    print("|---|---:|---:|---:|---:|")
    for key, name in (("trace", "SimRobot.perform, with trace"),
                      ("notrace", "SimRobot.perform, no trace"),
                      ("raw", "raw mj_step, same steps")):
        w = med[key]
        print(f"| {name} | {w:.3f} | {args.strokes / w:.1f} | {sim_s / w:.1f} | {w / med['raw']:.2f} |")


if __name__ == "__main__":
    main()
