"""The ``onearm`` command. ``main(argv) -> exit code``; ``entry()`` is the console script.

Exit codes: 0 trained / done, 1 unexpected error, 2 bad input, 3 not converged (the run
ended ``not_converged``, ``saturated`` or ``cannot_reach``: see ``_print_result``), 4
hardware fault, 130 stopped by Ctrl-C or SIGTERM (the run is resumable).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import importlib
import math
import os
import signal
import sys
import time
from pathlib import Path

from onearm import __version__
from onearm.cli import logs
from onearm.cli.options import add_setting_flags, given_settings
from onearm.cli.progress import ProgressLine, bar
from onearm.cli.serve import serve_in_child
from onearm.config import (
    REMOVED_FLAGS,
    RunConfig,
    field_names,
    hidden_warning,
    load_json_config,
    load_toml,
)
from onearm.errors import BadInput, HardwareError, OnearmError
from onearm.learner.loop import EXTENDABLE, train, unrecorded_build
from onearm.records import CONFIG, RESULT, mark_stopped
from onearm.reports.run_report import report
from onearm.stopping import Terminated, sigterm_raises


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad input in one line with exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise BadInput(f"{message} (see {self.prog} --help)")


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train the network on a robot, one generation at a time",
                       description="Train the network generation by generation until the "
                       "error is within tolerance. The paper's Case 1: onearm train --hidden 2 "
                       "--lr 0.8 --tolerance 1 --target 90 120; Case 2: --lr 0.5 --tolerance 5. "
                       "Every setting can also be given in a TOML file (--config), its key "
                       "being the flag without the dashes: see examples/train.toml.")
    add_setting_flags(p)
    p.add_argument("--config", metavar="FILE.toml", help="settings file (flags override it)")
    p.add_argument("--out", metavar="DIR", help="new run directory (default runs/<name>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--serve", metavar="[HOST:]PORT", help="serve the live page of this run "
                   "(onearm serve) while it trains and after, until Ctrl-C; on 127.0.0.1 "
                   "unless HOST is given")
    p.add_argument("--allow-host", metavar="NAME", action="append", default=[],
                   help="with --serve: another name of this machine the page may be "
                   "opened by (repeatable)")


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="print the generation table and write the figures",
                       description="Print the paper's generation table (Tables 3 and 4) for "
                       "a run and write its figures (Figs 7-10) as PNG into DIR/report/.")
    p.add_argument("run_dir", metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="table only")


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="onearm", description="A one-armed robot that teaches itself to crawl.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--log-level", choices=logs.LEVELS, type=str.lower,
                   help="what the running robot reports on stderr (I2C retries, faults, safe "
                   "stops, resumes are info); default: the ONEARM_LOG environment variable, "
                   "else info under systemd and error elsewhere (quiet)")

    p.add_argument("--version", action="version", version=f"onearm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_train(sub)
    _add_report(sub)
    for name in COMMAND_MODULES:
        mod = importlib.import_module(name)
        COMMANDS.update(mod.add_commands(sub))
    return p


#: Modules that add subcommands: each has ``add_commands(subparsers) -> {name: handler}``,
#: where ``handler(args) -> exit code``. They must import nothing heavy at module level.
COMMAND_MODULES: tuple[str, ...] = ("onearm.cli.hardware", "onearm.cli.sweep", "onearm.cli.animate",
                                     "onearm.cli.reach", "onearm.cli.serve",
                                     "onearm.cli.sysid")


def _config_from_args(args) -> RunConfig:
    """The file's settings (``--config``), overridden by the flags given."""
    source = args.config or "settings"
    settings = field_names(load_toml(args.config), source) if args.config else {}
    flags = given_settings(args, SETTINGS)
    return RunConfig.from_dict({**settings, **flags}, source=source, flags=set(flags))


