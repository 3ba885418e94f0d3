"""Analysis of the simulator that only the benchmarks need: the exhaustive stroke grid
(the best stroke a robot can make, by its ground truth) and the estimator's errors against
that truth. Run from bench/ scripts (``from sim_analysis import grid_search``)."""

from __future__ import annotations

import numpy as np

from onearm.robots.sim.robot import SimRobot


def grid_search(step_deg: float = 5.0, max_abs_dheading_deg: float = 5.0, repeats: int = 1,
                seed: int = 0) -> list[dict[str, float]]:
    """True forward displacement of every stroke on a grid over both servo ranges.

    Each stroke starts from the settled home pose at the origin (a fresh state), so the
    table does not depend on the order of the grid. Returns one dict per grid point,
    sorted best first among strokes with |true dheading| <= ``max_abs_dheading_deg``
    (others follow): shoulder_deg, elbow_deg, dx_cm, dy_cm, dheading_deg (true values,
    mean over ``repeats`` consecutive strokes).
    """
    robot = SimRobot(seed=seed, trace=False)
    start = robot.get_state()
    lo, hi = robot.limits_deg[:, 0], robot.limits_deg[:, 1]
    rows = []
    for s in np.arange(lo[0], hi[0] + 1e-9, step_deg):
        for e in np.arange(lo[1], hi[1] + 1e-9, step_deg):
            robot.set_state(start)
            outs = [robot.perform([s, e]) for _ in range(repeats)]
            rows.append({"shoulder_deg": float(s), "elbow_deg": float(e),
                         "dx_cm": float(np.mean([o.true_dx_cm for o in outs])),
                         "dy_cm": float(np.mean([o.true_dy_cm for o in outs])),
                         "dheading_deg": float(np.mean([o.true_dheading_deg for o in outs]))})
    ok = [r for r in rows if abs(r["dheading_deg"]) <= max_abs_dheading_deg]
    bad = [r for r in rows if abs(r["dheading_deg"]) > max_abs_dheading_deg]
    return sorted(ok, key=lambda r: -r["dx_cm"]) + sorted(bad, key=lambda r: -r["dx_cm"])


def estimator_errors(n_strokes: int = 200, seed: int = 0, estimator: str = "strapdown"
                     ) -> dict[str, np.ndarray]:
    """Estimate minus truth over ``n_strokes`` random strokes (uniform over the servo box),
    one robot that is never reset, noise seeded by ``seed``. Returns arrays (cm, cm, deg)
    under keys dx_cm, dy_cm, dheading_deg, and the true values under true_*."""
    robot = SimRobot(seed=seed, trace=False, estimator=estimator)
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
