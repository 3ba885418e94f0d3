"""Analysis of the simulator that only the benchmarks need: the exhaustive stroke grid
(the best stroke a robot can make, by its ground truth) and the estimator's errors against
that truth. Run from bench/ scripts (``from sim_analysis import stroke_grid``)."""

from __future__ import annotations

import numpy as np

from onearm.robots.sim.robot import SimRobot


def stroke_grid(params=None, step_deg: float = 15.0, timestep_s: float | None = None,
                repeats: int = 1, seed: int = 0) -> list[tuple[float, float, list]]:
    """Every stroke of a grid over both servo ranges (ends included, ``step_deg`` apart),
    each from the settled home pose at the origin (a fresh state, so nothing depends on
    the order of the grid), on the robot ``params`` (default nominal) at the physics step
    ``timestep_s`` (default the model's). Returns (shoulder deg, elbow deg, the
    ``repeats`` consecutive Outcomes of that stroke), shoulder-major; ``seed`` seeds the
    IMU's noise."""
    robot = SimRobot(seed=seed, trace=False, params=params, timestep_s=timestep_s)
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    cmds = [(float(s), float(e)) for s in np.arange(lo[0], hi[0] + 1e-9, step_deg)
            for e in np.arange(lo[1], hi[1] + 1e-9, step_deg)]
    return [(s, e, outs) for (s, e), outs in zip(cmds, from_home(robot, cmds, repeats))]


def from_home(robot: SimRobot, commands, repeats: int = 1) -> list[list]:
    """Each stroke of ``commands`` ((shoulder, elbow) deg) ``repeats`` times in a row, from
    the pose ``robot`` is in now (for a new SimRobot: settled at home, at the origin) every
    time: per command, the list of its Outcomes."""
    start = robot.get_state()
    rows = []
    for cmd in commands:
        robot.set_state(start)
        rows.append([robot.perform(cmd) for _ in range(repeats)])
    return rows


def grid_search(step_deg: float = 5.0, max_abs_dheading_deg: float = 5.0, repeats: int = 1,
                seed: int = 0) -> list[dict[str, float]]:
    """True forward displacement of every stroke on a grid over both servo ranges.

    Each stroke starts from the settled home pose at the origin (a fresh state), so the
    table does not depend on the order of the grid. Returns one dict per grid point,
    sorted best first among strokes with |true dheading| <= ``max_abs_dheading_deg``
    (others follow): shoulder_deg, elbow_deg, dx_cm, dy_cm, dheading_deg (true values,
    mean over ``repeats`` consecutive strokes).
    """
    rows = [{"shoulder_deg": s, "elbow_deg": e,
             "dx_cm": float(np.mean([o.true_dx_cm for o in outs])),
             "dy_cm": float(np.mean([o.true_dy_cm for o in outs])),
             "dheading_deg": float(np.mean([o.true_dheading_deg for o in outs]))}
            for s, e, outs in stroke_grid(None, step_deg, repeats=repeats, seed=seed)]
    ok = [r for r in rows if abs(r["dheading_deg"]) <= max_abs_dheading_deg]
    bad = [r for r in rows if abs(r["dheading_deg"]) > max_abs_dheading_deg]
    return sorted(ok, key=lambda r: -r["dx_cm"]) + sorted(bad, key=lambda r: -r["dx_cm"])


def estimator_errors(n_strokes: int = 200, seed: int = 0) -> dict[str, np.ndarray]:
    """Estimate minus truth over ``n_strokes`` random strokes (uniform over the servo box),
    one robot that is never reset, noise seeded by ``seed``. Returns arrays (cm, cm, deg)
    under keys dx_cm, dy_cm, dheading_deg, and the true values under true_*."""
    robot = SimRobot(seed=seed, trace=False)
    rng = np.random.default_rng(seed + 10_000)
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    out: dict[str, list[float]] = {k: [] for k in (
        "dx_cm", "dy_cm", "dheading_deg", "true_dx_cm", "true_dy_cm", "true_dheading_deg")}
    for _ in range(n_strokes):
        o = robot.perform(rng.uniform(lo, hi))
        for k in ("dx_cm", "dy_cm", "dheading_deg"):
            out[k].append(getattr(o, k) - getattr(o, "true_" + k))
            out["true_" + k].append(getattr(o, "true_" + k))
    return {k: np.asarray(v) for k, v in out.items()}


def best_stroke(params=None, coarse_deg: float = 20.0, fine_deg: float = 5.0, top: int = 2,
                max_abs_dheading_deg: float = 5.0) -> dict[str, float]:
    """The largest true dx a robot can make: a coarse grid over both servo ranges (ends
    included), then a fine grid of +-2 fine steps around the ``top`` best coarse points.
    Each stroke from the settled home pose. Returns the best row (as grid_search's) plus
    ``strokes``, the number simulated."""
    robot = SimRobot(seed=0, trace=False, params=params)
    start = robot.get_state()
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    seen: dict[tuple[float, float], dict[str, float]] = {}

    def stroke(s, e):
        s, e = float(np.clip(s, lo[0], hi[0])), float(np.clip(e, lo[1], hi[1]))
        if (s, e) not in seen:
            robot.set_state(start)
            o = robot.perform([s, e])
            seen[(s, e)] = {"shoulder_deg": s, "elbow_deg": e, "dx_cm": o.true_dx_cm,
                            "dy_cm": o.true_dy_cm, "dheading_deg": o.true_dheading_deg}
        return seen[(s, e)]

    def ok(r):
        return abs(r["dheading_deg"]) <= max_abs_dheading_deg

    coarse = [stroke(s, e) for s in np.linspace(lo[0], hi[0], int(round((hi[0] - lo[0]) / coarse_deg)) + 1)
              for e in np.linspace(lo[1], hi[1], int(round((hi[1] - lo[1]) / coarse_deg)) + 1)]
    best = sorted((r for r in coarse if ok(r)), key=lambda r: -r["dx_cm"])[:top]
    for b in best:
        for ds in np.arange(-2, 3) * fine_deg:
            for de in np.arange(-2, 3) * fine_deg:
                stroke(b["shoulder_deg"] + ds, b["elbow_deg"] + de)
    rows = [r for r in seen.values() if ok(r)]
    out = dict(max(rows, key=lambda r: r["dx_cm"]))
    out["strokes"] = len(seen)
    return out