def _default_out(config) -> Path:
    """A new, empty ``runs/<task>-<robot>-seed<seed>-<time>-<pid>`` folder, made with one
    ``mkdir`` (atomic: two runs started in the same second never share a folder)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{config.task}-{config.robot}-seed{config.seed}-{stamp}-{os.getpid()}"
    Path("runs").mkdir(exist_ok=True)
    for k in range(1, 1000):
        out = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            out.mkdir()
            return out
        except FileExistsError:
            continue
    raise BadInput(f"no free run folder named {str(base)!r}-N: give one with --out")


def progress_line(g: int, g_max: int, err) -> str:
    """``generation g/g_max largest |error| E``: the largest of the errors that have a
    value (``--distance max`` has no required distance, so no distance error)."""
    known = [abs(float(e)) for e in err if math.isfinite(float(e))]
    worst = f"{max(known):8.3f}" if known else "     n/a"
    return f"generation {g}/{g_max} largest |error| {worst}"


#: Said when a run of the real Pi resumes (README, "Records, resume, reports").
PI_RESUME = ("the real robot's world (where it stands, its battery, its servos) is not "
             "saved with the run: it goes on from its last recorded generation, not exactly "
             "as an uninterrupted run would")


def _train_progress(line: ProgressLine):
    """The loop's progress callback: a bar of generations and the largest error."""

    def progress(g: int, g_max: int, err, converged: bool) -> None:
        line.show(f"{bar(g, g_max)} " + progress_line(g, g_max, err), force=converged)

    return progress


def _cmd_train(args) -> int:

    extend = None
    if args.resume:
        flags = given_settings(args, SETTINGS)
        extend = {n: v for n, v in flags.items() if n in EXTENDABLE}
        robot_config = flags.get("robot_config")
        if args.config or args.out or set(flags) - set(EXTENDABLE) - {"robot_config"}:
            raise BadInput("--resume continues a run with its saved config: give no other "
                           "settings with it than --max-generations or --tolerance (or, "
                           "for a sim run, --robot-config naming the robot it was made on)")
        run_dir, config, resume, made, runs_made = Path(args.resume), None, True, False, False
        if (run_dir / CONFIG).is_file() and not (run_dir / RESULT).exists() \
                or extend:
            saved = load_json_config(run_dir / CONFIG)
            if saved.robot == "pi" and not saved.emulate:
                print(f"onearm: note: {PI_RESUME}", file=sys.stderr)
            warning = None if robot_config else unrecorded_build(run_dir)
            if warning:
                print(f"onearm: {warning}", file=sys.stderr)
    else:
        if args.out is not None and not args.out.strip():
            raise BadInput("--out '' is empty: give a directory, e.g. --out runs/mine, or "
                           "leave --out out for a new runs/<name>")
        config, robot_config = _config_from_args(args), None
        warning = hidden_warning(config)
        if warning:
            print(f"onearm: {warning}", file=sys.stderr)
        made = args.out is None
        runs_made = made and not Path("runs").exists()
        run_dir, resume = Path(args.out) if args.out else _default_out(config), False
    line = ProgressLine(sys.stderr.isatty() and not args.quiet)
    server = None
    if args.serve:
        server = serve_in_child(args.serve, run_dir, args.allow_host)
    code = None
    try:
        try:
            result = train(config, run_dir, resume=resume, progress=_train_progress(line),
                           extend=extend, robot_config=robot_config)
        except BaseException:
            if not resume and made and run_dir.is_dir() and not any(run_dir.iterdir()):
                run_dir.rmdir()  # the folder this command made, left empty by a refusal
                if runs_made:
                    with contextlib.suppress(OSError):
                        run_dir.parent.rmdir()  # runs/ too, if this made it and it is empty
            raise
        line.end()
        code = _print_result(result)
    except KeyboardInterrupt as exc:
        line.end()
        mark_stopped(run_dir, "stopped", "stopped by Ctrl-C, SIGTERM or the live page")
        print(f"onearm: stopped; every completed generation is recorded in {run_dir}: "
              f"continue with onearm train --resume {run_dir}", file=sys.stderr)
        code = 130
        if isinstance(exc, Terminated) and server is not None:
            server.stop()  # SIGTERM (kill, systemctl stop): the page ends too
            server = None
    except HardwareError as exc:
        line.end()
        mark_stopped(run_dir, "hardware_fault", str(exc))
        raise
    except OSError as exc:
        if exc.errno != errno.ENOSPC:
            raise
        line.end()  # every completed generation is on the disk: the run resumes
        print(f"onearm: error: {disk_full_message(exc, run_dir)}", file=sys.stderr)
        return DISK_FULL_EXIT
    finally:
        if server is not None and code is None:
            server.stop()  # an error: the page ends with the run
            server = None
    if server is not None:
        server.linger()  # the run ended: its page stays until Ctrl-C
    return code


