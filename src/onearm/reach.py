"""``onearm reach``: reach a point with the strokes the robot has learned.

A trained crawl run gives the stroke that moves the robot forward; a trained turn run
gives the stroke that turns it. To reach a goal (x forward, y left, in cm, in the robot's
frame at the start) the robot repeats them, closed loop on its own measurements: after
every stroke it adds the IMU's estimate of the stroke's motion to its pose (dead
reckoning) and chooses again the stroke that, a few strokes ahead, brings it closest to the
goal, predicted from the motion each learned stroke was measured to make. It stops when
the goal is within the tolerance, and says why not when it cannot get there: a goal off
its heading with no turn stroke, or no stroke bringing it closer (a goal inside the turning
circle of a robot that turns one way only, or nearer than one stroke can resolve).

A crawl run trained with ``--distance LO:HI`` (the motion input mode) gives a family of
strokes instead of one: with the goal ahead, the robot covers the distance left in the
fewest equal strokes of the family, asking the network for each one's length, so its
last stroke ends on the goal rather than within a stroke of it.

Records in the output directory: ``config.json``, ``strokes.csv`` (one row per stroke,
each on the disk before the next stroke; ``requested_cm`` is the length asked of a
family), ``result.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from onearm.config import RunConfig, load_json_config
from onearm.errors import BadInput
from onearm.factory import check_made_on as made_on, make_angle_map
from onearm.learner.network import load_network
from onearm.records import CONFIG, append_csv_row, atomic_write, fmt
from onearm.reports.records import load_meta, load_run
from onearm.robots.pose import compose, rotate

COLUMNS = ["stroke", "kind", "servo1_deg", "servo2_deg", "dx_cm", "dy_cm", "dheading_deg",
           "x_cm", "y_cm", "heading_deg", "distance_cm", "true_x_cm", "true_y_cm",
           "true_heading_deg", "true_distance_cm", "requested_cm"]
#: Bearing error (degrees) beyond which a goal without a turn stroke is out of reach.
MIN_BEARING_DEG = 10.0


@dataclass
class LearnedStroke:
    """A stroke a trained network outputs: its angles and the motion measured for it.

    Of a crawl run in the motion input mode (``--distance LO:HIGH``) it is the longest
    stroke of a family: ``motion_range`` holds the distances the network can be asked
    for, and :meth:`asking` gives the stroke of any of them."""

    angles_deg: list[float]
    dx_cm: float
    dy_cm: float
    dheading_deg: float
    converged: bool = True
    """Whether the run met its tolerance (else this is its last, unconverged stroke)."""
    motion_range: list[float] | None = None
    angles_of: Callable[[float], list[float]] | None = field(default=None, repr=False,
                                                               compare=False)

    def asking(self, dx_cm: float) -> "LearnedStroke":
        """The family's stroke for a forward displacement of ``dx_cm``, predicted to move
        that far (heading and sideways motion as measured for the learned stroke)."""
        return dataclasses.replace(self, angles_deg=self.angles_of(dx_cm), dx_cm=float(dx_cm))

    def to_dict(self) -> dict[str, Any]:
        return {"angles_deg": self.angles_deg, "dx_cm": self.dx_cm, "dy_cm": self.dy_cm,
                "dheading_deg": self.dheading_deg, "converged": self.converged,
                "motion_range": self.motion_range}


def crawl_length(distance_cm: float, motion_range: list[float]) -> float:
    """The length of the next of the fewest equal strokes covering ``distance_cm``, each
    in ``motion_range``; clipped to the range when no such strokes exist."""
    lo, hi = motion_range
    n = max(1, math.ceil(distance_cm / hi - 1e-9))
    return float(min(hi, max(lo, distance_cm / n)))


def check_made_on(run_dir: str | Path, task: str, config: RunConfig, flag: str) -> str | None:
    """BadInput unless the ``task`` run in ``run_dir`` (given as ``flag``) was made on the
    robot ``config`` makes, the one reach drives (:func:`onearm.factory.check_made_on`);
    the warning for a run that does not record its simulated robot, else None. A run of
    another task passes: :func:`learned_stroke` refuses it."""
    run_dir = Path(run_dir)
    meta, run = load_meta(run_dir), load_json_config(run_dir / CONFIG)
    if run.task != task:
        return None
    return made_on(meta, run, config, f"{flag} {run_dir}", "reach",
                   f"train a {task} run on this robot")


def learned_stroke(run_dir: str | Path, task: str, robot) -> LearnedStroke:
    """The stroke of an ended ``task`` run on ``robot`` (``converged`` says whether it met
    its tolerance): the last network's output
    at the run's input, denormalized as the run did, and what was measured for it."""

    run_dir = Path(run_dir)
    _, rows, result = load_run(run_dir)
    cfg = load_json_config(run_dir / CONFIG)
    if cfg.task != task:
        raise BadInput(f"{str(run_dir)!r} is a {cfg.task!r} run: give a run of onearm train "
                       f"--task {task}")
    if result is None:
        raise BadInput(f"{str(run_dir)!r} has not ended, so it has no {task} stroke yet: "
                       f"finish it with onearm train --resume {run_dir}")
    if not (run_dir / "network.json").exists():  # ended before runs kept their last network
        n = result.get("generations", 0)
        raise BadInput(f"{str(run_dir)!r} has no network.json: write it with onearm train "
                       f"--resume {run_dir} --max-generations {max(2 * n, n + 1)}")
    last = rows[-1]
    net = load_network(run_dir / "network.json")
    amap = make_angle_map(cfg, robot)
    if cfg.input_mode == "motion" and task == "crawl":
        lo, hi = cfg.motion_range

        def angles_of(dx_cm: float) -> list[float]:
            return [float(a) for a in amap.denormalize(net.forward((dx_cm - lo) / (hi - lo)))]

        return LearnedStroke(angles_of(hi), hi, float(last["dy_cm"]),
                             float(last["dheading_deg"]), result.get("status") == "converged",
                             [lo, hi], angles_of)
    angles = amap.denormalize(net.forward(float(last["input"])))
    return LearnedStroke([float(a) for a in angles], float(last["dx_cm"]),
                         float(last["dy_cm"]), float(last["dheading_deg"]),
                         result.get("status") == "converged")


