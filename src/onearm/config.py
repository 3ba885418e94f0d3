"""The run's whole configuration: enough, with its seed, to reproduce the run alone.

Every setting is a field of :class:`RunConfig`, written once: its default, its docstring
(the help of its flag, with units) and its metadata (:func:`setting`: the flag, metavar,
parser and choices), from which :mod:`onearm.cli.options` generates the flags of
``onearm train`` and ``onearm sweep``. In a TOML file (``--config FILE.toml``, see
examples/train.toml) a setting's key is its flag without the dashes (``distance`` for
``--distance``, ``max_generations`` or ``max-generations`` for ``--max-generations``); the
field names (``required_dx_cm``) are accepted too, so older files and the saved
``config.json`` keep working. Flags override the file; the result is validated at once
(errors name the setting as the user wrote it) and saved as ``config.json`` in the run
directory.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from onearm.errors import BadInput
from onearm.angles import PRESETS
from onearm.choices import GRADIENTS, OPTIMIZERS, SCHEDULES

ROBOTS = ("kinematic", "sim", "pi")

#: Largest hidden layer accepted, and the size above which a run is warned (measured on
#: Case 1, 20 seeds each, in BENCHMARKS.md: every run converges up to H = 100 at lr 0.8;
#: at H = 200 none does at lr 0.8; at H = 1000, 35 % do not even at lr 0.1).
MAX_HIDDEN, WARN_HIDDEN = 1000, 100
HIDDEN_WHY = ("with one input each output sums H hidden neurons weighted in [-1, 1], so a "
              "large H starts the outputs pinned at 0 or 1 and its steps (about lr x H/4) "
              "overshoot")


def hidden_warning(config: "RunConfig") -> str | None:
    """A one-line warning when ``config.hidden`` is above :data:`WARN_HIDDEN`."""
    if config.hidden <= WARN_HIDDEN:
        return None
    return (f"warning: hidden {config.hidden} is above {WARN_HIDDEN}, where runs saturate: "
            f"{HIDDEN_WHY}; H = 2..40 learns fastest, a smaller --lr helps")


INPUT_MODES = ("fixed", "random", "motion")
TASKS = ("target", "crawl", "turn")

#: The defaults that depend on the task: a field whose default is None takes
#: ``TASK_DEFAULTS[task]``'s value, else ``TARGET_DEFAULTS``' (:meth:`RunConfig.__post_init__`),
#: so that ``RunConfig(task="crawl")`` is the run ``onearm train --task crawl`` makes.
#: ``target`` is the paper's Case 1; physical tasks learn from noisy measured motion with an
#: estimated gradient, where the paper's robot used H = 20 (section 4); measured in
#: BENCHMARKS.md.
TARGET_DEFAULTS: dict[str, Any] = {
    "robot": "kinematic", "hidden": 2, "lr": 0.8, "optimizer": "gd", "tolerance": 1.0,
    "max_generations": 10000, "explore_strokes": 0, "trust_region": False,
    "confirm_strokes": 0, "line_search": False, "root_search": False}
_PHYSICAL = {"robot": "sim", "hidden": 20, "lr": 0.03, "tolerance": 0.5,
             "max_generations": 200, "explore_strokes": 16, "trust_region": True,
             "confirm_strokes": 2}
#: Per task, the defaults that differ from the target task's.
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "target": {},
    "crawl": dict(_PHYSICAL, line_search=True, root_search=True),
    "turn": dict(_PHYSICAL, root_search=True),
}
#: A sweep runs every run to its end (the vectorized engine has no saturation stop):
#: settings :mod:`onearm.studies` gives every run unless the sweep sets them.
SWEEP_DEFAULTS: dict[str, Any] = {"saturation_patience": 0}


# -- how a setting is typed ---------------------------------------------------------------
def parse_number(text: str) -> float:
    """A flag's text -> float; raises ValueError naming the text."""
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None


def parse_whole(text: str) -> int:
    """A flag's text -> int; raises ValueError naming the text."""
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a whole number") from None


def parse_range(text: str) -> list[float]:
    """``LOW:HIGH`` -> [low, high] (checked by :meth:`RunConfig.validate`)."""
    low, sep, high = text.partition(":")
    if not sep:
        raise ValueError(f"{text!r} is not a range: give LOW:HIGH, e.g. 1:4")
    return [parse_number(low), parse_number(high)]


