"""The ``onearm`` command. ``main(argv) -> exit code``; ``entry()`` is the console script.

Exit codes: 0 trained / done, 1 unexpected error, 2 bad input, 3 not converged,
4 hardware fault, 130 stopped by Ctrl-C or SIGTERM (the run is resumable).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from pathlib import Path

from onearm import __version__
from onearm.cli.progress import ProgressLine, bar
from onearm.cli import logs
from onearm.cli.options import add_setting_flags, given_settings
from onearm.cli.serve import serve_in_thread
from onearm.config import RunConfig, field_names, load_toml
from onearm.errors import BadInput, HardwareError, OnearmError
from onearm.learner.loop import train
from onearm.learner.runlog import mark_stopped
from onearm.reports.run_report import report
from onearm.stopping import sigterm_raises


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad input in one line with exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise BadInput(f"{self.prog}: {message} (see {self.prog} --help)")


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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--serve", metavar="[HOST:]PORT", help="serve the live page of this run "
                   "(onearm serve) from this process, on 127.0.0.1 unless HOST is given")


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
                                     "onearm.cli.reach", "onearm.cli.serve")


def _config_from_args(args) -> RunConfig:
    """The file's settings (``--config``), overridden by the flags given."""
    source = args.config or "settings"
    settings = field_names(load_toml(args.config), source) if args.config else {}
    flags = given_settings(args, SETTINGS)
    return RunConfig.from_dict({**settings, **flags}, source=source, flags=set(flags))


def _default_out(config) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{config.task}-{config.robot}-seed{config.seed}-{stamp}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def _train_progress(line: ProgressLine):
    """The loop's progress callback: a bar of generations and the largest error."""

    def progress(g: int, g_max: int, err, converged: bool) -> None:
        worst = max(abs(float(e)) for e in err) if len(err) else float("nan")
        line.show(f"{bar(g, g_max)} generation {g}/{g_max} largest |error| {worst:8.3f}",
                  force=converged)

    return progress


def _cmd_train(args) -> int:

    if args.resume:
        if args.config or given_settings(args, SETTINGS) or args.out:
            raise BadInput("--resume continues a run with its saved config: give no other "
                           "settings with it")
        run_dir, config, resume = Path(args.resume), None, True
    else:
        config = _config_from_args(args)
        run_dir, resume = Path(args.out) if args.out else _default_out(config), False
    line = ProgressLine(sys.stderr.isatty() and not args.quiet)
    server = None
    if args.serve:
        server = serve_in_thread(args.serve, run_dir)
    try:
        result = train(config, run_dir, resume=resume, progress=_train_progress(line))
    except KeyboardInterrupt:
        line.end()
        mark_stopped(run_dir, "stopped", "stopped by Ctrl-C, SIGTERM or the live page")
        print(f"onearm: stopped; every completed generation is recorded in {run_dir}: "
              f"continue with onearm train --resume {run_dir}", file=sys.stderr)
        return 130
    except HardwareError as exc:
        line.end()
        mark_stopped(run_dir, "hardware_fault", str(exc))
        raise
    finally:
        if server is not None:
            server.stop()
    line.end()
    return _print_result(result)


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
    print(f"not converged after {gens}: {cols}; error {errs}")
    print(f"all records kept in {result.run_dir}; try a larger --max-generations or --lr, "
          "or a larger --tolerance")
    return 3


def _cmd_report(args) -> int:

    print(report(args.run_dir, plots=not args.no_plots), end="")
    return 0


COMMANDS = {"train": _cmd_train, "report": _cmd_report}
#: Every setting of a run: ``train`` has a flag for each.
SETTINGS = tuple(f.name for f in dataclasses.fields(RunConfig))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    try:
        args = parser().parse_args(argv)
        logs.configure(args.log_level)
        with sigterm_raises():
            return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        if debug:
            raise
        print("onearm: stopped; the records are complete up to the last generation: resume "
              "with onearm train --resume DIR", file=sys.stderr)
        return 130
    except OnearmError as exc:
        if debug:
            raise
        print(f"onearm: error: {exc}", file=sys.stderr)
        return exc.exit_code


def entry() -> None:
    sys.exit(main())
