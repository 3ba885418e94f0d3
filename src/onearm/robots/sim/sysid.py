"""System identification: fit the simulator's uncertain parameters to recorded strokes.

Two kinds of folders hold strokes a robot made and measured:

* a training run (``onearm train``, task crawl or turn): every stroke it made (exploration,
  main, probe and confirmation strokes), its command and what the IMU measured
  (``networks.jsonl``, key ``measured``; older runs: the main strokes of
  ``generations.csv``). They cluster where the learner went.
* a recording (``onearm sysid --record DIR``, :func:`record`): a few strokes spread over
  the working region (:data:`WORKING_REGION`, :func:`design`), one row each in
  ``strokes.csv``.

Nothing else is used: a real robot's runs have no ground truth. :func:`fit` searches the
parameters named in ``names`` with CMA-ES (the ``cma`` package) for the simulated robot
whose strokes, each from the settled home pose, move as the recorded ones were measured to
(squared error of dx in cm and of the heading change in degrees, summed over the fitting
strokes). A quarter of the strokes, chosen to spread over what the strokes cover
(:func:`split`), or the strokes of other folders given as held out, are predicted after
the fit, beside the nominal robot's prediction of the same strokes; :func:`coverage` says
how much of the working region they cover.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from onearm.errors import BadInput, require
from onearm.records import CONFIG, CSV, LOCK, NETS, STOP, atomic_write, append_csv_row, fmt, \
    parse_csv, read_rows, take_lock
from onearm.robots.sim.params import GEOMETRY, PARAMS, RECORD_KEY, SimParams, check_value, \
    make_params, robot_meta

#: Parameters fitted by default: the four the motion is most sensitive to and that a
#: builder cannot weigh or read off a datasheet.
DEFAULT_FIT = ("tip_friction", "supply_voltage_v", "deadband_us", "contact_timeconst_s")

#: Search box of each fittable parameter (wider than the variants' plausible range: a
#: real robot may lie outside it), in the parameter's units.
SEARCH: dict[str, tuple[float, float]] = {
    "tip_friction": (0.3, 2.5), "wheel_friction": (0.3, 2.0), "caster_friction": (0.02, 0.6),
    "floor_friction_scale": (0.5, 1.5), "supply_voltage_v": (4.0, 6.0),
    "torque_scale": (0.5, 1.5), "deadband_us": (0.0, 30.0), "backlash_deg": (0.0, 4.0),
    "gear_friction_nm": (0.0, 0.04), "contact_timeconst_s": (0.004, 0.02),
    "axle_friction_nm": (0.0, 0.01),
}

HEADING_WEIGHT = 1.0  # cm per degree in the objective


@dataclass
class RecordedStroke:
    """One stroke of a recorded run, as the fit compares it with the simulator: the
    commanded servo angles (deg), the chassis' forward travel (cm) and turn (deg), and
    where it came from (``run:generation:kind``)."""

    command_deg: tuple[float, float]
    dx_cm: float
    dheading_deg: float
    source: str


#: The working region: the part of the servo box whose strokes move the robot, servo
#: degrees ((shoulder low, high), (elbow low, high)). On the default build's 15 deg grid
#: (nominal robot, in truth) every stroke with the shoulder below 105 deg moves it less than
#: 0.3 cm (the tip does not reach the floor), and with the shoulder at 105-135 deg only
#: elbows of 105 deg and more move it forward; the box above both holds strokes of -0.9 to
#: 10.3 cm and 0 to -6.1 deg.
WORKING_REGION = ((105.0, 180.0), (90.0, 180.0))

#: The working region is cut into CELLS x CELLS cells to say how much of it the held-out
#: strokes cover (:func:`coverage`); fewer than half the cells is "only one region".
CELLS = 3

#: Strokes a recording makes by default (``onearm sysid --record``): BENCHMARKS.md,
#: "System identification", measures held-out error against the count.
RECORD_STROKES = 16

#: A recording's folder: config.json (:data:`RECORD_KIND`, the robot's settings, the
#: planned commands), strokes.csv (one fsynced row per stroke made), stop.json after a
#: fault or a stop.
STROKES = "strokes.csv"
RECORD_KIND = "sysid_record"
STROKE_COLUMNS = ("stroke", "command1_deg", "command2_deg", "servo1_deg", "servo2_deg",
                  "dx_cm", "dy_cm", "dheading_deg", "true_dx_cm", "true_dy_cm",
                  "true_dheading_deg", "duration_s")


@dataclass
class HeldOut:
    """The fitted and the nominal robot's prediction error on the held-out strokes: RMS
    and worst (largest absolute error, with the stroke's command) of dx (cm) and heading
    change (deg), where the strokes came from (folder name -> count) and how many of the
    working region's cells they fall in (:func:`coverage`)."""

    strokes: list[RecordedStroke]
    rms: dict[str, float]
    worst: dict[str, tuple[float, tuple[float, float]]]
    nominal_rms: dict[str, float]
    nominal_worst: dict[str, tuple[float, tuple[float, float]]]
    sources: dict[str, int]
    region: tuple[tuple[float, float], tuple[float, float]]
    cells_covered: int
    cells: int

    @property
    def one_region(self) -> bool:
        """Whether the held-out strokes lie around one point of the working region, so
        their error says nothing of strokes elsewhere: all within a quarter of the
        region's diagonal of their mean command, or in fewer than half the cells that
        as many strokes could fill."""
        (s0, s1), (e0, e1) = self.region
        cmd = np.array([s.command_deg for s in self.strokes], dtype=float)
        reach = float(np.max(np.linalg.norm(cmd - cmd.mean(axis=0), axis=1)))
        return (reach < 0.25 * math.hypot(s1 - s0, e1 - e0)
                or 2 * self.cells_covered < min(len(self.strokes), self.cells))

    def centre(self) -> tuple[float, float]:
        """The held-out strokes' mean command, servo degrees."""
        c = np.mean([s.command_deg for s in self.strokes], axis=0)
        return float(c[0]), float(c[1])

    def lines(self) -> list[str]:
        """What ``onearm sysid`` prints about the held-out strokes."""
        (s0, s1), (e0, e1) = self.region
        src = ", ".join(f"{k} {v}" for k, v in self.sources.items())
        out = [f"held-out strokes: {len(self.strokes)} ({src}), in {self.cells_covered} of "
               f"the {self.cells} cells of the working region (shoulder {s0:g}-{s1:g}, "
               f"elbow {e0:g}-{e1:g} deg)"]
        for who, rms, worst in (("fitted robot", self.rms, self.worst),
                                ("nominal robot", self.nominal_rms, self.nominal_worst)):
            (wdx, cdx), (wdh, cdh) = worst["dx_cm"], worst["dheading_deg"]
            out.append(f"  {who}: dx RMS {rms['dx_cm']:.3f} cm, worst {wdx:.3f} cm at "
                       f"({cdx[0]:.0f}, {cdx[1]:.0f}); heading RMS {rms['dheading_deg']:.3f} "
                       f"deg, worst {wdh:.3f} deg at ({cdh[0]:.0f}, {cdh[1]:.0f})")
        if self.one_region:
            lo = np.min([s.command_deg for s in self.strokes], axis=0)
            hi = np.max([s.command_deg for s in self.strokes], axis=0)
            out.append(f"  these strokes lie only around ({self.centre()[0]:.0f}, "
                       f"{self.centre()[1]:.0f}) (shoulder {lo[0]:.0f}-{hi[0]:.0f}, elbow "
                       f"{lo[1]:.0f}-{hi[1]:.0f} deg): the figure covers that region alone; "
                       "record strokes spread over the working region with onearm sysid "
                       "--record DIR and fit them too")
        return out


@dataclass
class FitResult:
    """What :func:`fit` found: the fitted ``values`` (parameter units) and the robot they
    make, the RMS error on the ``n_fit`` fitting strokes, the held-out error, the
    simulated-robot evaluations made and the best objective after each CMA-ES generation."""

    names: tuple[str, ...]
    values: dict[str, float]
    params: SimParams
    fit_rms: dict[str, float]
    held: HeldOut
    n_fit: int
    evaluations: int
    history: list[float] = field(default_factory=list)

    @property
    def held_out_rms(self) -> dict[str, float]:
        return self.held.rms

    @property
    def nominal_held_out_rms(self) -> dict[str, float]:
        return self.held.nominal_rms

    @property
    def n_held_out(self) -> int:
        return len(self.held.strokes)


def design(n: int, region=WORKING_REGION) -> list[tuple[float, float]]:
    """``n`` strokes spread over ``region`` (servo degrees, as :data:`WORKING_REGION`):
    the 2-D Halton sequence (bases 2 and 3) from its second point, scaled to the box. Its
    first k points are spread for every k (a longer recording extends a shorter one), and
    no two strokes share a shoulder or an elbow angle."""
    (s0, s1), (e0, e1) = region
    out = []
    for i in range(1, n + 1):
        u, v = _radical_inverse(i, 2), _radical_inverse(i, 3)
        out.append((round(s0 + u * (s1 - s0), 3), round(e0 + v * (e1 - e0), 3)))
    return out


def _radical_inverse(i: int, base: int) -> float:
    f, r = 1.0, 0.0
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def split(strokes: list[RecordedStroke], region=WORKING_REGION
          ) -> tuple[list[RecordedStroke], list[RecordedStroke]]:
    """(fitting, held-out) strokes: a quarter (at least one) held out, chosen among the
    strokes inside the working region ``region`` (all of them if none is) to spread over
    what they cover: first the stroke nearest their mean command, then again and again
    the one farthest (in servo degrees) from those already held out. Strokes outside the
    region hardly move the robot, so any model predicts them: they are fitted, never held
    out. A run's strokes near one point give held-out strokes near it, a recording's give
    held-out strokes over the working region, its edges included."""
    inside = [i for i, s in enumerate(strokes) if _inside(s.command_deg, region)]
    pool = inside or list(range(len(strokes)))
    cmd = np.array([strokes[i].command_deg for i in pool], dtype=float)
    k = min(max(1, len(strokes) // 4), len(pool))
    first = int(np.argmin(np.linalg.norm(cmd - cmd.mean(axis=0), axis=1)))
    held = [first]
    dist = np.linalg.norm(cmd - cmd[first], axis=1)
    while len(held) < k:
        j = int(np.argmax(dist))
        held.append(j)
        dist = np.minimum(dist, np.linalg.norm(cmd - cmd[j], axis=1))
    chosen = {pool[j] for j in held}
    return ([s for i, s in enumerate(strokes) if i not in chosen],
            [strokes[i] for i in sorted(chosen)])


def _inside(command, region) -> bool:
    (s0, s1), (e0, e1) = region
    return s0 <= command[0] <= s1 and e0 <= command[1] <= e1


def coverage(commands, region=WORKING_REGION, cells: int = CELLS) -> int:
    """How many of the ``cells`` x ``cells`` cells of ``region`` hold at least one of
    ``commands`` (servo degrees); commands outside the region count for none."""
    (s0, s1), (e0, e1) = region
    hit = set()
    for s, e in commands:
        if _inside((s, e), region):
            hit.add((min(int((s - s0) / (s1 - s0) * cells), cells - 1),
                     min(int((e - e0) / (e1 - e0) * cells), cells - 1)))
    return len(hit)


def load_strokes(run_dirs) -> list[RecordedStroke]:
    """Every usable stroke (finite command and measurement) of the runs and recordings,
    in order."""
    out: list[RecordedStroke] = []
    for d in run_dirs:
        d = Path(d)
        info = _folder_config(d)
        if info.get("kind") == RECORD_KIND:
            out += _recorded_strokes(d)
            continue
        try:
            task = info["config"]["task"]
        except (KeyError, TypeError):
            raise BadInput(f"{str(d / CONFIG)!r} is unreadable or not an onearm run "
                           "config") from None
        if task not in ("crawl", "turn"):
            raise BadInput(f"{str(d)!r} is a {task!r} run: sysid needs runs of physical tasks "
                           "(--task crawl or turn), whose strokes moved the robot")
        out += _strokes_of(d)
    return out


def _folder_config(d: Path) -> dict[str, Any]:
    cfg = d / CONFIG
    if not cfg.is_file():
        raise BadInput(f"{str(d)!r} is not an onearm run directory (no config.json): "
                       "give the folders `onearm train` or `onearm sysid --record` wrote")
    try:
        info = json.loads(cfg.read_text())
    except (OSError, ValueError):
        raise BadInput(f"{str(cfg)!r} is unreadable or not an onearm run config") from None
    if not isinstance(info, dict):
        raise BadInput(f"{str(cfg)!r} is not an onearm run config")
    return info


def recorded_geometry(run_dirs) -> dict[str, float]:
    """The build (``[geometry]``, :data:`~onearm.robots.sim.params.GEOMETRY`; metres and
    degrees) the strokes of ``run_dirs`` were made on, as their config.json records it
    (:data:`~onearm.robots.sim.params.RECORD_KEY`: runs and recordings on a simulated
    robot); empty if none records one (a real robot's). BadInput if two folders record
    different builds: one fit is one robot."""
    found: tuple[Path, dict[str, float]] | None = None
    for d in run_dirs:
        d = Path(d)
        rec = _folder_config(d).get(RECORD_KEY)
        if rec is None:
            continue
        where = f"{str(d / CONFIG)!r}'s {RECORD_KEY}"
        if not isinstance(rec, dict) or not isinstance(rec.get("geometry"), dict):
            raise BadInput(f"{where} is not a record of a robot: the records were edited; "
                           "restore them, or record the strokes again")
        geometry = {k: check_value(k, v, where) for k, v in rec["geometry"].items()}
        if found is not None and geometry != found[1]:
            k = next(k for k in GEOMETRY if geometry.get(k) != found[1].get(k))
            raise BadInput(f"{str(found[0])!r} and {str(d)!r} were made on different builds "
                           f"({k} {_shown(found[1].get(k))} and {_shown(geometry.get(k))}, "
                           f"their {RECORD_KEY}): fit the strokes of one build at a time")
        found = (d, geometry)
    return {} if found is None else found[1]


def _shown(v) -> str:
    return "unset" if v is None else f"{v:g}"


def record_region(run_dirs) -> tuple[tuple[float, float], tuple[float, float]]:
    """The working region the recordings among ``run_dirs`` were made over (the first
    one's), else :data:`WORKING_REGION`."""
    for d in run_dirs:
        info = _folder_config(Path(d))
        if info.get("kind") == RECORD_KIND:
            (a, b), (c, e) = info["region_deg"]
            return (float(a), float(b)), (float(c), float(e))
    return WORKING_REGION


def _recorded_strokes(d: Path) -> list[RecordedStroke]:
    out = []
    path = d / STROKES
    rows = parse_csv(path.read_text(encoding="utf-8")) if path.is_file() else []
    for r in rows:  # a torn last row of an interrupted recording is dropped
        try:
            vals = [float(r[k]) if r[k] != "" else math.nan
                    for k in ("command1_deg", "command2_deg", "dx_cm", "dheading_deg")]
        except (KeyError, ValueError):
            continue
        if all(math.isfinite(v) for v in vals):
            out.append(RecordedStroke((vals[0], vals[1]), vals[2], vals[3],
                                      f"{d.name}:{r['stroke']}:record"))
    return out


def _strokes_of(d: Path) -> list[RecordedStroke]:
    strokes: list[RecordedStroke] = []
    nets = d / NETS
    has_measured = False
    if nets.is_file():
        for line in nets.read_text().splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue  # a torn last line of an interrupted run
            for m in rec.get("measured", []):
                has_measured = True
                c, v = m["command_deg"], m["measured"]
                if None in c or v[0] is None or v[2] is None:
                    continue
                strokes.append(RecordedStroke((float(c[0]), float(c[1])), float(v[0]),
                                              float(v[2]),
                                              f"{d.name}:{rec['generation']}:{m['kind']}"))
    if has_measured:
        return strokes
    if (d / CSV).is_file():
        for r in read_rows(d):  # a torn last row of an interrupted run is dropped
            try:
                c = (float(r["command1_deg"]), float(r["command2_deg"]))
                dx, dh = float(r["dx_cm"]), float(r["dheading_deg"])
            except (KeyError, ValueError):
                continue
            if all(math.isfinite(v) for v in (*c, dx, dh)):
                strokes.append(RecordedStroke(c, dx, dh, f"{d.name}:{r['generation']}:main"))
    return strokes


def predict(params: SimParams, commands, timestep_s: float | None = None) -> np.ndarray:
    """True (dx cm, dheading deg) of each command, each stroke from the settled home pose
    of the simulated robot ``params`` (deterministic: no sensor noise enters)."""
    from onearm.robots.sim.robot import SimRobot

    robot = SimRobot(seed=0, trace=False, params=params, timestep_s=timestep_s)
    start = robot.get_state()
    out = []
    for c in commands:
        robot.set_state(start)
        o = robot.perform(c)
        out.append((o.true_dx_cm, o.true_dheading_deg))
    return np.asarray(out, dtype=float)


def _rms(pred: np.ndarray, strokes: list[RecordedStroke]) -> dict[str, float]:
    e = pred - _measured(strokes)
    return {"dx_cm": float(np.sqrt(np.mean(e[:, 0] ** 2))),
            "dheading_deg": float(np.sqrt(np.mean(e[:, 1] ** 2)))}


def _measured(strokes: list[RecordedStroke]) -> np.ndarray:
    return np.array([(s.dx_cm, s.dheading_deg) for s in strokes], dtype=float).reshape(-1, 2)


def _worst(pred: np.ndarray, strokes: list[RecordedStroke]):
    e = np.abs(pred - _measured(strokes))
    out = {}
    for k, name in enumerate(("dx_cm", "dheading_deg")):
        j = int(np.argmax(e[:, k]))
        out[name] = (float(e[j, k]), strokes[j].command_deg)
    return out


def held_out(params: SimParams, nominal: SimParams, strokes: list[RecordedStroke],
             region=WORKING_REGION) -> HeldOut:
    """The prediction error of ``params`` and of ``nominal`` on ``strokes``."""
    cmds = [s.command_deg for s in strokes]
    p, n = predict(params, cmds), predict(nominal, cmds)
    sources: dict[str, int] = {}
    for s in strokes:
        name = s.source.rsplit(":", 2)[0]
        sources[name] = sources.get(name, 0) + 1
    return HeldOut(strokes, _rms(p, strokes), _worst(p, strokes), _rms(n, strokes),
                   _worst(n, strokes), sources, region, coverage(cmds, region), CELLS ** 2)


def fit(strokes: list[RecordedStroke], names=DEFAULT_FIT, base: dict[str, Any] | None = None,
        max_evals: int = 120, seed: int = 0, popsize: int = 8, progress=None,
        held: list[RecordedStroke] | None = None, region=WORKING_REGION) -> FitResult:
    """Fit ``names`` to ``strokes``, other parameters nominal or as in ``base``; the
    result's held-out error is on ``held`` (then every stroke of ``strokes`` is fitted)
    or, without it, on the quarter of ``strokes`` :func:`split` holds out. ``max_evals``
    bounds the simulated-robot evaluations (each makes every fitting stroke once);
    ``region`` is the working region the held-out strokes' coverage is counted in."""
    cma = require("cma", "sim")
    names = tuple(names)
    for n in names:
        if n not in SEARCH:
            raise BadInput(f"sysid cannot fit {n!r}: fittable parameters are "
                           f"{', '.join(SEARCH)}")
    need = len(names) + 2  # fitted strokes: two measurements each
    while not held and need - max(1, need // 4) < len(names) + 2:
        need += 1  # and a quarter held out
    if len(strokes) < need:
        raise BadInput(f"{len(strokes)} usable strokes are too few to fit {len(names)} "
                       f"parameters: give runs with at least {need} measured strokes (a "
                       f"crawl run makes about 20; onearm sysid --record DIR makes "
                       f"{RECORD_STROKES})")
    if held is not None and not held:
        raise BadInput("the held-out runs have no usable strokes: give runs or recordings "
                       "that made measured strokes")
    used, held = (list(strokes), list(held)) if held else split(strokes, region)
    cmds = [s.command_deg for s in used]
    meas = _measured(used)
    base = dict(base or {})
    lo = np.array([SEARCH[n][0] for n in names])
    hi = np.array([SEARCH[n][1] for n in names])

    def params_of(u) -> SimParams:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        vals = {n: float(v) for n, v in zip(names, lo + u * (hi - lo))}
        return make_params(0, {**base, **vals}, source="sysid")

    def loss(u) -> float:
        e = predict(params_of(u), cmds) - meas
        return float(np.mean(e[:, 0] ** 2 + (HEADING_WEIGHT * e[:, 1]) ** 2))

    x0 = [(PARAMS[n].nominal - a) / (b - a) for n, a, b in zip(names, lo, hi)]
    x0 = list(np.clip(x0, 0.05, 0.95))
    es = cma.CMAEvolutionStrategy(x0, 0.25, {"bounds": [0, 1], "popsize": popsize,
                                             "seed": seed + 1, "verbose": -9,
                                             "maxfevals": max_evals})
    history: list[float] = []
    evals = 0
    while not es.stop():
        xs = es.ask()
        fs = [loss(x) for x in xs]
        evals += len(xs)
        es.tell(xs, fs)
        history.append(float(es.result.fbest))
        if progress is not None:
            progress(evals, float(es.result.fbest))
    best = params_of(es.result.xbest)
    values = {n: float(best[n]) for n in names}
    nominal = make_params(0, base, source="sysid")
    return FitResult(names, values, best, _rms(predict(best, cmds), used),
                     held_out(best, nominal, held, region), len(used), evals, history)


def config_text(result: FitResult, run_dirs) -> str:
    """The robot config ``--robot sim --robot-config`` accepts: the fitted values
    (``[params]``) and the build they were fitted on (``[geometry]``)."""
    h = result.held
    lines = ["# written by onearm sysid from " + ", ".join(str(d) for d in run_dirs),
             f"# {result.n_fit} strokes fitted, {result.n_held_out} held out "
             f"({h.cells_covered} of the working region's {h.cells} cells): held-out RMS dx "
             f"{h.rms['dx_cm']:.3f} cm, worst {h.worst['dx_cm'][0]:.3f} cm (nominal robot "
             f"{h.nominal_rms['dx_cm']:.3f} / {h.nominal_worst['dx_cm'][0]:.3f} cm), heading "
             f"RMS {h.rms['dheading_deg']:.3f} deg, worst {h.worst['dheading_deg'][0]:.3f} deg",
             "[params]"]
    lines += [f"{n} = {v!r}" for n, v in result.values.items()]
    lines += ["", "# the build the strokes were made on, which the fit simulated", "[geometry]"]
    lines += [f"{k} = {float(result.params[k])!r}" for k in GEOMETRY]
    return "\n".join(lines) + "\n"


# --- recording: strokes spread over the working region ---------------------------------

def check_region(region, limits_deg) -> tuple[tuple[float, float], tuple[float, float]]:
    """``region`` (shoulder low, high, elbow low, high; servo degrees) as a box, checked
    against the robot's servo limits ``limits_deg`` ((2, 2), degrees)."""
    vals = [float(v) for v in region]
    box = ((vals[0], vals[1]), (vals[2], vals[3]))
    for (a, b), (lo, hi), name in zip(box, np.asarray(limits_deg, dtype=float),
                                       ("shoulder", "elbow")):
        if not (math.isfinite(a) and math.isfinite(b) and lo <= a < b <= hi):
            raise BadInput(f"--region: the {name} range {a:g}-{b:g} deg is not inside this "
                           f"robot's servo limits {lo:g}-{hi:g} deg with low < high: give "
                           "four angles SHOULDER_LOW SHOULDER_HIGH ELBOW_LOW ELBOW_HIGH")
    return box


def start_recording(folder: str | Path, settings: dict[str, Any], strokes: int,
                    region=WORKING_REGION) -> Path:
    """Make the recording folder ``folder`` (new, or an empty folder): config.json with
    the robot's ``settings`` (JSON-able: robot, emulate, robot_config, variant, seed), the
    working region, the :func:`design` of ``strokes`` commands and, on a simulated robot
    (sim, the emulated Pi), the robot (:func:`~onearm.robots.sim.params.robot_meta`)."""
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise BadInput(f"--record {str(folder)!r} exists and is not an unfinished recording: "
                       "give a new folder")
    folder.mkdir(parents=True, exist_ok=True)
    info = {"kind": RECORD_KIND, "config": dict(settings), "strokes": int(strokes),
            "region_deg": [list(region[0]), list(region[1])],
            "design": "Halton (bases 2, 3) over the region, from its second point",
            "commands_deg": [list(c) for c in design(strokes, region)],
            **robot_meta(settings.get("robot", "sim"), settings.get("robot_config"),
                         settings.get("variant", 0), bool(settings.get("emulate")))}
    atomic_write(folder / CONFIG, json.dumps(info, indent=1) + "\n")
    return folder


def unfinished(folder: str | Path) -> dict[str, Any] | None:
    """The config of the recording in ``folder`` if it has strokes left to make, else
    None (no recording there, or a complete one)."""
    folder = Path(folder)
    if not (folder / CONFIG).is_file():
        return None
    info = _folder_config(folder)
    if info.get("kind") != RECORD_KIND:
        return None
    return info if len(_rows(folder)) < len(info["commands_deg"]) else None


def _rows(folder: Path) -> list[dict[str, str]]:
    path = folder / STROKES
    return parse_csv(path.read_text(encoding="utf-8")) if path.is_file() else []


def record(robot, folder: str | Path, progress=None) -> int:
    """Make the recording's strokes not yet in ``folder``/strokes.csv on ``robot`` (a
    :class:`~onearm.robots.base.Robot`, at home between strokes), each row on the disk
    (fsynced) before the next stroke; returns the strokes recorded in all. A fault raises
    from the robot (which has made its safe stop); the rows made stay, and recording
    the folder again goes on from the next stroke. ``progress(done, total)``."""
    folder = Path(folder)
    info = _folder_config(folder)
    commands = [tuple(c) for c in info["commands_deg"]]
    lock = take_lock(folder / LOCK)
    if lock is None:
        raise BadInput(f"{str(folder)!r} is being recorded by another process: wait for it "
                       "or give another folder")
    try:
        done = len(_rows(folder))
        path = folder / STROKES
        text = path.read_text(encoding="utf-8") if path.is_file() else ""
        if done == 0 or not text.endswith("\n"):  # new, or a torn row of a killed stroke
            atomic_write(path, "".join(text.splitlines(True)[:done + 1]) if done
                         else ",".join(STROKE_COLUMNS) + "\n")
        (folder / STOP).unlink(missing_ok=True)
        with open(path, "a", encoding="utf-8", newline="") as f:
            for k in range(done, len(commands)):
                t0 = time.monotonic()
                o = robot.perform(np.asarray(commands[k], dtype=float))
                append_csv_row(f, [fmt(v) for v in (
                    k + 1, float(commands[k][0]), float(commands[k][1]),
                    float(o.angles_deg[0]), float(o.angles_deg[1]), float(o.dx_cm),
                    float(o.dy_cm), float(o.dheading_deg), float(o.true_dx_cm),
                    float(o.true_dy_cm), float(o.true_dheading_deg),
                    float(o.duration_s or time.monotonic() - t0))])
                if progress is not None:
                    progress(k + 1, len(commands))
        return len(commands)
    finally:
        lock.close()


def note_stop(folder: str | Path, reason: str, message: str) -> int:
    """Write stop.json into a recording (``reason``: ``stopped`` or ``hardware_fault``);
    returns the strokes recorded."""
    folder = Path(folder)
    done = len(_rows(folder))
    atomic_write(folder / STOP, json.dumps({"reason": reason, "message": message,
                                            "strokes": done}, indent=2) + "\n")
    return done
