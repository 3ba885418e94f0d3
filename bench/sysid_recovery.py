"""onearm sysid on robots with known parameters: recovery errors and held-out prediction.

    nice -n 10 .venv/bin/python bench/sysid_recovery.py --robots 4 --jobs 2

Robot k (1..K): the fitted parameters (sysid.DEFAULT_FIT) drawn as variant k draws them,
every other parameter nominal ("known" robots: only what is fitted is unknown); with
``--full`` every parameter is variant k's (masses, frictions, IMU errors too: the fit can
only absorb what it does not fit). Two crawl runs are recorded on it (seeds k and k+100,
4 and 3 cm per stroke: about 45 measured strokes), then `onearm sysid` fits the runs with
its defaults (120 evaluations); the true values are compared with the fitted ones, and
the held-out strokes' RMS prediction error with that of the nominal robot.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def one(job):
    from onearm.config import RunConfig
    from onearm.learner.loop import train
    from onearm.robots.sim import sysid
    from onearm.robots.sim.params import make_params

    k, full, evals = job
    var = make_params(k)
    known = var.values if full else {n: var[n] for n in sysid.DEFAULT_FIT}
    with tempfile.TemporaryDirectory(dir="/dev/shm") as tmp:
        robot = f"{tmp}/robot.toml"
        with open(robot, "w") as f:
            f.write(make_params(0, known).to_toml())
        runs = []
        for seed, dist in ((k, 4.0), (k + 100, 3.0)):
            cfg = RunConfig.from_dict({"robot": "sim", "task": "crawl", "seed": seed,
                                       "robot_config": robot, "required_dx_cm": dist})
            train(cfg, f"{tmp}/run{seed}")
            runs.append(f"{tmp}/run{seed}")
        strokes = sysid.load_strokes(runs)
        t0 = time.perf_counter()
        r = sysid.fit(strokes, max_evals=evals, seed=k)
        wall = time.perf_counter() - t0
    return {"k": k, "true": {n: var[n] for n in sysid.DEFAULT_FIT}, "fit": r.values,
            "held": r.held_out_rms, "nominal": r.nominal_held_out_rms, "n_fit": r.n_fit,
            "n_held": r.n_held_out, "evals": r.evaluations, "wall": wall}


def main() -> None:
    from onearm.robots.sim.sysid import DEFAULT_FIT

    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--evals", type=int, default=120)
    ap.add_argument("--full", action="store_true")
    args = ap.parse_args()
    with ProcessPoolExecutor(args.jobs) as ex:
        res = list(ex.map(one, [(k, args.full, args.evals) for k in range(1, args.robots + 1)]))
    print(f"{'full variants' if args.full else 'known robots'} 1..{args.robots}, "
          f"{res[0]['evals']} evaluations each\n")
    print("| robot | strokes fit / held out | " + " | ".join(f"{n}: true -> fitted" for n in DEFAULT_FIT)
          + " | held-out RMS dx cm: fitted / nominal | heading deg: fitted / nominal | fit s |")
    print("|---|---|" + "---|" * len(DEFAULT_FIT) + "---|---|---:|")
    for r in res:
        cells = " | ".join(f"{r['true'][n]:.4g} -> {r['fit'][n]:.4g}" for n in DEFAULT_FIT)
        print(f"| {r['k']} | {r['n_fit']} / {r['n_held']} | {cells} | "
              f"{r['held']['dx_cm']:.3f} / {r['nominal']['dx_cm']:.3f} | "
              f"{r['held']['dheading_deg']:.3f} / {r['nominal']['dheading_deg']:.3f} | "
              f"{r['wall']:.0f} |")
    err = {n: np.array([abs(r['fit'][n] - r['true'][n]) for r in res]) for n in DEFAULT_FIT}
    print("| median abs error | | " + " | ".join(f"{np.median(err[n]):.3g}" for n in DEFAULT_FIT)
          + f" | {np.median([r['held']['dx_cm'] for r in res]):.3f} / "
          f"{np.median([r['nominal']['dx_cm'] for r in res]):.3f} | | |")


if __name__ == "__main__":
    main()