@dataclass
class Pose:
    """Position (cm) and heading (degrees, CCW +) in the frame of the start."""

    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0

    def moved(self, dx: float, dy: float, dheading: float) -> "Pose":
        """After a stroke of body-frame motion (dx forward, dy left, cm; dheading deg)."""
        x, y, _ = compose((self.x, self.y, math.radians(self.heading)), (dx, dy, 0.0))
        return Pose(float(x), float(y), math.remainder(self.heading + dheading, 360.0))

    def distance(self, goal) -> float:
        return math.hypot(goal[0] - self.x, goal[1] - self.y)

    def bearing(self, goal) -> float:
        """Direction of the goal relative to the heading, degrees in (-180, 180]."""
        b = math.degrees(math.atan2(goal[1] - self.y, goal[0] - self.x)) - self.heading
        return math.remainder(b, 360.0)


def _chain(stroke: LearnedStroke, n: int):
    """Poses (x, y, heading_rad) after 0..n repetitions of ``stroke`` from the origin."""

    out = np.zeros((n + 1, 3))
    step = (stroke.dx_cm, stroke.dy_cm, math.radians(stroke.dheading_deg))
    for i in range(1, n + 1):
        out[i] = compose(out[i - 1], step)
    return out


def _chains(crawl: LearnedStroke, turn: LearnedStroke | None,
            max_strokes: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses after 0..max_strokes crawl strokes, and after 0..k turn strokes: k enough
    for a full circle and at most max_strokes (0 without a turn stroke that turns)."""
    k_max = 0
    if turn is not None and abs(turn.dheading_deg) > 1e-3:
        k_max = min(max_strokes, int(math.ceil(360.0 / abs(turn.dheading_deg))) + 1)
    turns = _chain(turn, k_max) if turn is not None else np.zeros((1, 3))
    return _chain(crawl, max_strokes), turns


def plan(pose: Pose, goal, tolerance_cm: float, crawl: LearnedStroke,
         turn: LearnedStroke | None, max_strokes: int) -> tuple[list[str], float]:
    """The shortest plan of the form crawl^m turn^k crawl^n (m + k + n <= max_strokes)
    whose predicted end is within the tolerance, else the plan ending closest to the goal;
    with its predicted final distance. Predictions use the motion each learned stroke was
    measured to make."""

    goal = np.asarray(goal, dtype=float)
    n_max = max_strokes
    crawls, turns = _chains(crawl, turn, max_strokes)
    k_max = len(turns) - 1
    start = np.array([pose.x, pose.y, math.radians(pose.heading)])
    # For each m, every k and n at once. Once a plan ends within the tolerance, only shorter
    # ones are looked for; until then, the nearest plan of each (m, k) is kept.
    found: tuple[int, list[str], float] | None = None  # (strokes, plan, distance)
    closest = []  # (m, k, n, distance) of the nearest plan of each m, k, in their order
    for m in range(0, min(n_max, 20) + 1 if k_max else 1):
        size = n_max + 1 if found is None else found[0] - m  # k and n below it
        if size <= 0:
            break
        tk, cn = turns[:size], crawls[:size]
        b = compose(compose(start, crawls[m]), tk)  # after crawl^m turn^k, for each k
        ends = b[:, None, :2] + rotate(b[:, 2], cn[:, :2])  # then crawl^n: (k, n, xy)
        d = np.hypot(ends[..., 0] - goal[0], ends[..., 1] - goal[1])
        ks = np.arange(len(tk))
        total = m + ks[:, None] + np.arange(len(cn))
        fits = total <= max_strokes
        ok = (d <= 0.8 * tolerance_cm) & fits & (total > 0)
        n = np.argmax(ok, axis=1)  # the fewest crawls that end within the tolerance
        hit = ok[ks, n]
        k = int(np.argmin(np.where(hit, ks + n, n_max + len(ks))))  # the first shortest
        if hit[k] and (found is None or m + k + n[k] < found[0]):
            found = (m + k + int(n[k]), ["crawl"] * m + ["turn"] * k + ["crawl"] * int(n[k]),
                     float(d[k, n[k]]))
        if found is None:
            i = np.argmin(np.where(fits, d, np.inf), axis=1)
            closest += zip([m] * len(ks), ks.tolist(), i.tolist(), d[ks, i].tolist())
    if found is not None:
        return found[1], found[2]
    best: tuple[list[str], float] = ([], pose.distance(goal))
    for m, k, i, dist in closest:  # the nearest, each nearer by over 0.05 cm than the last
        if dist < best[1] - 0.05:
            best = (["crawl"] * m + ["turn"] * k + ["crawl"] * i, dist)
    return best


def choose(pose: Pose, goal, tolerance_cm: float, crawl: LearnedStroke,
           turn: LearnedStroke | None, strokes_left: int) -> tuple[str, str]:
    """("done" | "crawl" | "turn" | "stop", why) for the next stroke: the first of
    :func:`plan`'s strokes, re-planned from the measured pose before every stroke."""
    dist = pose.distance(goal)
    if dist <= tolerance_cm:
        return "done", f"within {tolerance_cm:g} cm of the goal"
    if crawl.motion_range is not None and abs(pose.bearing(goal)) <= MIN_BEARING_DEG:
        # a family of strokes: as many equal strokes as the goal needs, the last one
        # ending on it
        if abs(dist - crawl_length(dist, crawl.motion_range)) < dist - 0.05:
            return "crawl", ""
    seq, d = plan(pose, goal, tolerance_cm, crawl, turn, strokes_left)
    if seq and d <= tolerance_cm:
        return seq[0], ""
    reach_cm = strokes_left * max(abs(crawl.dx_cm), abs(turn.dx_cm) if turn else 0.0)
    if seq and d < dist - 0.5 and dist <= reach_cm:
        # no plan ends within the tolerance (the strokes' lattice is coarse): get closer
        # by the best one and plan again from there
        return seq[0], ""
    if turn is None and abs(pose.bearing(goal)) > MIN_BEARING_DEG:
        return "stop", (f"the goal is {pose.bearing(goal):+.0f} deg off the heading: reaching it "
                        "needs a turn stroke: give --turn DIR, a run of onearm train --task turn")
    why = f"no sequence of the learned strokes brings the robot within {tolerance_cm:g} cm"
    if turn is not None and abs(turn.dheading_deg) > 0.1:
        radius = abs(turn.dx_cm / math.radians(turn.dheading_deg))
        side = "right" if turn.dheading_deg < 0 else "left"
        why += (f" (it turns {side} only, on a circle of radius {radius:.0f} cm, and a crawl "
                f"stroke moves {crawl.dx_cm:.1f} cm)")
    return "stop", why + ": give a larger --tolerance or --max-strokes"


def check_heading(goal, tolerance_cm: float, crawl: LearnedStroke, turn: LearnedStroke | None,
                  max_strokes: int) -> None:
    """BadInput if the goal lies off the robot's heading (beyond MIN_BEARING_DEG) and,
    with no turn stroke, the crawl strokes alone end no nearer than the tolerance."""
    start = Pose()
    bearing = start.bearing(goal)
    if turn is not None or abs(bearing) <= MIN_BEARING_DEG or start.distance(goal) <= tolerance_cm:
        return
    _, d = plan(start, goal, tolerance_cm, crawl, None, max_strokes)
    if d > tolerance_cm:
        raise BadInput(f"the goal ({goal[0]:g}, {goal[1]:g}) cm is {bearing:+.0f} deg off the "
                       f"heading, and crawl strokes alone end {d:.1f} cm from it at best "
                       f"(tolerance {tolerance_cm:g} cm): give --turn DIR, a run of onearm "
                       "train --task turn, or a goal ahead")


def reach(robot, goal, tolerance_cm: float, crawl: LearnedStroke, turn: LearnedStroke | None,
          out: Path, max_strokes: int, settings: dict[str, Any]) -> dict[str, Any]:
    """Stroke until the goal is reached or cannot be; every stroke recorded in ``out``.
    A goal off the heading that no number of crawl strokes reaches, with no turn stroke,
    is refused before any stroke is made."""

    check_heading(goal, tolerance_cm, crawl, turn, max_strokes)
    if out.exists() and any(out.iterdir()):
        raise BadInput(f"output directory {str(out)!r} is not empty: give a new --out")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "config.json", json.dumps(
        {"goal_cm": list(goal), "tolerance_cm": tolerance_cm, "crawl": crawl.to_dict(),
         "turn": None if turn is None else turn.to_dict(), "max_strokes": max_strokes,
         **settings}, indent=2) + "\n")
    pose, truth = Pose(), Pose()
    n = 0
    with open(out / "strokes.csv", "w", newline="") as f:
        append_csv_row(f, COLUMNS)
        while True:
            kind, why = choose(pose, goal, tolerance_cm, crawl, turn, max_strokes - n)
            if kind in ("done", "stop"):
                status = "reached" if kind == "done" else "unreachable"
                break
            n += 1
            stroke = crawl if kind == "crawl" else turn
            requested = math.nan
            if kind == "crawl" and crawl.motion_range is not None:
                if abs(pose.bearing(goal)) <= MIN_BEARING_DEG:
                    requested = crawl_length(pose.distance(goal), crawl.motion_range)
                else:
                    requested = crawl.motion_range[1]
                stroke = crawl.asking(requested)
            o = robot.perform(stroke.angles_deg)
            if math.isfinite(o.dx_cm):
                pose = pose.moved(o.dx_cm, o.dy_cm, o.dheading_deg)
            truth = truth.moved(o.true_dx_cm, o.true_dy_cm, o.true_dheading_deg)
            append_csv_row(f, [fmt(v) for v in (
                n, kind, float(o.angles_deg[0]), float(o.angles_deg[1]), float(o.dx_cm),
                float(o.dy_cm), float(o.dheading_deg), pose.x, pose.y, pose.heading,
                pose.distance(goal), truth.x, truth.y, truth.heading, truth.distance(goal),
                requested)])
    result = {"status": status, "why": why, "strokes": n,
              "estimated_distance_cm": pose.distance(goal),
              "true_distance_cm": truth.distance(goal) if math.isfinite(truth.x) else None}
    atomic_write(out / "result.json", json.dumps(result, indent=2) + "\n")
    return result


