"""The turn task over seeds and variants: the root search against the exploration learner.

    nice .venv/bin/python bench/turn_strokes.py --seeds 10 --variants 10 --jobs 2

Each run is `onearm train --robot sim --task turn [--turn A] [--robot-config B] --seed S
[--variant V]` (the CLI's defaults, through `RunConfig.from_dict`), once with the root
search (the default) and once with `--no-root-search` (the exploration learner), records
on /dev/shm. Cases: the default build's default turn (-4 deg a stroke) over seeds; the
mirror build (`yawed_left`) turning +4 over seeds; the default build asked +4, which it
cannot make (it must end `cannot_reach`); the default turn on variants 1..N, seed 0.
Prints per case and learner how the runs ended, the strokes they took (probes and
confirmation repeats included) and the true heading change of the last stroke (the sim's
truth; the learner only ever saw the IMU's estimate).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

CASES = (("default build, -4 deg", {}, "seeds"),
         ("yawed_left, +4 deg", {"turn_deg": 4.0, "robot_config": "yawed_left"}, "seeds"),
         ("default build, +4 deg (cannot)", {"turn_deg": 4.0}, "seeds"),
         ("default build, -4 deg, variants", {}, "variants"))


def one(job) -> tuple[str, int, float]:
    """(status, strokes, true heading change of the last stroke, deg) of one run."""
    from onearm.config import RunConfig
    from onearm.learner.loop import train
    from onearm.records import read_rows

    settings, seed, variant, root_search = job
    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        cfg = RunConfig.from_dict({"robot": "sim", "task": "turn", "seed": seed,
                                   "variant": variant, "root_search": root_search,
                                   **settings})
        r = train(cfg, f"{tmp}/run")
        last = read_rows(f"{tmp}/run")[-1]
    return r.status, r.trials, float(last["true_dheading_deg"])


def main() -> None:
    from parallel import run_jobs

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--variants", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    t0 = time.perf_counter()
    keys, jobs = [], []
    for name, settings, over in CASES:
        units = ([(s, 0) for s in range(args.seeds)] if over == "seeds"
                 else [(0, v) for v in range(1, args.variants + 1)])
        for rs in (True, False):
            for seed, variant in units:
                keys.append((name, rs))
                jobs.append((settings, seed, variant, rs))
    res = run_jobs(one, jobs, args.jobs)
    print(f"seeds 0..{args.seeds - 1}, variants 1..{args.variants}, {args.jobs} processes, "
          f"{time.perf_counter() - t0:.0f} s\n")
    print("| case | learner | how runs ended | strokes, min-max (median) | true turn of the "
          "last stroke, deg, min to max (converged runs) |")
    print("|---|---|---|---|---|")
    for name, _, _ in CASES:
        for rs in (True, False):
            got = [r for k, r in zip(keys, res) if k == (name, rs)]
            ends = sorted({r[0] for r in got})
            how = ", ".join(f"{e} {sum(r[0] == e for r in got)}" for e in ends)
            n = [r[1] for r in got]
            turns = [r[2] for r in got if r[0] == "converged"]
            span = f"{min(turns):+.2f} to {max(turns):+.2f}" if turns else "-"
            print(f"| {name} | {'root search' if rs else '--no-root-search'} | {how} | "
                  f"{min(n)}-{max(n)} ({np.median(n):g}) | {span} |")


if __name__ == "__main__":
    main()