def parse_distance(text: str) -> float | str | list[float]:
    """``--distance``: a number of cm, ``max``, or a range ``LOW:HIGH`` (the motion input)."""
    if ":" in text:
        return parse_range(text)
    return "max" if text == "max" else parse_number(text)


def parse_turn(text: str) -> float | list[float]:
    """``--turn``: degrees per stroke, or a range ``LOW:HIGH`` (``--turn=-4:-1``)."""
    return parse_range(text) if ":" in text else parse_number(text)


def setting(flag: str | None, *, parse: Callable[[str], Any] = str, metavar: Any = None,
            choices: tuple[str, ...] | None = None, nargs: int | None = None,
            example: Any = None, sweep_flag: str | None = None) -> dict[str, Any]:
    """A field's metadata: how the user writes the setting.

    Args:
        flag: the command-line flag (``--distance``); the TOML key is the flag without its
            dashes, ``-`` written ``_`` (``distance``, ``max_generations``). None: a field
            given through other settings, with no flag; its TOML key is its name.
        parse: text -> value for the command line (``bool`` makes an on/off flag).
        metavar: what the help shows for the value (a tuple with ``nargs``).
        choices: the allowed values (checked by :meth:`RunConfig.validate`, shown in help).
        nargs: number of values the flag takes (``--target A B``).
        example: a valid value, shown in error messages as the fix.
        sweep_flag: the flag's name in ``onearm sweep`` when it differs (``--seeds``).
    """
    return {"flag": flag, "parse": parse, "metavar": metavar, "choices": choices,
            "nargs": nargs, "example": example, "sweep_flag": sweep_flag}


def _field(default: Any = dataclasses.MISSING, **meta) -> Any:
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=setting(**meta))
    return field(default=default, metadata=setting(**meta))


