"""The simulated robot's uncertain physical parameters, their distributions, and variants.

A robot config for ``--robot sim`` (``--robot-config FILE.toml``) has three optional tables::

    [geometry]          # the build: where the arm is mounted, its links (:data:`GEOMETRY`)
    arm_yaw_deg = 20.0

    [params]            # values measured on your robot (e.g. written by `onearm sysid`):
    supply_voltage_v = 4.6          # fixed for the nominal robot AND every variant
    tip_friction = 0.9

    [distributions]     # replace the built-in distribution of a parameter for variants
    supply_voltage_v = { dist = "uniform", low = 4.3, high = 5.0 }
    mass_powerbank_kg = { dist = "normal", mean = 0.2, sd = 0.02 }

Variant 0 (the default) is the nominal robot: every parameter at its nominal value
(:data:`PARAMS`) unless ``[params]`` sets it. Variant N >= 1 is one draw, fixed by N alone,
of every parameter not set in ``[params]`` from its distribution; the draws are clipped to
the parameter's plausible range (``clip``), never to the looser validation range.
Distributions: ``uniform`` (low, high), ``normal`` (mean, sd), ``lognormal`` (median,
sigma: log-space sd), ``fixed`` (value). Vector parameters (the IMU's misalignment and
biases, 3 axes) take one draw per axis.

Every value, nominal or drawn, is checked against its physical range (``valid``): a
negative mass, a friction above 5 or a supply voltage outside the SG90's rating is bad
input (one line naming the value and the fix). Sources: docs/simulator.md.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from onearm.errors import BadInput

#: Seed stream of the variant draws: variant N uses ``default_rng([VARIANT_STREAM, N])``,
#: independent of the run's seed (the same variant is the same robot in every run).
VARIANT_STREAM = 8

#: The SG90's supply-voltage rating used for validation, volts (datasheet: 4.8 V
#: operating; the common rating 4.8-6 V; below 4 V the servo's control IC is out of spec).
VOLTAGE_RATING_V = (4.0, 6.0)


@dataclass(frozen=True)
class Param:
    """One uncertain parameter: nominal value, unit, validation range, variant spread."""

    nominal: float | tuple[float, float, float]
    unit: str
    valid: tuple[float, float]
    dist: dict[str, Any]
    clip: tuple[float, float]
    doc: str

    @property
    def size(self) -> int:
        return 3 if isinstance(self.nominal, tuple) else 1


def _u(lo, hi):
    return {"dist": "uniform", "low": lo, "high": hi}


def _n(mean, sd):
    return {"dist": "normal", "mean": mean, "sd": sd}


def _ln(median, sigma):
    return {"dist": "lognormal", "median": median, "sigma": sigma}


_MASS = (1e-4, 2.0)
_FRIC = (0.0, 5.0)

#: name -> Param. The order is the order of the variant draws (do not reorder: it would
#: change every variant).
PARAMS: dict[str, Param] = {
    "mass_plate_kg": Param(0.080, "kg", _MASS, _n(0.080, 0.010), (0.05, 0.11),
                           "chassis plate (kit spec ~80 g)"),
    "mass_powerbank_kg": Param(0.200, "kg", _MASS, _n(0.200, 0.030), (0.12, 0.28),
                               "5 V power bank (150-250 g for 4000-6000 mAh)"),
    "mass_pi_kg": Param(0.045, "kg", _MASS, _n(0.045, 0.003), (0.038, 0.052),
                        "Raspberry Pi 3 B (product brief 45 g) + breakout"),
    "mass_battery_kg": Param(0.045, "kg", _MASS, _n(0.045, 0.005), (0.035, 0.055),
                             "9 V battery (alkaline ~45 g, lithium ~35 g)"),
    "mass_servo_kg": Param(0.009, "kg", _MASS, _n(0.009, 0.0005), (0.008, 0.010),
                           "each SG90 (datasheet 9 g)"),
    "mass_upper_arm_kg": Param(0.010, "kg", _MASS, _n(0.010, 0.002), (0.005, 0.015),
                               "upper arm link (printed/aluminium, estimate)"),
    "mass_forearm_kg": Param(0.008, "kg", _MASS, _n(0.008, 0.002), (0.004, 0.012),
                             "forearm link (estimate)"),
    "tip_friction": Param(1.2, "", _FRIC, _ln(1.2, 0.2), (0.8, 1.8),
                          "rubber tip on the floor (rubber on wood/lino 0.8-1.5)"),
    "wheel_friction": Param(1.0, "", _FRIC, _ln(1.0, 0.15), (0.67, 1.5),
                            "rubber tyres on the floor"),
    "caster_friction": Param(0.15, "", _FRIC, _ln(0.15, 0.3), (0.05, 0.45),
                             "ball caster, effective sliding coefficient (estimate)"),
    "axle_friction_nm": Param(0.002, "N m", (0.0, 0.1), _ln(0.002, 0.4), (0.0008, 0.005),
                              "passive wheel axle Coulomb friction (estimate)"),
    "floor_friction_scale": Param(1.0, "", (0.05, 3.0), _u(0.8, 1.2), (0.8, 1.2),
                                  "floor surface: multiplies every contact's friction"),
    "supply_voltage_v": Param(4.8, "V", VOLTAGE_RATING_V, _u(4.3, 5.3), (4.3, 5.3),
                              "servo supply (datasheet figures at 4.8 V; a regulated 9 V "
                              "battery sags under stall current)"),
    "torque_scale": Param(1.0, "", (0.2, 2.0), _n(1.0, 0.08), (0.8, 1.2),
                          "stall torque / the datasheet's 1.8 kg cm (unit spread)"),
    "deadband_us": Param(10.0, "us", (0.0, 50.0), _u(5.0, 15.0), (5.0, 15.0),
                         "servo deadband width (datasheet 10 us; 1900 us = 180 deg)"),
    "backlash_deg": Param(1.0, "deg", (0.0, 10.0), _u(0.3, 1.7), (0.3, 1.7),
                          "gear-train free play at the output (estimate)"),
    "gear_friction_nm": Param(0.01, "N m", (0.0, 0.1), _ln(0.01, 0.3), (0.005, 0.02),
                              "Coulomb friction of the plastic gear train (estimate)"),
    "contact_timeconst_s": Param(0.006, "s", (0.004, 0.05), _u(0.004, 0.008), (0.004, 0.008),
                                 "MuJoCo contact solref time constant (smaller = stiffer; "
                                 "0.006 s: tip sinks < 1 mm at rest)"),
    "imu_misalign_deg": Param((0.0, 0.0, 0.0), "deg", (-20.0, 20.0), _n(0.0, 1.0),
                              (-3.0, 3.0), "MPU6050 breakout mounting, roll/pitch/yaw"),
    "imu_accel_scale": Param(1.0, "", (0.5, 1.5), _u(0.97, 1.03), (0.97, 1.03),
                             "accelerometer sensitivity (datasheet tolerance +-3 %)"),
    "imu_gyro_scale": Param(1.0, "", (0.5, 1.5), _u(0.97, 1.03), (0.97, 1.03),
                            "gyro sensitivity (datasheet tolerance +-3 %)"),
    "imu_accel_bias_mg": Param((0.0, 0.0, 0.0), "mg", (-200.0, 200.0), _n(0.0, 10.0),
                               (-30.0, 30.0), "residual accel bias after calibration"),
    "imu_gyro_bias_dps": Param((0.0, 0.0, 0.0), "deg/s", (-50.0, 50.0), _n(0.0, 1.0),
                               (-3.0, 3.0), "residual gyro bias after calibration"),
    # appended (the draws above keep their order): the servo's inner parameters
    "gear_damping_nms": Param(0.001, "N m s/rad", (0.0, 0.05), _ln(0.001, 0.4), (0.0004, 0.0025),
                              "viscous loss of the gear train at the output (estimate; inside "
                              "the datasheet's no-load speed)"),
    "armature_kgm2": Param(2e-4, "kg m^2", (1e-6, 5e-3), _ln(2e-4, 0.4), (0.9e-4, 4.4e-4),
                           "rotor inertia reflected to the output: rotor 0.3-1.5e-8 kg m^2 x "
                           "gear ratio 120-170 squared (estimate)"),
    "servo_kp_nm_rad": Param(2.0, "N m/rad", (0.2, 20.0), _ln(2.0, 0.3), (1.1, 3.6),
                             "servo amplifier's proportional gain: full drive beyond "
                             "stall/kp = 5 deg of error (estimate, 3-9 deg)"),
}

_FIXED = {"dist": "fixed"}

#: The build's geometry, the robot config's ``[geometry]`` table: where the arm is mounted
#: and how long its links are. Not drawn for variants (a variant is the same build with
#: other part tolerances); a builder enters their own measurements.
GEOMETRY: dict[str, Param] = {
    "arm_x_m": Param(0.095, "m", (0.0, 0.12), _FIXED, (0.0, 0.12),
                     "shoulder axis, forward of the chassis centre (the plate reaches 0.08)"),
    "arm_y_m": Param(-0.03, "m", (-0.05, 0.05), _FIXED, (-0.05, 0.05),
                     "shoulder axis, left of the centre line (negative: right)"),
    "arm_yaw_deg": Param(-15.0, "deg", (-60.0, 60.0), _FIXED, (-60.0, 60.0),
                         "the arm's plane of motion turned about the vertical (positive: "
                         "the tip swings to the left of straight ahead; the default build "
                         "has it 15 deg to the right, so its strokes turn it clockwise)"),
    "upper_arm_m": Param(0.07, "m", (0.03, 0.15), _FIXED, (0.03, 0.15),
                         "shoulder axis to elbow axis"),
    "forearm_m": Param(0.08, "m", (0.03, 0.15), _FIXED, (0.03, 0.15),
                       "elbow axis to the centre of the rubber tip"),
}


DISTS = {"uniform": ("low", "high"), "normal": ("mean", "sd"),
         "lognormal": ("median", "sigma"), "fixed": ("value",)}


def _is_num(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def check_value(name: str, v: Any, source: str = "robot config") -> float | tuple:
    """The value as float (or 3-tuple), or :class:`BadInput` naming it and the fix."""
    if name not in PARAMS and name not in GEOMETRY:
        raise BadInput(f"{source}: unknown parameter {name!r}: valid parameters are "
                       f"{', '.join(PARAMS)}; [geometry]: {', '.join(GEOMETRY)}")
    p = PARAMS[name] if name in PARAMS else GEOMETRY[name]
    lo, hi = p.valid
    unit = f" {p.unit}" if p.unit else ""
    if p.size == 3:
        if not (isinstance(v, (list, tuple)) and len(v) == 3 and all(_is_num(x) for x in v)):
            raise BadInput(f"{source}: {name} = {v!r} is invalid: give 3 numbers (x, y, z), "
                           f"e.g. {name} = [0, 0, 0]")
        bad = [x for x in v if not lo <= x <= hi]
        if bad:
            raise BadInput(f"{source}: {name} = {list(v)!r} is out of range: give each axis "
                           f"in [{lo:g}, {hi:g}]{unit}")
        return tuple(float(x) for x in v)
    if not _is_num(v):
        raise BadInput(f"{source}: {name} = {v!r} is invalid: give a number{unit}, e.g. "
                       f"{name} = {p.nominal:g}")
    if not lo <= v <= hi:
        what = ("the SG90's rating" if name == "supply_voltage_v" else "its physical range")
        raise BadInput(f"{source}: {name} = {v!r} is outside {what}: give a value in "
                       f"[{lo:g}, {hi:g}]{unit}")
    return float(v)


def check_dist(name: str, d: Any, source: str = "robot config") -> dict[str, Any]:
    """A validated distribution table for parameter ``name``."""
    if name not in PARAMS:
        raise BadInput(f"{source}: [distributions] names unknown parameter {name!r}: valid "
                       f"parameters are {', '.join(PARAMS)}")
    if not isinstance(d, dict) or "dist" not in d:
        raise BadInput(f"{source}: distribution of {name} = {d!r} is invalid: give a table, "
                       f"e.g. {name} = {{ dist = \"uniform\", low = 1, high = 2 }}")
    kind = d["dist"]
    if kind not in DISTS:
        raise BadInput(f"{source}: distribution {kind!r} of {name} is unknown: use one of "
                       f"{', '.join(DISTS)}")
    need = DISTS[kind]
    extra = sorted(set(d) - set(need) - {"dist"})
    missing = [k for k in need if k not in d]
    if extra or missing:
        raise BadInput(f"{source}: distribution of {name} ({kind}) needs exactly "
                       f"{', '.join(need)}; got {'unknown ' + extra[0] if extra else 'no ' + missing[0]}")
    for k in need:
        if not _is_num(d[k]):
            raise BadInput(f"{source}: {name}.{k} = {d[k]!r} is invalid: give a number")
    if kind == "uniform" and not d["low"] <= d["high"]:
        raise BadInput(f"{source}: {name}: uniform low {d['low']} > high {d['high']}: swap them")
    if kind in ("normal", "lognormal") and d[need[1]] < 0:
        raise BadInput(f"{source}: {name}.{need[1]} = {d[need[1]]} is negative: give >= 0")
    if kind == "lognormal" and d["median"] <= 0:
        raise BadInput(f"{source}: {name}.median = {d['median']} must be > 0")
    lo, hi = PARAMS[name].valid
    span = {"uniform": (d.get("low"), d.get("high")), "fixed": (d.get("value"),) * 2,
            "normal": (d.get("mean"),) * 2, "lognormal": (d.get("median"),) * 2}[kind]
    if not (lo <= span[0] and span[1] <= hi):
        raise BadInput(f"{source}: distribution of {name} reaches outside [{lo:g}, {hi:g}] "
                       f"{PARAMS[name].unit}: give values inside it")
    return dict(d)


def _draw(d: dict[str, Any], rng: np.random.Generator, size: int) -> np.ndarray:
    kind = d["dist"]
    if kind == "uniform":
        return rng.uniform(d["low"], d["high"], size)
    if kind == "normal":
        return rng.normal(d["mean"], d["sd"], size)
    if kind == "lognormal":
        return d["median"] * np.exp(rng.normal(0.0, d["sigma"], size))
    return np.full(size, float(d["value"]))


@dataclass(frozen=True)
class SimParams:
    """One robot: every parameter's value (units in :data:`PARAMS`)."""

    values: dict[str, Any]
    variant: int = 0

    def __getitem__(self, name: str):
        return self.values[name]

    def to_toml(self) -> str:
        """``[geometry]`` and ``[params]`` tables' text that ``--robot-config`` accepts."""
        lines = ["[geometry]"] + [f"{k} = {float(self.values[k])!r}" for k in GEOMETRY
                                  if k in self.values] + ["", "[params]"]
        for k, v in self.values.items():
            if k in GEOMETRY:
                continue
            if isinstance(v, tuple):
                lines.append(f"{k} = [{', '.join(repr(float(x)) for x in v)}]")
            else:
                lines.append(f"{k} = {float(v)!r}")
        return "\n".join(lines) + "\n"


