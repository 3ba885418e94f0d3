"""``onearm sweep`` and ``onearm study-report``: the command lines of studies."""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from onearm.config import load_toml
from onearm.errors import BadInput
from onearm.studies.grid import AXES, make_grid
from onearm.studies.report import study_report
from onearm.studies.run import DEFAULT_BATCH_TRAJECTORIES, DEFAULT_SERIAL_RUNS, sweep
from onearm.studies.store import RESULTS


# -- CLI ---------------------------------------------------------------------------------------
def _settings_from_args(args) -> dict[str, Any]:

    settings: dict[str, Any] = {}
    if args.config:
        settings.update(load_toml(args.config))
        settings.pop("sweep", None)
    for a in AXES:
        flag = "seeds" if a == "seed" else a
        v = getattr(args, flag, None)
        if v is not None:
            if a == "seed":  # the command line's seeds replace the file's, however given
                settings.pop("seed", None)
                settings.pop("seeds", None)
            settings[flag] = v
    for name in ("max_generations", "angle_range", "step_every", "momentum", "input_value",
                 "input_mode"):
        v = getattr(args, name)
        if v is not None:
            settings[name] = v
    if args.target is not None:
        settings["target"] = list(args.target)
    return settings



def _cmd_sweep(args) -> int:
    grid = make_grid(_settings_from_args(args))
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers {args.workers} is invalid: give a whole number >= 1")
    workers = args.workers or os.cpu_count() or 1
    t_last = [0.0]
    done = [0]

    def progress(chunk, cols):
        done[0] += len(cols["run"])
        now = time.monotonic()
        if sys.stderr.isatty() and not args.quiet and now - t_last[0] > 0.2:
            t_last[0] = now
            sys.stderr.write(f"\r{done[0]} runs done")
            sys.stderr.flush()

    try:
        s = sweep(grid, args.out, engine=args.engine, workers=workers, ray_address=args.ray,
                  batch_trajectories=args.batch, serial_runs=args.serial_chunk,
                  progress=progress)
    except KeyboardInterrupt:
        print(f"onearm: sweep stopped; finished chunks are kept in {args.out}: run the same "
              "command again to do the rest", file=sys.stderr)
        return 130
    if sys.stderr.isatty() and not args.quiet:
        sys.stderr.write("\n")
    print(f"{s.n_runs} runs in {s.n_chunks} chunks ({s.skipped} already done) in "
          f"{s.seconds:.1f} s: {s.out / RESULTS}")
    print(f"report: onearm study-report {s.out} --out {s.out / 'report'}")
    return 0



def _cmd_study_report(args) -> int:

    path = study_report(args.results, args.out)
    print(f"report written to {path}")
    return 0



def add_commands(sub) -> dict[str, Any]:
    """Add ``sweep`` and ``study-report`` to the ``onearm`` subparsers."""
    p = sub.add_parser(
        "sweep", help="run many trainings over a grid of settings into one results table",
        description="Train every combination of the given settings and write one results "
        "table (Parquet), one row per run. Lists: 0.1,0.2,0.5; ranges: 1:40 (whole numbers), "
        "0.1:1.0:10 (10 values). Rerun with the same --out to finish an interrupted sweep. "
        "The paper's study: onearm sweep --hidden 1:40 --lr 0.1:1.0:10 --tolerance "
        "0.1,0.5,1,2,5 --seeds 100 --out studies/paper")
    p.add_argument("--config", metavar="FILE.toml", help="sweep settings (flags override)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--robot", help="robots, e.g. kinematic")
    p.add_argument("--task", help="tasks, e.g. target")
    p.add_argument("--hidden", help="hidden sizes, e.g. 1:40")
    p.add_argument("--lr", help="learning rates, e.g. 0.1:1.0:10 or 0.1,0.5")
    p.add_argument("--tolerance", help="tolerances (task units, degrees for target)")
    p.add_argument("--optimizer", help="optimizers, e.g. gd,momentum,adam,lm")
    p.add_argument("--schedule", help="schedules, e.g. constant,exp,step,inverse,bold")
    p.add_argument("--decay", help="decays of the exp/inverse schedules")
    p.add_argument("--seeds", help="seeds: a count N (0..N-1), a range A:B, or a list")
    p.add_argument("--target", nargs=2, type=float, metavar=("A", "B"),
                   help="required servo angles in degrees (default 90 120)")
    p.add_argument("--max-generations", type=int, help="per run (default 10000)")
    p.add_argument("--angle-range", help="servo (0..180, default) or paper-tables")
    p.add_argument("--step-every", type=int, help="halving period of the step schedule")
    p.add_argument("--momentum", type=float, help="momentum coefficient (default 0.9)")
    p.add_argument("--input", type=float, dest="input_value",
                   help="value of the input neuron (default: random, seeded)")
    p.add_argument("--input-mode", help="fixed (one input per run, default) or random (a new "
                   "one every generation)")
    p.add_argument("--engine", choices=["auto", "batched", "serial"], default="auto",
                   help="auto: vectorized where exact, else one at a time (default)")
    p.add_argument("--workers", type=int, help="local processes (default: all cores)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run the chunks on a Ray cluster (e.g. auto, ray://host:10001, local)")
    p.add_argument("--batch", type=int, default=DEFAULT_BATCH_TRAJECTORIES,
                   help=argparse.SUPPRESS)
    p.add_argument("--serial-chunk", type=int, default=DEFAULT_SERIAL_RUNS,
                   help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help="no progress line")
    r = sub.add_parser("study-report", help="figures and a markdown report of a sweep",
                       description="Write study.md and its figures (PNG) from a results "
                       "table alone: generations vs hidden size, learning rate and tolerance, "
                       "final errors, optimizers and schedules.")
    r.add_argument("results", metavar="RESULTS", help="sweep folder or results .parquet")
    r.add_argument("--out", metavar="DIR", required=True, help="folder for the report")
    return {"sweep": _cmd_sweep, "study-report": _cmd_study_report}