@dataclass
class RunConfig:
    """One run of the generation loop."""

    robot: str = _field(None, flag="--robot", choices=ROBOTS, example="sim")
    """Which robot performs the strokes: ``kinematic`` (the paper's simulation: servos
    reach the angles exactly), ``sim`` (MuJoCo physics) or ``pi`` (the real robot)."""

    task: str = _field("target", flag="--task", choices=TASKS, example="crawl")
    """What the robot must achieve: ``target`` (required angles, the paper's section 3),
    ``crawl`` (forward displacement per stroke, heading held) or ``turn`` (a heading
    change per stroke)."""

    hidden: int = _field(None, flag="--hidden", parse=parse_whole, metavar="H", example=2)
    """Number of sigmoid neurons in the hidden layer (H)."""

    lr: float = _field(None, flag="--lr", parse=parse_number, example=0.8)
    """Learning rate (the first one, when a schedule changes it)."""

    tolerance: float = _field(None, flag="--tolerance", parse=parse_number, example=1)
    """Error tolerance, in the task's units: degrees per servo for ``target``, cm of
    forward displacement for ``crawl``, degrees of heading for ``turn``."""

    target: list[float] = _field([90.0, 120.0], flag="--target", parse=parse_number, nargs=2,
                                 metavar=("A", "B"), example=[90, 120])
    """Required servo angles in degrees, one per servo (``target`` task)."""

    angle_range: str = _field("servo", flag="--angle-range", choices=tuple(PRESETS),
                              example="servo")
    """Normalization preset: ``servo`` (0..180 degrees, section 2.4's formula; on the
    ``sim`` and ``pi`` robots, each servo's own limits from the model or calibration) or
    ``paper-tables`` (-180..180 degrees, the scale of the paper's Tables 3 and 4)."""

    seed: int = _field(0, flag="--seed", parse=parse_whole, example=0, sweep_flag="--seeds")
    """Seed of the run's one random generator (weights, input value, probes, noise)."""

    max_generations: int = _field(None, flag="--max-generations", parse=parse_whole,
                                  metavar="N", example=10000)
    """Stop, unconverged (exit code 3), after this many generations."""

    optimizer: str = _field(None, flag="--optimizer", choices=tuple(OPTIMIZERS), example="gd")
    """``gd`` (the paper's gradient descent), ``momentum``, ``adam`` or ``lm``."""

    schedule: str = _field("constant", flag="--schedule", choices=tuple(SCHEDULES),
                           example="constant")
    """Learning-rate schedule: ``constant``, ``exp``, ``step``, ``inverse`` or ``bold``."""

    decay: float = _field(0.01, flag="--decay", parse=parse_number, example=0.01)
    """Decay per generation for the ``exp`` and ``inverse`` schedules."""

    step_every: int = _field(50, flag="--step-every", parse=parse_whole, metavar="N",
                             example=50)
    """Generations between halvings for the ``step`` schedule."""

    momentum: float = _field(0.9, flag="--momentum", parse=parse_number, example=0.9)
    """Momentum coefficient of the ``momentum`` optimizer."""

    max_step: float = _field(0.25, flag="--max-step", parse=parse_number, example=0.25)
    """``lm``: largest change of any output in one generation, network units (a trust
    region: 0.25 of the servo range is 45 degrees on 0..180)."""

    input_value: float | None = _field(None, flag="--input", parse=parse_number, metavar="X",
                                       example=0.5)
    """Value of the input neuron; unset, it is drawn uniformly in [0, 1) from the seeded
    generator once at the start (the paper: "a random input is generated")."""

    input_mode: str = _field("fixed", flag="--input-mode", choices=INPUT_MODES, example="random")
    """The two readings of the paper's "a random input is generated": ``fixed`` (one
    value for the whole run, drawn once in [0, 1) unless ``input_value`` gives it) or
    ``random`` (a new value in [0, 1) drawn from the run's generator at the start of
    every generation after the first; the flow chart's reading) or, for ``crawl`` and
    ``turn``, ``motion``: the input is the requested motion, drawn as in ``random`` and
    mapped onto ``motion_range`` (input 0 asks for its low end, 1 for its high end), so
    that one network learns the whole family of strokes (the robot's inverse model)."""

    motion_range: list[float] | None = _field(None, flag=None, parse=parse_range,
                                              metavar="LOW:HIGH", example="1:4")
    """``input_mode = "motion"``: the requested motions per stroke, [low, high]: cm
    forward for ``crawl``, degrees of heading change for ``turn``; given as ``--distance
    LOW:HIGH`` or ``--turn=LOW:HIGH`` (no flag of its own; the field of config.json). The
    run has converged when ``onearm.tasks.physical.MOTION_STREAK`` generations in a row,
    each asking for another motion, are within tolerance."""

    required_dx_cm: float | None = _field(4.0, flag="--distance", parse=parse_distance,
                                          metavar="CM", example=4)
    """``crawl``: required forward displacement per stroke in cm, as the robot measures it;
    ``max`` asks for the most it can do."""

    heading_tolerance_deg: float = _field(5.0, flag="--heading-tolerance", parse=parse_number,
                                          metavar="DEG", example=5)
    """``crawl``: largest heading change per stroke accepted, degrees."""

    turn_deg: float = _field(-4.0, flag="--turn", parse=parse_turn, metavar="DEG",
                             example=-4)
    """``turn``: required heading change per stroke, degrees (counter-clockwise +). How
    far a robot turns depends on its build: the default simulated robot, its arm's plane
    turned 15 degrees to the right, turns clockwise only, by up to about 6 degrees a stroke;
    ``--robot-config yawed_left`` (the mirror) turns counter-clockwise, ``--robot-config
    straight`` hardly at all. A turn the robot cannot make ends the run
    ``cannot_reach``; one beyond both 45 degrees and 4 times what the exploration strokes
    measured is refused before the first generation."""

    init_network: str | None = _field(None, flag="--init-network", metavar="FILE",
                                      example="runs/sim/network.json")
    """Path of a saved network.json to start from instead of random weights (e.g. one
    trained in the simulator, to go on learning on the real robot). The run directory
    keeps a copy, and its saved config points to that copy."""

    gradient: str = _field("model", flag="--gradient", choices=GRADIENTS, example="model")
    """Physical tasks: how dLoss/dOutputs is estimated from strokes: ``model`` (an online
    forward model of the robot learned from its own strokes), ``fd`` (finite-difference
    probes) or ``spsa`` (one simultaneous-perturbation probe)."""

    probe_step: float = _field(0.05, flag="--probe-step", parse=parse_number, example=0.05)
    """Physical tasks: size of a probe stroke's change of the outputs, network units
    (0.05 of the servo range: 9 degrees on 0..180)."""

    explore_strokes: int = _field(None, flag="--explore", parse=parse_whole, metavar="N",
                                  example=16)
    """Physical tasks: exploration strokes spread over the servo box before generation 1
    (each a counted trial); the network then starts from the best of them. Not made when
    ``--init-network`` gives the start."""

    patience: int = _field(20, flag="--patience", parse=parse_whole, metavar="N", example=20)
    """``crawl`` with ``--distance max``: generations without an improvement above the
    tolerance after which the run has converged."""

    trust_region: bool = _field(None, flag="--trust-region", parse=bool, example=True)
    """Go back to the network of the best stroke after a much worse one, halving the step
    (see ``onearm.learner.strategies.trust_region``); on by default for physical tasks."""

    line_search: bool = _field(None, flag="--line-search", parse=bool, example=True)
    """Crawl with ``--distance max``: keep the best measured stroke as the incumbent and
    fit the network each generation to a new stroke one step from it along the estimated
    gradient, clipped to the servo limits, the step following measured success (see
    ``onearm.learner.strategies.line_search``; replaces the optimizer step and the trust
    region there); on by default for crawl, ignored by other tasks."""

    root_search: bool = _field(None, flag="--root-search", parse=bool, example=True)
    """Crawl with a fixed ``--distance``, turn with a ``--turn`` beyond its tolerance:
    search the stroke along lines from the home stroke (both servos at mid-range) towards
    the servo box's upper edges, a 1-D root find of the measured dx (crawl) or heading
    change (turn) by regula falsi, the network fitted each generation to the stroke it
    proposes; no exploration, no trust region; ``cannot_reach`` when no line can make the
    request (see ``onearm.learner.strategies.root_search``). On by default for crawl and
    turn; ``--no-root-search`` gives the exploration (``--explore``) and the gradient
    step with the trust region back."""

    line_step: float = _field(0.1, flag="--line-step", parse=parse_number, example=0.1)
    """``--line-search``: the first step, network output units (fractions of each servo's
    range; 0.1 = 18 degrees on 0..180); it then grows on success and shrinks on failure."""

    trust_margin: float = _field(0.5, flag="--trust-margin", parse=parse_number, example=0.5)
    """How much worse than the best (loss units: about cm for ``crawl``) a stroke must be
    for the trust region to go back."""

    confirm_strokes: int = _field(None, flag="--confirm", parse=parse_whole, metavar="N",
                                  example=2)
    """Physical tasks: repeats of a stroke within tolerance (each a counted trial) that
    must all be within tolerance too before the run has converged; 2 by default for
    ``crawl`` and ``turn`` (0 = one stroke's reading is enough). Not for ``crawl`` with
    ``required_dx_cm = None``."""

    saturation_patience: int = _field(20, flag="--saturation-patience", parse=parse_whole,
                                      metavar="N", example=20)
    """Stop the run, not converged (reason ``saturated``), after this many consecutive
    unconverged generations with an output of the network pinned at 0 or 1 (its sigmoid's
    slope y(1 - y) below 1e-4, within 0.02 degrees of a servo limit on 0..180): its
    gradient has vanished and gradient descent cannot move it. 0 never stops; sweeps run
    every run to its end (``SWEEP_DEFAULTS``)."""

    robot_config: str | None = _field(None, flag="--robot-config", metavar="FILE.toml",
                                      example="examples/pi.toml")
    """``pi``: path to the servo calibration and wiring TOML (see examples/pi.toml);
    ``sim``: the simulated robot's parameters and variant distributions TOML
    (docs/simulator.md; ``onearm sysid`` writes one). Default none: the nominal robot."""

    variant: int = _field(0, flag="--variant", parse=parse_whole, metavar="N", example=3)
    """``sim``: which robot of the population to simulate: 0 (default) = the nominal
    robot, N >= 1 = draw N of the uncertain parameters (masses, frictions, supply
    voltage, deadband, backlash, contact stiffness, IMU errors), fixed by N alone."""

    emulate: bool = _field(False, flag="--emulate", parse=bool, example=True)
    """``pi``: run the whole Pi stack against emulated devices fed by the simulator."""

    def __post_init__(self) -> None:
        """The task's defaults into the fields left None (see :data:`TASK_DEFAULTS`)."""
        own = TASK_DEFAULTS.get(self.task, {})
        for name, value in TARGET_DEFAULTS.items():
            if getattr(self, name) is None:
                setattr(self, name, own.get(name, value))

    def validate(self, flags: frozenset[str] | set[str] = frozenset()) -> "RunConfig":
        """Raise :class:`BadInput` naming the first invalid setting and the fix: as a flag
        (``--distance``) if its field is in ``flags``, else as a TOML key (``distance``)."""
        c = _Checker(flags)
        c.choice("robot", self.robot)
        c.choice("task", self.task)
        c.choice("angle_range", self.angle_range)
        c.whole("hidden", self.hidden, 1)
        if self.hidden > MAX_HIDDEN:
            c.fail("hidden", self.hidden, f"give at most {MAX_HIDDEN} ({HIDDEN_WHY})",
                   "too large")
        c.whole("saturation_patience", self.saturation_patience, 0)
        c.whole("max_generations", self.max_generations, 1)
        c.whole("seed", self.seed, 0)
        c.whole("step_every", self.step_every, 1)
        c.positive("lr", self.lr)
        c.positive("tolerance", self.tolerance)
        c.positive("heading_tolerance_deg", self.heading_tolerance_deg)
        c.fraction("decay", self.decay, "[0, 1)", lambda v: 0 <= v < 1)
        c.fraction("momentum", self.momentum, "[0, 1)", lambda v: 0 <= v < 1)
        c.number("turn_deg", self.turn_deg)
        c.positive("max_step", self.max_step)
        c.whole("explore_strokes", self.explore_strokes, 0)
        c.whole("patience", self.patience, 1)
        c.whole("variant", self.variant, 0)
        c.whole("confirm_strokes", self.confirm_strokes, 0)
        if self.variant and self.robot != "sim":
            raise _SettingError("variant", f"--variant {self.variant} is for --robot sim only: "
                                "drop --variant, or give --robot sim")
        c.positive("trust_margin", self.trust_margin)
        c.boolean("line_search", self.line_search)
        c.boolean("root_search", self.root_search)
        c.positive("line_step", self.line_step)
        c.fraction("line_step", self.line_step, "(0, 0.5)", lambda v: v < 0.5)
        c.boolean("trust_region", self.trust_region)
        c.boolean("emulate", self.emulate)
        c.choice("gradient", self.gradient)
        c.positive("probe_step", self.probe_step)
        c.fraction("probe_step", self.probe_step, "(0, 0.5)", lambda v: v < 0.5)
        if self.input_value is not None:
            c.number("input_value", self.input_value)
        c.choice("input_mode", self.input_mode)
        self._check_motion()
        if self.input_mode != "fixed" and self.input_value is not None:
            raise _SettingError("input_value", f"--input {self.input_value!r} cannot be used "
                                f"with input mode {self.input_mode!r}, which draws the input "
                                "every generation: drop --input or give --input-mode fixed")
        if self.required_dx_cm is not None:
            c.number("required_dx_cm", self.required_dx_cm)
            if self.task == "crawl" and self.input_mode != "motion" and self.required_dx_cm <= 0:
                c.fail("required_dx_cm", self.required_dx_cm, "the crawl asks for a forward "
                       "displacement per stroke: give a number of cm > 0, or max for the most "
                       "the robot can do", word="not forward")
        if not isinstance(self.target, (list, tuple)) or len(self.target) != 2:
            c.fail("target", self.target, "give two angles in degrees")
        for v in self.target:
            c.number("target", v)
        self.target = [float(v) for v in self.target]
        c.choice("optimizer", self.optimizer)
        c.choice("schedule", self.schedule)
        if self.emulate and self.robot != "pi":
            raise _SettingError("emulate", f"--emulate is for --robot pi (the Pi's devices "
                                f"emulated), not --robot {self.robot}: drop --emulate, or "
                                "give --robot pi")
        if self.robot_config is not None and self.robot == "kinematic":
            raise _SettingError("robot_config", "--robot-config is for --robot pi (wiring and "
                                "calibration) or --robot sim (the robot's parameters), not "
                                "--robot kinematic: drop it, or give --robot sim or pi")
        return self

    def _check_motion(self) -> None:
        flag = "--turn" if self.task == "turn" else "--distance"
        if self.input_mode != "motion":
            if self.motion_range is not None:
                raise BadInput(f"motion_range {self.motion_range!r} needs input_mode 'motion': "
                               f"give the range as {flag} LOW:HIGH")
            return
        if self.task not in ("crawl", "turn"):
            raise BadInput(f"input_mode 'motion' needs task crawl or turn, not {self.task!r}: "
                           "give --task crawl --distance 1:4")
        r = self.motion_range
        if (not isinstance(r, (list, tuple)) or len(r) != 2 or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                for v in r)):
            raise BadInput(f"motion range {r!r} is invalid: give two finite numbers, e.g. "
                           f"{flag} 1:4")
        if r[0] >= r[1]:
            raise BadInput(f"motion range {r[0]:g}:{r[1]:g} is "
                           f"{'empty' if r[0] == r[1] else 'reversed'}: give LOW:HIGH with "
                           f"LOW < HIGH, e.g. {flag} 1:4")
        if self.task == "crawl" and r[0] <= 0:
            raise BadInput(f"motion range {r[0]:g}:{r[1]:g} asks for strokes that do not go "
                           "forward: give LOW:HIGH with LOW > 0 cm, e.g. --distance 1:4")
        self.motion_range = [float(r[0]), float(r[1])]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "config",
                  flags: frozenset[str] | set[str] = frozenset()) -> "RunConfig":
        """A validated config from settings keyed by TOML key or field name (``distance``
        or ``required_dx_cm``), the task's defaults filling the rest. ``flags`` are the
        fields given on the command line: their errors name the flag, others are prefixed
        with ``source`` (the file)."""
        if not isinstance(d, dict):
            raise BadInput(f"{source}: expected a table of settings")
        d = field_names(d, source)
        if d.get("required_dx_cm") == "max":
            d["required_dx_cm"] = None
        for name in ("required_dx_cm", "turn_deg"):  # a range asks for the motion input
            v = d.get(name)
            if isinstance(v, str) and ":" in v:
                try:
                    v = parse_range(v)
                except ValueError as exc:
                    raise BadInput(f"{source}: {key_of(name)} {exc}") from None
            if isinstance(v, list):
                d["motion_range"] = v
                d.pop(name)
                d.setdefault("input_mode", "motion")
                if name in flags:
                    flags = set(flags) | {"motion_range"}
        try:
            return cls(**d).validate(flags)
        except _SettingError as exc:
            if exc.name in flags:
                raise BadInput(str(exc)) from None
            raise BadInput(f"{source}: {exc}") from None


