"""The stroke estimator's error in the simulator and through the emulated Pi, same strokes.

Both robots perform the same random commands (uniform over the servo box; neither robot
is ever reset): :class:`onearm.robots.sim.robot.SimRobot` measures each stroke with its
MPU6050 model at its default rate, the emulated Pi (:func:`onearm.robots.pi.emulated.
emulated_pi_robot`: fake sysfs PWM, fake MPU6050 bus, the same MuJoCo world) with the Pi
driver's FIFO at the configured rate and DLPF. Error = estimate - truth of the chassis
origin's motion (dx, dy in cm along the start heading, heading change in degrees).

    python bench/estimator_error.py [--strokes 200] [--seeds 0 1 2]

Prints a markdown table: median and p90 of |error| and the mean signed error (bias) per
quantity, over all strokes and over the "good" ones (true dx > 2 cm), and the ratios of
emulated to simulated median and p90. Unmeasurable strokes (NaN: not still in time) are counted and
left out of the statistics.
"""

from __future__ import annotations

import argparse

import numpy as np

KEYS = ("dx_cm", "dy_cm", "dheading_deg")


def errors(robot, commands) -> dict[str, np.ndarray]:
    """Estimate minus truth, and the truth, for each command (degrees) in turn."""
    out: dict[str, list[float]] = {k: [] for k in KEYS + tuple("true_" + k for k in KEYS)}
    for cmd in commands:
        o = robot.perform(cmd)
        for k in KEYS:
            out[k].append(getattr(o, k) - getattr(o, "true_" + k))
            out["true_" + k].append(getattr(o, "true_" + k))
    return {k: np.asarray(v) for k, v in out.items()}


def run(n_strokes: int, seed: int) -> dict[str, dict[str, np.ndarray]]:
    from onearm.robots.pi.emulated import emulated_pi_robot
    from onearm.robots.sim.robot import SimRobot

    sim = SimRobot(seed=seed, trace=False)
    rng = np.random.default_rng(seed + 10_000)
    lo, hi = sim.limits_deg[:, 0], sim.limits_deg[:, 1]
    commands = rng.uniform(lo, hi, size=(n_strokes, 2))
    res = {"simulator": errors(sim, commands)}
    pi = emulated_pi_robot(seed=seed)
    pi.trace = False
    try:
        res["emulated Pi"] = errors(pi, commands)
    finally:
        pi.close()
    return res


def stats(e: np.ndarray) -> tuple[float, float, float]:
    e = e[np.isfinite(e)]
    a = np.abs(e)
    return float(np.median(a)), float(np.percentile(a, 90)), float(np.mean(e))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--strokes", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    runs = [run(args.strokes, s) for s in args.seeds]
    res = {name: {k: np.concatenate([r[name][k] for r in runs]) for k in runs[0][name]}
           for name in runs[0]}
    n = args.strokes * len(args.seeds)
    print(f"{args.strokes} random strokes x seeds {args.seeds} ({n} strokes per robot); "
          "|estimate - truth|: median / p90, and the mean signed error (bias)\n")
    print("| robot | strokes | n | unmeasurable | dx cm | dy cm | dheading deg |")
    print("|---|---|---:|---:|---|---|---|")
    p90, med = {}, {}
    for subset in ("all", "good"):
        for name, E in res.items():
            m = np.ones(n, bool) if subset == "all" else E["true_dx_cm"] > 2
            cells = []
            for k in KEYS:
                md, p, bias = stats(E[k][m])
                p90[name, subset, k], med[name, subset, k] = p, md
                cells.append(f"{md:.3f} / {p:.3f} / {bias:+.3f}")
            nan = int(np.isnan(E["dx_cm"][m]).sum())
            print(f"| {name} | {subset} | {int(m.sum())} | {nan} | " + " | ".join(cells) + " |")
    print("\n| strokes | ratio emulated / simulator, median: dx | dy | dheading "
          "| p90: dx | dy | dheading |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for subset in ("all", "good"):
        r = [d["emulated Pi", subset, k] / d["simulator", subset, k]
             for d in (med, p90) for k in KEYS]
        print(f"| {subset} | " + " | ".join(f"{x:.2f}" for x in r) + " |")


if __name__ == "__main__":
    main()
