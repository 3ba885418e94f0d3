"""onearm sysid on unknown robots: held-out error over the working region against the
number of recorded strokes, and how well each fitted parameter is recovered.

    nice -n 10 .venv/bin/python bench/sysid_recovery.py --robots 4 --counts 8,16,32 \
        --evals 64 --jobs 2

Robot k (0..K-1) is the tuning variant 700000 + k, every parameter drawn (masses,
frictions, servo and IMU errors: the fit can only absorb what it fits). On it
`onearm sysid --record` makes its design (``sysid.design``, the Halton strokes over the
working region; the first n of the longest count) through ``sysid.record``, measured by its
simulated IMU. For each count n, `sysid.fit` fits the default parameters to the first n
strokes exactly as `onearm sysid RUN_DIR` does (a quarter held out by ``sysid.split``) and
reports its own held-out figure; then the fitted robot and the nominal one predict an
independent spread set, the 4 x 4 grid of cell centres of the working region, made on robot
k and compared with its ground truth (dx cm, heading deg, RMS and worst). The IMU's own
error on that grid (its estimate against the truth) is the floor no fit to IMU estimates
goes below. Last, each fitted parameter's error at the largest count, over its search
range: what the strokes cannot see.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

TUNING = 700000


def grid_commands(region, n: int = 4) -> list[tuple[float, float]]:
    """The centres of an n x n grid over ``region`` (servo degrees)."""
    (s0, s1), (e0, e1) = region
    return [(s0 + (i + 0.5) * (s1 - s0) / n, e0 + (j + 0.5) * (e1 - e0) / n)
            for i in range(n) for j in range(n)]


def one(job):
    from onearm.robots.sim import sysid
    from onearm.robots.sim.params import make_params
    from onearm.robots.sim.robot import SimRobot

    k, counts, evals = job
    var = make_params(TUNING + k)
    robot = SimRobot(seed=k, trace=False, params=var)
    grid = []
    start = robot.get_state()
    for c in grid_commands(sysid.WORKING_REGION):
        robot.set_state(start)
        o = robot.perform(c)
        grid.append((c, o.true_dx_cm, o.true_dheading_deg, o.dx_cm, o.dheading_deg))
    truth = [sysid.RecordedStroke(c, dx, dh, f"grid:{i}:truth")
             for i, (c, dx, dh, _, _) in enumerate(grid)]
    imu = np.array([(mx - dx, mh - dh) for _, dx, dh, mx, mh in grid])
    robot.set_state(start)
    with tempfile.TemporaryDirectory(dir="/dev/shm") as tmp:
        sysid.start_recording(f"{tmp}/rec", {"robot": "sim"}, max(counts))
        sysid.record(robot, f"{tmp}/rec")
        strokes = sysid.load_strokes([f"{tmp}/rec"])
    nominal = make_params(0, source="sysid")
    out = {"k": k, "imu": np.sqrt(np.mean(imu ** 2, axis=0)).tolist(), "fits": {}}
    for n in counts:
        t0 = time.process_time()
        r = sysid.fit(strokes[:n], max_evals=evals, seed=k)
        cpu = time.process_time() - t0
        h = sysid.held_out(r.params, nominal, truth)
        out["fits"][n] = {"own": r.held.rms, "own_one_region": r.held.one_region,
                          "rms": h.rms, "worst": {q: v[0] for q, v in h.worst.items()},
                          "nominal": h.nominal_rms,
                          "nominal_worst": {q: v[0] for q, v in h.nominal_worst.items()},
                          "values": r.values, "cpu": cpu, "evals": r.evaluations}
    out["true"] = {n: var[n] for n in sysid.DEFAULT_FIT}
    return out


def main() -> None:
    from onearm.robots.sim.sysid import DEFAULT_FIT, SEARCH

    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--counts", default="8,16,32")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--evals", type=int, default=64)
    args = ap.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    with ProcessPoolExecutor(args.jobs) as ex:
        res = list(ex.map(one, [(k, counts, args.evals) for k in range(args.robots)]))
    print(f"tuning variants {TUNING}+0..{args.robots - 1}, every parameter drawn; "
          f"{res[0]['fits'][counts[0]]['evals']} evaluations per fit; held out: the 4 x 4 "
          "grid over the working region, in truth\n")
    print("| robot | strokes recorded (fitted) | sysid's own held-out RMS dx cm | grid: dx RMS "
          "/ worst cm, fitted | nominal | grid: heading RMS / worst deg, fitted | nominal | "
          "fit CPU s |")
    print("|---|---|---:|---|---|---|---|---:|")
    for r in res:
        for n in counts:
            f = r["fits"][n]
            print(f"| {TUNING + r['k']} | {n} ({n - max(1, n // 4)}) | {f['own']['dx_cm']:.3f} | "
                  f"{f['rms']['dx_cm']:.3f} / {f['worst']['dx_cm']:.3f} | "
                  f"{f['nominal']['dx_cm']:.3f} / {f['nominal_worst']['dx_cm']:.3f} | "
                  f"{f['rms']['dheading_deg']:.3f} / {f['worst']['dheading_deg']:.3f} | "
                  f"{f['nominal']['dheading_deg']:.3f} / "
                  f"{f['nominal_worst']['dheading_deg']:.3f} | {f['cpu']:.0f} |")
    print("\nmedian over the robots:\n")
    print("| strokes recorded | grid dx RMS cm, fitted / nominal | worst dx cm, fitted / "
          "nominal | heading RMS deg, fitted / nominal |")
    print("|---:|---|---|---|")
    med = lambda n, key, q: float(np.median([r["fits"][n][key][q] for r in res]))  # noqa: E731
    for n in counts:
        print(f"| {n} | {med(n, 'rms', 'dx_cm'):.3f} / {med(n, 'nominal', 'dx_cm'):.3f} | "
              f"{med(n, 'worst', 'dx_cm'):.3f} / {med(n, 'nominal_worst', 'dx_cm'):.3f} | "
              f"{med(n, 'rms', 'dheading_deg'):.3f} / {med(n, 'nominal', 'dheading_deg'):.3f} |")
    imu = np.median([r["imu"] for r in res], axis=0)
    print(f"\nthe IMU's own error on the grid (estimate against truth), median RMS: dx "
          f"{imu[0]:.3f} cm, heading {imu[1]:.3f} deg\n")
    n = max(counts)
    print(f"recovered parameters at {n} strokes: true -> fitted (error / search range)\n")
    print("| robot | " + " | ".join(DEFAULT_FIT) + " |")
    print("|---|" + "---|" * len(DEFAULT_FIT))
    for r in res:
        v = r["fits"][n]["values"]
        print(f"| {TUNING + r['k']} | " + " | ".join(
            f"{r['true'][p]:.4g} -> {v[p]:.4g} ({(v[p] - r['true'][p]) / (SEARCH[p][1] - SEARCH[p][0]):+.0%})"
            for p in DEFAULT_FIT) + " |")
    spread = {p: np.std([(r["fits"][n]["values"][p] - r["true"][p]) /
                         (SEARCH[p][1] - SEARCH[p][0]) for r in res]) for p in DEFAULT_FIT}
    print("| error's spread (std) / range | " + " | ".join(f"{spread[p]:.0%}" for p in DEFAULT_FIT)
          + " |")


if __name__ == "__main__":
    main()