# -- names: fields, flags, TOML keys ------------------------------------------------------
def flag_of(name: str) -> str:
    """The command-line flag of field ``name`` (``required_dx_cm`` -> ``--distance``);
    a field with no flag of its own is named by its TOML key."""
    return _FIELDS[name].metadata["flag"] or key_of(name)


def key_of(name: str) -> str:
    """The TOML key of field ``name``: its flag without the dashes (``distance``), or the
    name of a field with no flag."""
    flag = _FIELDS[name].metadata["flag"]
    return name if flag is None else flag.lstrip("-").replace("-", "_")


#: Flags that are gone, and what replaced them.
REMOVED_FLAGS = {"--motion-range": "give the range as --distance LOW:HIGH (crawl) or "
                                   "--turn=LOW:HIGH (turn), which also sets --input-mode motion"}


def field_names(d: dict[str, Any], source: str) -> dict[str, Any]:
    """Settings keyed by TOML key (``distance``, ``max-generations``) or field name
    (``required_dx_cm``) -> keyed by field name. An unknown key, or one setting given
    twice, is an error naming it and the valid keys."""
    out: dict[str, Any] = {}
    spelled: dict[str, str] = {}
    for k, v in d.items():
        name = _BY_KEY.get(k.replace("-", "_")) if isinstance(k, str) else None
        if name is None:
            raise BadInput(f"{source}: unknown setting {k!r}: valid settings are "
                           f"{', '.join(sorted(_BY_KEY_NEW))}")
        if name in out:
            raise BadInput(f"{source}: {key_of(name)!r} is given twice (as {spelled[name]!r} "
                           f"and {k!r}): give it once, as {key_of(name)!r}")
        out[name], spelled[name] = v, k
    return out


