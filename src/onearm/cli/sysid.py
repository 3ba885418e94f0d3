"""``onearm sysid``: fit the simulator to the strokes a robot recorded, or record a few
strokes spread over the working region for it (robots/sim/sysid.py)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from onearm.errors import BadInput, HardwareError
from onearm.records import atomic_write

#: The settings ``--record`` saves in the recording (and builds the robot from).
ROBOT_SETTINGS = ("robot", "emulate", "robot_config", "variant", "seed")


def add_commands(sub) -> dict:
    p = sub.add_parser("sysid", help="fit the simulator's parameters to recorded runs, or "
                       "record strokes for it",
                       description="Fit the simulated robot's uncertain parameters (by default "
                       "tip friction, supply voltage, deadband, contact stiffness) to the "
                       "strokes recorded in the given runs (their commands and IMU estimates "
                       "only), with CMA-ES; write a robot config for --robot sim "
                       "--robot-config and report how well it predicts held-out strokes and "
                       "how much of the working region they cover. With --record DIR, first "
                       "make a few strokes spread over the working region on a robot "
                       "(--robot sim or pi) and record them in DIR, for onearm sysid DIR.")
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="*",
                   help="runs of crawl or turn, or recordings of --record")
    p.add_argument("--out", metavar="FILE.toml",
                   help="the robot config to write (must not exist)")
    p.add_argument("--fit", metavar="NAMES",
                   help="comma-separated parameters to fit (default tip_friction,"
                   "supply_voltage_v,deadband_us,contact_timeconst_s)")
    p.add_argument("--robot-config", metavar="FILE.toml",
                   help="fitting: values already measured on the robot ([params]), kept "
                   "fixed; with --record: the robot's config, as for onearm train")
    p.add_argument("--held-out", metavar="RUN_DIR", action="append", default=[],
                   help="runs or recordings to hold out (repeatable): the error is reported "
                   "on their strokes and every stroke of RUN_DIR is fitted (default: a "
                   "quarter of the strokes, spread over what they cover)")
    p.add_argument("--evals", type=int, default=120,
                   help="simulated-robot evaluations, each replaying every stroke (default 120)")
    p.add_argument("--seed", type=int, default=None, help="seed of the CMA-ES search "
                   "(default 0); with --record, of the robot's sensor noise (sim, emulated "
                   "Pi; default 0, saved in the recording, which goes on with it)")
    g = p.add_argument_group("recording (--record DIR)")
    g.add_argument("--record", metavar="DIR",
                   help="make strokes spread over the working region on the robot and "
                   "record them in the new folder DIR (an unfinished recording there is "
                   "continued); then fit with onearm sysid DIR --out FILE.toml")
    g.add_argument("--robot", choices=("sim", "pi"), default=None,
                   help="the robot to record on (default sim)")
    g.add_argument("--emulate", action="store_true",
                   help="--robot pi: the Pi's stack on emulated devices")
    g.add_argument("--variant", type=int, default=None,
                   help="--robot sim: the variant to record on (default 0, the nominal robot)")
    g.add_argument("--strokes", type=int, default=None,
                   help="strokes to record (default 16; BENCHMARKS.md: held-out error "
                   "against the count)")
    g.add_argument("--region", type=float, nargs=4, default=None,
                   metavar=("S_LOW", "S_HIGH", "E_LOW", "E_HIGH"),
                   help="the working region, servo degrees (default shoulder 105-180, elbow "
                   "90-180: the default build's strokes that move it)")
    return {"sysid": _cmd}


def _cmd(args: argparse.Namespace) -> int:
    if args.record is not None:
        return _record(args)
    for flag, given in (("--robot", args.robot), ("--emulate", args.emulate or None),
                        ("--variant", args.variant), ("--strokes", args.strokes),
                        ("--region", args.region)):
        if given is not None:
            raise BadInput(f"{flag} is for recording: give --record DIR with it, or drop it")
    return _fit(args)


def _fit(args: argparse.Namespace) -> int:
    from onearm.robots.sim import sysid
    from onearm.robots.sim.params import GEOMETRY, read_robot_config

    if not args.run_dirs:
        raise BadInput("give the runs to fit (onearm sysid RUN_DIR ... --out FILE.toml), or "
                       "record strokes first with onearm sysid --record DIR")
    if args.out is None:
        raise BadInput("--out FILE.toml is missing: give the robot config to write")
    out = Path(args.out)
    if out.exists():
        raise BadInput(f"--out {str(out)!r} exists: give a new file name")
    if args.evals < 8:
        raise BadInput(f"--evals {args.evals} is too few: give at least 8 (one CMA-ES "
                       "generation)")
    names = tuple(n.strip() for n in args.fit.split(",")) if args.fit else sysid.DEFAULT_FIT
    # the build the strokes were made on, as recorded (a simulated robot's), else the
    # robot config's [geometry], else the default build
    base = sysid.recorded_geometry([*args.run_dirs, *args.held_out])
    if args.robot_config:
        fixed, _ = read_robot_config(args.robot_config)
        for k in GEOMETRY:
            if k in fixed and k in base and fixed[k] != base[k]:
                raise BadInput(f"--robot-config {args.robot_config}: [geometry] {k} = "
                               f"{fixed[k]:g}, but the strokes were made with {k} = "
                               f"{base[k]:g} (their config.json's sim_robot): drop it from "
                               "[geometry], or fit strokes made on that build")
        base.update({k: v for k, v in fixed.items() if k not in names})
    strokes = sysid.load_strokes(args.run_dirs)
    held = sysid.load_strokes(args.held_out) if args.held_out else None
    if not strokes:
        raise BadInput("the runs have no usable strokes (every one unmeasurable or none "
                       "recorded): give runs that made measured strokes")
    region = sysid.record_region(list(args.run_dirs) + list(args.held_out))

    def progress(evals, best):
        if sys.stderr.isatty():
            sys.stderr.write(f"\r{evals} evaluations, best mean squared error {best:.4f}")
            sys.stderr.flush()

    r = sysid.fit(strokes, names, base, max_evals=args.evals, seed=args.seed or 0,
                  progress=progress, held=held, region=region)
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    text = sysid.config_text(r, args.run_dirs)
    atomic_write(out, text)
    print(f"fitted {', '.join(names)} to {r.n_fit} strokes ({r.evaluations} evaluations):")
    for n, v in r.values.items():
        print(f"  {n} = {v:.4g}")
    print("\n".join(r.held.lines()))
    print(f"robot config written to {out}: use it with onearm train --robot sim "
          f"--robot-config {out}")
    return 0


def _record(args: argparse.Namespace) -> int:
    from onearm.config import RunConfig
    from onearm.factory import check_robot, make_robot
    from onearm.robots.sim import sysid

    folder = Path(args.record)
    if not args.record.strip():
        raise BadInput("--record '' is empty: give the folder to record in")
    for flag, given in (("RUN_DIR", args.run_dirs or None), ("--out", args.out),
                        ("--fit", args.fit), ("--held-out", args.held_out or None)):
        if given is not None:
            raise BadInput(f"{flag} is for fitting, not for --record: record first, then "
                           f"onearm sysid {folder} --out FILE.toml")
    saved = sysid.unfinished(folder)
    if saved is not None:  # go on with the saved settings
        given = [f for f, v in (("--robot", args.robot), ("--emulate", args.emulate or None),
                                ("--variant", args.variant), ("--strokes", args.strokes),
                                ("--region", args.region),
                                ("--robot-config", args.robot_config)) if v is not None]
        if given:
            raise BadInput(f"{folder} holds an unfinished recording, continued with its saved "
                           f"settings: give no {given[0]} with it (or record in a new folder)")
        settings = saved["config"]
        seed = settings.get("seed", 0)
        if args.seed is not None and args.seed != seed:
            raise BadInput(f"{folder} holds an unfinished recording made with --seed {seed}, "
                           f"not --seed {args.seed}: give --seed {seed} or none to continue "
                           "it, or record in a new folder")
    else:
        strokes = sysid.RECORD_STROKES if args.strokes is None else args.strokes
        if not 4 <= strokes <= 1000:
            raise BadInput(f"--strokes {strokes} is out of range: give 4 to 1000 (default "
                           f"{sysid.RECORD_STROKES})")
        settings = {"robot": args.robot or "sim", "emulate": bool(args.emulate),
                    "robot_config": args.robot_config, "variant": args.variant or 0,
                    "seed": args.seed or 0}
    config = RunConfig.from_dict({"task": "crawl", **settings},
                                 flags={"robot", "emulate", "robot_config", "variant", "seed"})
    if saved is not None:  # on the robot it was made on (sim, the emulated Pi)
        check_robot(saved, config, f"--record {folder}", False, new="record in a new folder")
    robot = make_robot(config)
    total = 0
    try:
        if saved is None:
            w = sysid.WORKING_REGION
            region = sysid.check_region(args.region or [*w[0], *w[1]], robot.limits_deg)
            sysid.start_recording(folder, settings, strokes, region)
        total = len(sysid.unfinished(folder)["commands_deg"])

        def progress(done, total):
            if sys.stderr.isatty():
                sys.stderr.write(f"\rstroke {done}/{total}")
                sys.stderr.flush()

        try:
            sysid.record(robot, folder, progress)
        finally:
            if sys.stderr.isatty():
                sys.stderr.write("\n")
    except HardwareError as exc:
        robot.close()  # the safe stop, if the fault left anything to do
        done = sysid.note_stop(folder, "hardware_fault", str(exc))
        raise HardwareError(f"{exc}; {done} of {total} strokes are recorded in {folder}: "
                            f"continue with onearm sysid --record {folder}") from None
    except KeyboardInterrupt:
        robot.close()
        if (folder / "config.json").is_file():
            done = sysid.note_stop(folder, "stopped", "stopped by Ctrl-C or SIGTERM")
            print(f"onearm: stopped; {done} strokes are recorded in {folder}: continue with "
                  f"onearm sysid --record {folder}", file=sys.stderr)
        else:
            print("onearm: stopped before the recording started: nothing was recorded",
                  file=sys.stderr)
        return 130
    finally:
        robot.close()
    print(f"recorded {total} strokes over the working region in {folder}: fit them with "
          f"onearm sysid {folder} --out FILE.toml")
    return 0