def _print_result(result) -> int:
    num = lambda v: "n/a" if v is None or v != v else f"{v:.3f}"  # noqa: E731
    cols = "  ".join(f"servo{k + 1} {num(a)} deg" for k, a in enumerate(result.angles_deg))
    errs = "  ".join(num(e) for e in result.error)
    if result.status == "converged":
        gens = f"{result.generations} generation{'s' if result.generations != 1 else ''}"
        print(f"trained in {gens} ({result.trials} strokes): {cols}; "
              f"error {errs}")
        print(f"network saved to {result.run_dir / 'network.json'}; "
              f"report: onearm report {result.run_dir}")
        return 0
    gens = f"{result.generations} generation{'s' if result.generations != 1 else ''}"
    if result.status == "cannot_reach":
        b = result.best or {}
        at = "  ".join(f"servo{k + 1} {num(a)} deg" for k, a in enumerate(b.get("angles_deg", [])))
        print(f"this robot cannot make the requested stroke: after {gens} ({result.trials} "
              f"strokes) its best measured stroke was dx {num(b.get('dx_cm'))} cm, heading "
              f"{num(b.get('dheading_deg'))} deg ({at})")
        hint = _build_hint(result.run_dir) or (
            f"{result.why}: ask for another stroke (--distance, --turn) or a larger "
            "--tolerance" if result.why else
            "ask for less (--distance, --turn) or a larger --tolerance")
        print(f"all records kept in {result.run_dir}; {hint}")
        return 3
    print(f"not converged after {gens}: {cols}; error {errs}")
    d = result.run_dir
    if result.reason == "saturated":
        c = load_json_config(d / CONFIG)
        print(f"the network saturated: an output has been pinned at 0 or 1 (a servo limit) for "
              f"{c.saturation_patience} generations, where its gradient vanishes and gradient "
              f"descent cannot move it; give a smaller --lr (this run: {c.lr:g}) or --hidden "
              f"(this run: {c.hidden}); records in {d}")
        return 3
    print(f"all records and the last network ({d / 'network.json'}, marked not converged) "
          f"kept in {d}; go on with onearm train --resume {d} --max-generations "
          f"{2 * result.generations}, or accept more error with --resume {d} --tolerance T")
    return 3


def _build_hint(run_dir: Path) -> str | None:
    """For a simulated turn run that cannot turn its way: the build that does, or None.

    One arm of two servos turns the robot one way only, the way its mounting plane is
    turned (``[geometry] arm_yaw_deg``: negative, to the right, turns it clockwise)."""
    c = load_json_config(Path(run_dir) / CONFIG)
    if c.task != "turn" or c.robot != "sim" or not c.turn_deg:
        return None
    from onearm.robots.sim.params import load_robot_config

    yaw = float(load_robot_config(c.robot_config)["arm_yaw_deg"])
    if yaw * c.turn_deg > 0:
        return None  # it turns that way: the requested turn is just too large
    way = "counter-clockwise" if c.turn_deg > 0 else "clockwise"
    other = "--robot-config yawed_left" if c.turn_deg > 0 else "the default build (no --robot-config)"
    build = ("its arm's plane is along the chassis, so it hardly turns" if yaw == 0 else
             f"its arm's plane is turned {abs(yaw):g} deg to the "
             f"{'right' if yaw < 0 else 'left'}, so it turns "
             f"{'clockwise' if yaw < 0 else 'counter-clockwise'} only")
    return f"{build}: for a {way} --turn {c.turn_deg:g} train {other} (docs/simulator.md)"