@functools.cache
def field_docs() -> dict[str, str]:
    """Each field's docstring (the string literal under it in the class body), as plain
    text on one line: the help of its flag."""
    tree = ast.parse(inspect.getsource(RunConfig))
    body = tree.body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            docs[node.target.id] = re.sub(r"``([^`]*)``", r"\1", " ".join(nxt.value.value.split()))
    return docs


def default_text(name: str) -> str:
    """``default 2; crawl/turn 20``: the field's default and the physical tasks' own."""
    def show(v):
        if v is None:
            return None
        if isinstance(v, bool):
            return "on" if v else "off"
        if isinstance(v, list):
            return " ".join(f"{x:g}" for x in v)
        return f"{v:g}" if isinstance(v, float) else str(v)

    f = _FIELDS[name]
    v = f.default_factory() if f.default is dataclasses.MISSING else f.default
    v = TARGET_DEFAULTS.get(name, v)
    base, phys = show(v), show(_PHYSICAL.get(name, v))
    if base is None:
        return ""
    return f"default {base}" + (f"; crawl/turn {phys}" if phys != base else "")


_FIELDS = {f.name: f for f in dataclasses.fields(RunConfig)}
_BY_KEY_NEW = {key_of(n): n for n in _FIELDS}
_BY_KEY = {**{n: n for n in _FIELDS}, **_BY_KEY_NEW}


