"""The run's whole configuration: enough, with its seed, to reproduce the run alone.

Loaded from TOML (``--config FILE.toml``, the same field names), overridden by CLI
flags, validated at once, and saved as ``config.json`` in the run directory.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from onearm.errors import BadInput
from onearm.learner.angles import PRESETS
from onearm.learner.optim import OPTIMIZERS, SCHEDULES

ROBOTS = ("kinematic", "sim", "pi")
TASKS = ("target", "crawl", "turn")

#: Defaults that differ by task, applied by :meth:`RunConfig.from_dict` (the CLI and TOML
#: files) to settings not given. The dataclass defaults are those of ``target`` (the
#: paper's Case 1). Physical tasks learn from noisy measured motion with an estimated
#: gradient, where the paper's robot used H = 20 (section 4); measured in BENCHMARKS.md.
_PHYSICAL = {"robot": "sim", "hidden": 20, "lr": 0.03, "optimizer": "gd", "tolerance": 0.5,
             "max_generations": 200, "explore_strokes": 16, "probe_step": 0.05,
             "trust_region": True, "confirm_strokes": 2}
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "target": {},
    "crawl": dict(_PHYSICAL),
    "turn": dict(_PHYSICAL),
}


@dataclass
class RunConfig:
    """One run of the generation loop."""

    robot: str = "kinematic"
    """Which robot performs the strokes: ``kinematic`` (the paper's simulation: servos
    reach the angles exactly), ``sim`` (MuJoCo physics) or ``pi`` (the real robot)."""

    task: str = "target"
    """What the robot must achieve: ``target`` (required angles, the paper's section 3),
    ``crawl`` (forward displacement per stroke, heading held) or ``turn`` (a heading
    change per stroke)."""

    hidden: int = 2
    """Number of sigmoid neurons in the hidden layer (H)."""

    lr: float = 0.8
    """Learning rate (the first one, when a schedule changes it)."""

    tolerance: float = 1.0
    """Error tolerance, in the task's units: degrees per servo for ``target``, cm of
    forward displacement for ``crawl``, degrees of heading for ``turn``."""

    target: list[float] = field(default_factory=lambda: [90.0, 120.0])
    """Required servo angles in degrees, one per servo (``target`` task)."""

    angle_range: str = "servo"
    """Normalization preset: ``servo`` (0..180 degrees, section 2.4's formula; on the
    ``sim`` and ``pi`` robots, each servo's own limits from the model or calibration) or
    ``paper-tables`` (-180..180 degrees, the scale of the paper's Tables 3 and 4)."""

    seed: int = 0
    """Seed of the run's one random generator (weights, input value, probes, noise)."""

    max_generations: int = 10000
    """Stop, unconverged (exit code 3), after this many generations."""

    optimizer: str = "gd"
    """``gd`` (the paper's gradient descent), ``momentum``, ``adam`` or ``lm``."""

    schedule: str = "constant"
    """Learning-rate schedule: ``constant``, ``exp``, ``step``, ``inverse`` or ``bold``."""

    decay: float = 0.01
    """Decay per generation for the ``exp`` and ``inverse`` schedules."""

    step_every: int = 50
    """Generations between halvings for the ``step`` schedule."""

    momentum: float = 0.9
    """Momentum coefficient of the ``momentum`` optimizer."""

    max_step: float = 0.25
    """``lm``: largest change of any output in one generation, network units (a trust
    region: 0.25 of the servo range is 45 degrees on 0..180)."""

    input_value: float | None = None
    """Value of the input neuron; ``None`` draws it uniformly in [0, 1) from the seeded
    generator once at the start (the paper: "a random input is generated")."""

    required_dx_cm: float | None = 4.0
    """``crawl``: required forward displacement per stroke in cm, as the robot measures it;
    ``None`` (``"max"`` in TOML, ``--distance max``) asks for the most it can do."""

    heading_tolerance_deg: float = 5.0
    """``crawl``: largest heading change per stroke accepted, degrees."""

    turn_deg: float = -4.0
    """``turn``: required heading change per stroke, degrees (counter-clockwise +; the
    simulated robot turns clockwise only, up to about 4.5 degrees a stroke)."""

    init_network: str | None = None
    """Path of a saved network.json to start from instead of random weights (e.g. one
    trained in the simulator, to go on learning on the real robot). The run directory
    keeps a copy, and its saved config points to that copy."""

    gradient: str = "model"
    """Physical tasks: how dLoss/dOutputs is estimated from strokes: ``model`` (an online
    forward model of the robot learned from its own strokes), ``fd`` (finite-difference
    probes) or ``spsa`` (one simultaneous-perturbation probe)."""

    probe_step: float = 0.05
    """Physical tasks: size of a probe stroke's change of the outputs, network units
    (0.05 of the servo range: 9 degrees on 0..180)."""

    explore_strokes: int = 0
    """Physical tasks: exploration strokes spread over the servo box before generation 1
    (each a counted trial); the network then starts from the best of them. Not made when
    ``init_network`` gives the start."""

    patience: int = 20
    """``crawl`` with ``required_dx_cm = None``: generations without an improvement
    above the tolerance after which the run has converged."""

    trust_region: bool = False
    """Go back to the network of the best stroke after a much worse one, halving the step
    (see ``learn.TrustRegion``); on by default for physical tasks."""

    trust_margin: float = 0.5
    """How much worse than the best (loss units: about cm for ``crawl``) a stroke must be
    for the trust region to go back."""

    confirm_strokes: int = 0
    """Physical tasks: repeats of a stroke within tolerance (each a counted trial) that
    must all be within tolerance too before the run has converged; 2 by default for
    ``crawl`` and ``turn`` (0 = one stroke's reading is enough). Not for ``crawl`` with
    ``required_dx_cm = None``."""

    robot_config: str | None = None
    """``pi``: path to the servo calibration and wiring TOML (see examples/pi.toml);
    ``sim``: the simulated robot's parameters and variant distributions TOML
    (docs/simulator.md; ``onearm sysid`` writes one). Default none: the nominal robot."""

    variant: int = 0
    """``sim``: which robot of the population to simulate: 0 (default) = the nominal
    robot, N >= 1 = draw N of the uncertain parameters (masses, frictions, supply
    voltage, deadband, backlash, contact stiffness, IMU errors), fixed by N alone."""

    emulate: bool = False
    """``pi``: run the whole Pi stack against emulated devices fed by the simulator."""

    def validate(self) -> "RunConfig":
        """Raise :class:`BadInput` naming the first invalid field and the fix."""
        _choice("robot", self.robot, ROBOTS)
        _choice("task", self.task, TASKS)
        _choice("angle_range", self.angle_range, tuple(PRESETS))
        _int("hidden", self.hidden, 1, "--hidden 2")
        _int("max_generations", self.max_generations, 1, "--max-generations 10000")
        _int("seed", self.seed, 0, "--seed 0")
        _int("step_every", self.step_every, 1, "step_every = 50")
        _positive("lr", self.lr, "--lr 0.8")
        _positive("tolerance", self.tolerance, "--tolerance 1")
        _positive("heading_tolerance_deg", self.heading_tolerance_deg, "--heading-tolerance 5")
        _number("decay", self.decay, "decay = 0.01")
        if not 0 <= self.decay < 1:
            raise BadInput(f"decay {self.decay!r} is invalid: give a number in [0, 1)")
        _number("momentum", self.momentum, "momentum = 0.9")
        if not 0 <= self.momentum < 1:
            raise BadInput(f"momentum {self.momentum!r} is invalid: give a number in [0, 1)")
        _number("turn_deg", self.turn_deg, "--turn -3")
        _positive("max_step", self.max_step, "max_step = 0.25")
        _int("explore_strokes", self.explore_strokes, 0, "--explore 16")
        _int("patience", self.patience, 1, "patience = 20")
        _int("variant", self.variant, 0, "--variant 3")
        _int("confirm_strokes", self.confirm_strokes, 0, "--confirm 2")
        if self.variant and self.robot != "sim":
            raise BadInput(f"variant {self.variant} is for --robot sim only: drop --variant")
        _positive("trust_margin", self.trust_margin, "trust_margin = 0.5")
        if not isinstance(self.trust_region, bool):
            raise BadInput(f"trust_region {self.trust_region!r} is invalid: give true or false")
        _choice("gradient", self.gradient, ("model", "fd", "spsa"))
        _positive("probe_step", self.probe_step, "--probe-step 0.05")
        if self.probe_step >= 0.5:
            raise BadInput(f"probe_step {self.probe_step!r} is invalid: give a number in (0, 0.5)")
        if self.input_value is not None:
            _number("input_value", self.input_value, "--input 0.5")
        if self.required_dx_cm is not None:
            _number("required_dx_cm", self.required_dx_cm, "--distance 4")
        if (not isinstance(self.target, (list, tuple)) or len(self.target) != 2):
            raise BadInput(f"target {self.target!r} is invalid: give two angles in degrees, "
                           "e.g. --target 90 120")
        for v in self.target:
            _number("target", v, "--target 90 120")
        self.target = [float(v) for v in self.target]

        _choice("optimizer", self.optimizer, tuple(OPTIMIZERS))
        _choice("schedule", self.schedule, tuple(SCHEDULES))
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "config") -> "RunConfig":
        if not isinstance(d, dict):
            raise BadInput(f"{source}: expected a table of settings")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise BadInput(f"{source}: unknown setting {unknown[0]!r}: valid settings are "
                           f"{', '.join(sorted(known))}")
        d = dict(d)
        if d.get("required_dx_cm") == "max":
            d["required_dx_cm"] = None
        task = d.get("task", "target")
        for k, v in TASK_DEFAULTS.get(task, {}).items():
            d.setdefault(k, v)
        try:
            return cls(**d).validate()
        except BadInput as exc:
            raise BadInput(f"{source}: {exc}") from None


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
    return RunConfig.from_dict(d["config"], source=str(p))


# -- validation helpers ------------------------------------------------------------------
def _number(name: str, v: Any, example: str) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadInput(f"{name} {v!r} is invalid: give a finite number, e.g. {example}")


def _positive(name: str, v: Any, example: str) -> None:
    _number(name, v, example)
    if v <= 0:
        raise BadInput(f"{name} {v!r} is invalid: give a number > 0, e.g. {example}")


def _int(name: str, v: Any, lo: int, example: str) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise BadInput(f"{name} {v!r} is invalid: give a whole number >= {lo}, e.g. {example}")


def _choice(name: str, v: Any, choices: tuple[str, ...]) -> None:
    if v not in choices:
        raise BadInput(f"{name} {v!r} is unknown: use one of {', '.join(choices)}")
