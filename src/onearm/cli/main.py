"""The ``onearm`` command. ``main(argv) -> exit code``; ``entry()`` is the console script.

Exit codes: 0 trained / done, 1 unexpected error, 2 bad input, 3 not converged,
4 hardware fault, 130 stopped by Ctrl-C or SIGTERM (the run is resumable).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time
from pathlib import Path
from typing import Any

from onearm import __version__
from onearm.config import RunConfig, load_toml
from onearm.errors import BadInput, OnearmError
from onearm.learner.loop import train
from onearm.reports.run_report import report


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad input in one line with exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise BadInput(f"{self.prog}: {message} (see {self.prog} --help)")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _distance(text: str) -> float | str:
    return "max" if text == "max" else _number(text)


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train the network on a robot, one generation at a time",
                       description="Train the network generation by generation until the "
                       "error is within tolerance. The paper's Case 1: onearm train --hidden 2 "
                       "--lr 0.8 --tolerance 1 --target 90 120; Case 2: --lr 0.5 --tolerance 5.")
    p.add_argument("--robot", choices=["kinematic", "sim", "pi"],
                   help="kinematic (paper's simulation; default for target), sim (MuJoCo; "
                   "default for crawl/turn), pi (real robot)")
    p.add_argument("--task", choices=["target", "crawl", "turn"], help="what to learn")
    p.add_argument("--hidden", type=_whole,
                   help="hidden neurons H (default 2; crawl/turn 20)")
    p.add_argument("--lr", type=_number, help="learning rate (default 0.8; crawl/turn 0.03)")
    p.add_argument("--tolerance", type=_number,
                   help="error tolerance: degrees for target and turn, cm for crawl "
                   "(default 1; crawl/turn 0.5)")
    p.add_argument("--target", type=_number, nargs=2, metavar=("A", "B"),
                   help="required servo angles in degrees (default 90 120)")
    p.add_argument("--seed", type=_whole, help="seed of the run's random generator (default 0)")
    p.add_argument("--max-generations", type=_whole,
                   help="give up after this many (default 10000; crawl/turn 200)")
    p.add_argument("--optimizer", help="gd (the paper's, default), momentum, adam, lm")
    p.add_argument("--schedule", help="learning-rate schedule: constant, exp, step, inverse, bold")
    p.add_argument("--decay", type=_number, help="decay per generation of exp/inverse schedules")
    p.add_argument("--angle-range", help="normalization preset: servo (0..180) or paper-tables")
    p.add_argument("--input", type=_number, dest="input_value",
                   help="value of the input neuron (default: random, seeded)")
    p.add_argument("--distance", type=_distance, dest="required_dx_cm",
                   help="crawl: required forward cm per stroke, or max (default 4)")
    p.add_argument("--heading-tolerance", type=_number, dest="heading_tolerance_deg",
                   help="crawl: heading change allowed per stroke, degrees (default 5)")
    p.add_argument("--turn", type=_number, dest="turn_deg",
                   help="turn: required heading change per stroke, degrees, CCW + (default -4)")
    p.add_argument("--init-network", metavar="FILE",
                   help="start from this saved network.json instead of random weights")
    p.add_argument("--gradient", help="physical tasks: model (default), fd or spsa")
    p.add_argument("--probe-step", type=_number, help="physical tasks: probe size, network units")
    p.add_argument("--explore", type=_whole, dest="explore_strokes",
                   help="physical tasks: exploration strokes before generation 1 (default 16)")
    p.add_argument("--confirm", type=_whole, dest="confirm_strokes",
                   help="physical tasks: repeats that must confirm a converged stroke "
                   "(default 2)")
    p.add_argument("--robot-config", help="pi: servo calibration and wiring TOML; sim: robot "
                   "parameters and variant distributions TOML")
    p.add_argument("--variant", type=_whole, help="sim: robot N of the population (default 0 = "
                   "nominal)")
    p.add_argument("--emulate", action="store_true", default=None,
                   help="pi: run the whole Pi stack against emulated devices")
    p.add_argument("--config", metavar="FILE.toml", help="settings file (flags override it)")
    p.add_argument("--out", metavar="DIR", help="new run directory (default runs/<name>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="print the generation table and write the figures",
                       description="Print the paper's generation table (Tables 3 and 4) for "
                       "a run and write its figures (Figs 7-10) as PNG into DIR/report/.")
    p.add_argument("run_dir", metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="table only")


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="onearm", description="A one-armed robot that teaches itself to crawl.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")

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
                                     "onearm.cli.reach", "onearm.cli.sysid")


TRAIN_FIELDS = ("robot", "task", "hidden", "lr", "tolerance", "target", "seed",
                "max_generations", "optimizer", "schedule", "decay", "angle_range",
                "input_value", "required_dx_cm", "heading_tolerance_deg", "turn_deg",
                "init_network", "gradient", "probe_step", "explore_strokes", "robot_config",
                "emulate", "variant", "confirm_strokes")


def _config_from_args(args) -> Any:

    settings: dict[str, Any] = {}
    if args.config:
        settings.update(load_toml(args.config))
    for name in TRAIN_FIELDS:
        v = getattr(args, name)
        if v is not None:
            settings[name] = list(v) if name == "target" else v
    return RunConfig.from_dict(settings, source=args.config or "settings")


def _default_out(config) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{config.task}-{config.robot}-seed{config.seed}-{stamp}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


class _Bar:
    """A one-line progress bar on stderr; silent when stderr is not a terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.last = 0.0

    def __call__(self, g: int, g_max: int, err, converged: bool) -> None:
        now = time.monotonic()
        if not self.enabled or (now - self.last < 0.1 and not converged):
            return
        self.last = now
        width = 30
        done = int(width * g / g_max)
        worst = max(abs(float(e)) for e in err) if len(err) else float("nan")
        sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] generation {g}/{g_max} "
                         f"largest |error| {worst:8.3f}")
        sys.stderr.flush()

    def end(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _cmd_train(args) -> int:

    if args.resume:
        if args.config or any(getattr(args, n) is not None for n in TRAIN_FIELDS) or args.out:
            raise BadInput("--resume continues a run with its saved config: give no other "
                           "settings with it")
        run_dir, config, resume = Path(args.resume), None, True
    else:
        config = _config_from_args(args)
        run_dir, resume = Path(args.out) if args.out else _default_out(config), False
    bar = _Bar(sys.stderr.isatty() and not args.quiet)
    try:
        result = train(config, run_dir, resume=resume, progress=bar)
    except KeyboardInterrupt:
        bar.end()
        print(f"onearm: stopped; every completed generation is recorded in {run_dir}: "
              f"continue with onearm train --resume {run_dir}", file=sys.stderr)
        return 130
    bar.end()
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
    if result.status == "cannot_reach":
        b = result.best or {}
        at = "  ".join(f"servo{k + 1} {num(a)} deg" for k, a in enumerate(b.get("angles_deg", [])))
        print(f"this robot cannot make the requested stroke: after {gens} ({result.trials} "
              f"strokes) its best measured stroke was dx {num(b.get('dx_cm'))} cm, heading "
              f"{num(b.get('dheading_deg'))} deg ({at})")
        print(f"all records kept in {result.run_dir}; ask for less (--distance, --turn) "
              "or a larger --tolerance")
        return 3
    print(f"not converged after {gens}: {cols}; error {errs}")
    print(f"all records kept in {result.run_dir}; try a larger --max-generations or --lr, "
          "or a larger --tolerance")
    return 3


def _cmd_report(args) -> int:

    print(report(args.run_dir, plots=not args.no_plots), end="")
    return 0


COMMANDS = {"train": _cmd_train, "report": _cmd_report}


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    try:
        args = parser().parse_args(argv)
        previous = signal.signal(signal.SIGTERM, _sigterm)
        try:
            return COMMANDS[args.command](args)
        finally:
            signal.signal(signal.SIGTERM, previous)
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