# -- validation ----------------------------------------------------------------------------
class _SettingError(BadInput):
    """A setting's value is invalid; ``name`` is its field."""

    def __init__(self, name: str, message: str):
        super().__init__(message)
        self.name = name


class _Checker:
    """The checks of :meth:`RunConfig.validate`, naming a setting as the user wrote it."""

    def __init__(self, flags):
        self.flags = flags

    def _shown(self, name: str) -> str:
        return flag_of(name) if name in self.flags else key_of(name)

    def _example(self, name: str) -> str:
        ex = _FIELDS[name].metadata["example"]
        if name in self.flags:
            if isinstance(ex, bool):
                return flag_of(name)
            vals = ex if isinstance(ex, list) else [ex]
            return " ".join([flag_of(name)] + [str(v) for v in vals])
        return f"{key_of(name)} = {json.dumps(ex)}"

    def fail(self, name: str, v: Any, fix: str, word: str = "invalid") -> None:
        shown = ("true" if v else "false") if isinstance(v, bool) else repr(v)  # as TOML
        raise _SettingError(name, f"{self._shown(name)} {shown} is {word}: {fix}, e.g. "
                            f"{self._example(name)}")

    def number(self, name: str, v: Any) -> None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(name, v, "give a finite number")

    def positive(self, name: str, v: Any) -> None:
        self.number(name, v)
        if v <= 0:
            self.fail(name, v, "give a number > 0")

    def fraction(self, name: str, v: Any, interval: str, ok: Callable[[float], bool]) -> None:
        self.number(name, v)
        if not ok(v):
            self.fail(name, v, f"give a number in {interval}")

    def whole(self, name: str, v: Any, lo: int) -> None:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            self.fail(name, v, f"give a whole number >= {lo}")

    def boolean(self, name: str, v: Any) -> None:
        if not isinstance(v, bool):
            self.fail(name, v, "give true or false")

    def choice(self, name: str, v: Any) -> None:
        choices = _FIELDS[name].metadata["choices"]
        if v not in choices:
            raise _SettingError(name, f"{self._shown(name)} {v!r} is unknown: use one of "
                                f"{', '.join(choices)}")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file; errors name the file, the line and the fix."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"config file {str(p)!r} cannot be read ({exc.__class__.__name__}): "
                       "check the path") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"config file {str(p)!r} is not valid TOML ({exc}): fix the file") from None


def load_json_config(path: str | Path) -> RunConfig:
    """Read a run directory's config.json."""
    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInput(f"{str(p)!r} is missing: this is not an onearm run directory") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInput(f"{str(p)!r} is unreadable or corrupt ({exc.__class__.__name__}): "
                       "the run cannot be resumed") from None
    if not isinstance(d, dict) or "config" not in d:
        raise BadInput(f"{str(p)!r} is not an onearm run config")
    saved = dict(d["config"]) if isinstance(d["config"], dict) else d["config"]
    if isinstance(saved, dict):
        saved.setdefault("saturation_patience", 0)  # saved before runs stopped saturated
        saved.setdefault("root_search", False)  # saved before the root search
    return RunConfig.from_dict(saved, source=str(p))