def nominal() -> SimParams:
    return SimParams({**{k: p.nominal for k, p in PARAMS.items()},
                      **{k: g.nominal for k, g in GEOMETRY.items()}})


def make_params(variant: int = 0, fixed: dict[str, Any] | None = None,
                dists: dict[str, dict[str, Any]] | None = None,
                source: str = "robot config") -> SimParams:
    """Variant ``variant`` (0 = nominal) with ``fixed`` values and ``dists`` overrides.

    Every parameter's draw is made for N >= 1 whether or not it is fixed, so fixing one
    parameter leaves the others' draws unchanged."""
    if isinstance(variant, bool) or not isinstance(variant, int) or variant < 0:
        raise BadInput(f"variant {variant!r} is invalid: give a whole number >= 0 "
                       "(0 = the nominal robot), e.g. --variant 3")
    fixed = {k: check_value(k, v, source) for k, v in (fixed or {}).items()}
    dists = {k: check_dist(k, d, source) for k, d in (dists or {}).items()}
    rng = np.random.default_rng([VARIANT_STREAM, variant])
    values: dict[str, Any] = {}
    for name, p in PARAMS.items():
        d = dists.get(name, p.dist)
        draw = np.clip(_draw(d, rng, p.size), *p.clip) if name not in dists else _draw(d, rng, p.size)
        if name in fixed:
            values[name] = fixed[name]
        elif variant == 0:
            values[name] = p.nominal
        else:
            v = tuple(float(x) for x in draw) if p.size == 3 else float(draw[0])
            values[name] = check_value(name, v, f"{source} (variant {variant})")
    for name, g in GEOMETRY.items():
        values[name] = fixed.get(name, g.nominal)
    return SimParams(values, variant)