def _cmd_report(args) -> int:

    print(report(args.run_dir, plots=not args.no_plots), end="")
    return 0


COMMANDS = {"train": _cmd_train, "report": _cmd_report}
#: Every setting of a run: ``train`` has a flag for each.
SETTINGS = tuple(f.name for f in dataclasses.fields(RunConfig))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    args = None
    try:
        args, extra = parser().parse_known_args(argv)
        for flag in (e.split("=", 1)[0] for e in extra):
            if flag in REMOVED_FLAGS:
                raise BadInput(f"{flag} is gone: {REMOVED_FLAGS[flag]}")
        if extra:
            raise BadInput(f"unrecognized arguments: {' '.join(extra)} (see onearm "
                           f"{args.command} --help)")
        logs.configure(args.log_level)
        with sigterm_raises():
            return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"onearm: {stopped_line(args)}", file=sys.stderr)
        return 130
    except OnearmError as exc:
        if debug:
            raise
        print(f"onearm: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # the reader of the output left (| head): stop quietly, as
        if debug:            # a command killed by SIGPIPE would
            raise
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except OSError as exc:  # a path the system refuses: bad input, named with the fix
        if debug:
            raise
        print(f"onearm: error: {os_error_message(exc)}", file=sys.stderr)
        return BadInput.exit_code


def stopped_line(args: argparse.Namespace | None) -> str:
    """What is true after a Ctrl-C (or SIGTERM) outside a training run, and what to do."""
    if args is None:
        return "stopped by Ctrl-C before the command started: nothing was done"
    if args.command == "train":
        run = args.resume or (args.out if args.out and Path(args.out, "config.json").is_file()
                              else None)
        if run is None:
            return "stopped by Ctrl-C before the run started: nothing was recorded"
        return (f"stopped by Ctrl-C; every completed generation is recorded in {run}: "
                f"continue with onearm train --resume {run}")
    if args.command == "report":
        return (f"stopped by Ctrl-C before the report of {args.run_dir} was done; the run is "
                f"untouched and every file written is whole: make it with onearm report "
                f"{args.run_dir}")
    return f"{args.command} stopped by Ctrl-C before it was done: run it again to finish"


#: Exit status of a run stopped by a full disk (neither bad input nor a hardware fault).
DISK_FULL_EXIT = 1


def disk_full_message(exc: OSError, run_dir: Path | None = None) -> str:
    """A full disk named as such: where, and what to do (with ``run_dir``: resume it)."""
    on = f" writing {str(exc.filename)!r}" if exc.filename is not None else ""
    folder = run_dir if run_dir is not None else (
        Path(exc.filename).parent if exc.filename is not None else Path.cwd())
    then = (f"then continue with onearm train --resume {run_dir}" if run_dir is not None
            else "then run the command again")
    return (f"the disk is full{on} ({exc.strerror or 'no space left on device'}): free "
            f"space on the disk that holds {folder}, {then}")


def os_error_message(exc: OSError) -> str:
    """One line for an OS error on a path: the path, what the system said, the fix."""
    if exc.errno == errno.ENOSPC:
        return disk_full_message(exc)
    where = f"{str(exc.filename)!r}: " if exc.filename is not None else ""
    what = exc.strerror or exc.__class__.__name__
    return (f"{where}{what.lower()}: give a path in a folder you can write to (or read, for "
            "an input file)")


def entry() -> None:
    sys.exit(main())