#: The builds that ship with onearm (``--robot-config NAME`` for ``NAME.toml`` here).
BUILDS = Path(__file__).resolve().parents[2] / "assets" / "builds"


def build_names() -> list[str]:
    """The names of the builds that ship with onearm (``--robot-config straight``)."""
    return sorted(f.stem for f in BUILDS.glob("*.toml"))


def robot_config_path(path: str | Path) -> Path:
    """``path``, or the shipped build of that name when ``path`` is a bare name (no folder,
    no suffix) that is no file here."""
    p = Path(path)
    if not p.exists() and p.parent == Path(".") and not p.suffix and p.name in build_names():
        return BUILDS / f"{p.name}.toml"
    return p


def read_robot_config(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The validated ``[params]`` and ``[distributions]`` tables of a sim robot config:
    a file, or the name of a build that ships with onearm (:func:`build_names`)."""
    p = robot_config_path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"robot config {str(p)!r} cannot be read ({exc.__class__.__name__}): "
                       f"check the path, or name a build that ships with onearm "
                       f"({', '.join(build_names())})") from None
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"robot config {str(p)!r} is not valid TOML ({exc}): fix the file") from None
    unknown = sorted(set(data) - {"geometry", "params", "distributions"})
    if unknown:
        raise BadInput(f"robot config {str(p)!r}: unknown table or key {unknown[0]!r}: a sim "
                       "robot config has only [geometry], [params] and [distributions]")
    for t in ("geometry", "params", "distributions"):
        if not isinstance(data.get(t, {}), dict):
            raise BadInput(f"robot config {str(p)!r}: {t} must be a table, [{t}]")
    for t, names, other in (("geometry", GEOMETRY, "params"), ("params", PARAMS, "geometry")):
        wrong = sorted(k for k in data.get(t, {}) if k not in names and k in
                       (PARAMS if t == "geometry" else GEOMETRY))
        if wrong:
            raise BadInput(f"robot config {str(p)!r}: {wrong[0]} belongs in [{other}], not [{t}]")
    fixed = {k: check_value(k, v, str(p)) for k, v in data.get("params", {}).items()}
    fixed.update({k: check_value(k, v, str(p)) for k, v in data.get("geometry", {}).items()})
    dists = {k: check_dist(k, d, str(p)) for k, d in data.get("distributions", {}).items()}
    return fixed, dists


def load_robot_config(path: str | Path | None, variant: int = 0) -> SimParams:
    """Read a ``--robot sim`` robot config (see module doc) and make variant ``variant``."""
    if path is None:
        return make_params(variant)
    fixed, dists = read_robot_config(path)
    return make_params(variant, fixed, dists, str(path))


#: The key of a sim or emulated Pi run's config.json (and a ``sysid --record`` folder's,
#: a reach's on those robots) that records the simulated robot it ran on
#: (:func:`robot_record`).
RECORD_KEY = "sim_robot"

#: When the default build changed: before, ``[geometry] arm_yaw_deg`` was 0 (the build that
#: now ships as ``--robot-config straight``); runs made then record no build.
DEFAULT_BUILD_CHANGED = "2026-12-17"


def robot_record(path: str | Path | None, variant: int = 0) -> dict[str, Any]:
    """What a sim run records of its robot: the build's ``geometry`` (all of it, resolved:
    the robot config's values, else the nominal ones), the ``params`` the robot config sets
    (resolved, validated values) and, for a variant run (``variant`` >= 1), the
    ``distributions`` it sets. The nominal parameter values are the simulator's own, like
    its model, and come with onearm's version; the build and the measured values are what
    a robot config chooses, and what changes under a run when the file is edited."""
    fixed, dists = read_robot_config(path) if path is not None else ({}, {})
    values = make_params(variant, fixed, dists, str(path)).values
    rec: dict[str, Any] = {
        "geometry": {k: values[k] for k in GEOMETRY},
        "params": {k: list(fixed[k]) if isinstance(fixed[k], tuple) else fixed[k]
                   for k in PARAMS if k in fixed}}
    if variant and dists:
        rec["distributions"] = {k: dists[k] for k in PARAMS if k in dists}
    return rec


def record_differences(recorded: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """Each value where a run's recorded robot (:func:`robot_record`) differs from
    ``current``, as ``name recorded R, now C`` (``[geometry]`` first); empty if they
    agree."""
    out = []
    for table in ("geometry", "params", "distributions"):
        was, now = recorded.get(table, {}), current.get(table, {})
        for name in [*now, *(k for k in was if k not in now)]:
            a, b = was.get(name), now.get(name)
            if json.loads(json_text(a)) != json.loads(json_text(b)):  # 1 == 1.0, [] == ()
                shown = name if table != "distributions" else f"distribution of {name}"
                out.append(f"{shown} recorded {_shown(a)}, now {_shown(b)}")
    return out


def json_text(v: Any) -> str:
    """``v`` as config.json holds it (tuples as lists), for comparing and showing."""
    return json.dumps(v, sort_keys=True)


def _shown(v: Any) -> str:
    if v is None:
        return "unset"
    if isinstance(v, float) and float(f"{v:g}") == v:
        return f"{v:g}"
    return json_text(v)


def yaw_unrecorded(path: str | Path | None) -> bool:
    """Whether a sim run with robot config ``path`` and no record of its build may have
    been made on another build than it resolves to now: its robot config sets no
    ``[geometry] arm_yaw_deg``, whose default changed on :data:`DEFAULT_BUILD_CHANGED`."""
    fixed, _ = read_robot_config(path) if path is not None else ({}, {})
    return "arm_yaw_deg" not in fixed


def simulated(robot: str, path: str | Path | None, variant: int = 0,
              emulate: bool = False) -> tuple[str | Path | None, int] | None:
    """The sim robot config and variant of the simulated robot a record is made on:
    ``robot`` ``sim``'s own (``path``, ``variant``); the emulated Pi's (``emulate``), whose
    devices the default build drives (``path`` is then the Pi's TOML): (None, 0); None for
    a robot with no simulator (kinematic, the real Pi)."""
    if robot == "sim":
        return path, variant
    return (None, 0) if robot == "pi" and emulate else None


def robot_meta(robot: str, path: str | Path | None, variant: int = 0,
               emulate: bool = False) -> dict[str, Any]:
    """The keys a record's config.json adds for the robot it is made on: for a simulated
    robot (:func:`simulated`: ``sim``, the emulated Pi), :data:`RECORD_KEY`
    (:func:`robot_record`); none for another robot."""
    sim = simulated(robot, path, variant, emulate)
    return {} if sim is None else {RECORD_KEY: robot_record(*sim)}


def check_recorded(meta: dict[str, Any], path: str | Path | None, variant: int, what: str,
                   given: bool = False, new: str = "start a new run",
                   emulated: bool = False) -> None:
    """BadInput unless the robot recorded in ``meta`` (a config.json's content) is the one
    robot config ``path`` (``given`` on the command line, else the saved one) resolves to
    now; a record without it passes (:func:`yaw_unrecorded` tells whether to warn).
    ``what`` names the record and how it goes on, e.g. ``--resume runs/a``; ``new`` is
    the other fix, starting afresh, and the only one for the ``emulated`` Pi, which has
    no sim robot config (it runs on the default build, ``path`` None)."""
    if RECORD_KEY not in meta:
        return
    rec = meta[RECORD_KEY]
    if not isinstance(rec, dict) or not all(isinstance(rec.get(t, {}), dict) for t in
                                            ("geometry", "params", "distributions")):
        raise BadInput(f"{what}: config.json's {RECORD_KEY} {json_text(rec)[:60]} is not a "
                       f"record of a robot: the records were edited; {new}")
    diffs = record_differences(rec, robot_record(path, variant))
    if not diffs:
        return
    more = f" (and {len(diffs) - 1} more)" if len(diffs) > 1 else ""
    if emulated:
        raise BadInput(f"{what}: made on another robot than the default build the emulated "
                       f"Pi runs on gives now: {diffs[0]}{more} (config.json's {RECORD_KEY}): "
                       f"{new}")
    if given:
        source, fix = f"--robot-config {path}", "give the robot config it was made on"
    elif path is not None and robot_config_path(path).parent != BUILDS:
        source = f"its robot config {str(path)!r}"
        fix = f"restore {path} as it was"
    else:
        source = "the default build" if path is None else f"the shipped build {path!r}"
        fix = "give --robot-config FILE.toml with the recorded values"
    raise BadInput(f"{what}: made on another robot than {source} gives now: {diffs[0]}{more} "
                   f"(config.json's {RECORD_KEY}): {fix}, or {new}")


def unrecorded_warning(meta: dict[str, Any], path: str | Path | None, what: str,
                       emulated: bool = False) -> str | None:
    """The warning for a sim record whose config.json (``meta``) does not record its
    robot, made with robot config ``path`` (the ``emulated`` Pi: None, the default
    build), if it may have been made on another build than the one it resolves to now;
    else None. ``what``: the record and its command."""
    if RECORD_KEY in meta or not yaw_unrecorded(path):
        return None
    if emulated:
        fix = "the emulated Pi runs on the default build alone: start a new run"
    elif path is None:
        fix = "resume it with --robot-config straight"
    else:
        fix = f"add arm_yaw_deg = 0.0 to {path}'s [geometry] table before resuming it"
    return (f"warning: {what}: its config.json does not record the build it was made on, "
            f"and the default build became the yawed one (arm_yaw_deg -15, was 0) on "
            f"{DEFAULT_BUILD_CHANGED}: if it was made on the old default, {fix}")
