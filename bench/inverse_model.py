"""One network for the whole family of strokes against one run per distance.

    .venv/bin/python bench/inverse_model.py --seeds 4 --workers 2

``--input-mode motion --distance LO:HI`` trains one network whose input is the requested
forward displacement per stroke (the robot's inverse model), online, a new request every
generation. The alternative without it is one fixed-input run per distance. Both learn on
the MuJoCo robot from the IMU's estimates, with the crawl defaults; each run gets at
most ``--generations`` generations (trials: exploration and probes included, counted).

Evaluation, in truth: for each of ``--distances`` requested distances evenly spread over
the range, the trained network's stroke for it (the motion network at that input; the
separate run of that distance at its own input) is made ``--repeats`` times on a fresh
simulated robot, and the error is |requested - true dx|. Printed: per distance, the
median over seeds of the mean absolute true error, and the trials each approach used.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from onearm.studies.batched import initial  # noqa: E402

EVAL_STREAM = 7  # noise stream of the evaluation robot, apart from the run's own


def _train(kind: str, seed: int, lo: float, hi: float, d: float | None, gens: int,
           trust: bool):
    from onearm.config import RunConfig
    from onearm.learner.loop import train

    s = dict(robot="sim", task="crawl", seed=seed, max_generations=gens, trust_region=trust)
    if kind == "motion":
        s.update(input_mode="motion", motion_range=[lo, hi])
    else:
        s.update(required_dx_cm=d)
    cfg = RunConfig.from_dict(s)
    with tempfile.TemporaryDirectory() as tmp:
        r = train(cfg, Path(tmp) / "run")
    return r


def _evaluate(net, inputs, seed: int, repeats: int) -> list[float]:
    """Mean |requested - true dx| per input, on a fresh robot."""
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map
    from onearm.robots.sim.robot import SimRobot

    robot = SimRobot(rng=np.random.default_rng([seed, EVAL_STREAM]), trace=False)
    amap = make_angle_map(RunConfig(robot="sim", task="crawl"), robot)
    out = []
    try:
        for x, d in inputs:
            errs = [abs(d - robot.perform(amap.denormalize(net.forward(x))).true_dx_cm)
                    for _ in range(repeats)]
            out.append(float(np.mean(errs)))
    finally:
        robot.close()
    return out


def job(a) -> dict:
    kind, seed, lo, hi, dists, gens, repeats, trust = a
    if kind == "motion":
        from onearm.learner.loop import Unreachable

        try:
            r = _train("motion", seed, lo, hi, None, gens, trust)
        except Unreachable:  # its exploration strokes did not reach the range
            return {"kind": kind, "seed": seed, "refused": True}
        inputs = [((d - lo) / (hi - lo), d) for d in dists]
        return {"kind": kind, "seed": seed, "trials": r.trials, "status": [r.status],
                "err": _evaluate(r.network, inputs, seed, repeats)}
    errs, trials, status = [], 0, []
    for d in dists:
        r = _train("fixed", seed, lo, hi, d, gens, trust)
        trials += r.trials
        status.append(r.status)
        x = initial(r.network.sizes[1], seed)[1]  # the run's one input value
        errs += _evaluate(r.network, [(x, d)], seed, repeats)
    return {"kind": kind, "seed": seed, "trials": trials, "status": status, "err": errs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--range", default="1:2.5", help="requested cm per stroke, LO:HI")
    ap.add_argument("--distances", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--generations", type=int, default=60, help="per run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-trust-region", dest="trust_region", action="store_false",
                    help="turn the trust region (a crawl default) off in both approaches")
    args = ap.parse_args(argv)
    lo, hi = (float(v) for v in args.range.split(":"))
    dists = [float(v) for v in np.linspace(lo, hi, args.distances)]
    jobs = [(k, s, lo, hi, dists, args.generations, args.repeats, args.trust_region)
            for s in range(args.seeds) for k in ("motion", "separate")]
    with ProcessPoolExecutor(args.workers) as pool:
        res = list(pool.map(job, jobs))
    print(f"Machine: {platform.machine()}, Python {platform.python_version()}; range "
          f"{lo:g}:{hi:g} cm, {args.seeds} seeds, at most {args.generations} generations per "
          f"run, {args.repeats} evaluation strokes per distance, trust region "
          f"{'on' if args.trust_region else 'off'}\n")
    print("| approach | trials used, median | " + " | ".join(f"true error at {d:g} cm"
                                                          for d in dists)
          + " | mean over distances | runs converged |")
    print("|---|---:|" + "---:|" * (len(dists) + 2))
    for kind, label in (("motion", "one motion-input network"),
                        ("separate", f"{len(dists)} fixed-input runs, one per distance")):
        rs = [r for r in res if r["kind"] == kind and not r.get("refused")]
        e = np.array([r["err"] for r in rs])
        conv = sum(s == "converged" for r in rs for s in r["status"])
        n = sum(len(r["status"]) for r in rs)
        print(f"| {label} | {np.median([r['trials'] for r in rs]):g} | "
              + " | ".join(f"{v:.2f}" for v in np.median(e, axis=0))
              + f" | {np.median(e.mean(axis=1)):.2f} | {conv}/{n} |")
    refused = [r["seed"] for r in res if r.get("refused")]
    print(f"\nmotion runs refused (exploration strokes short of the range): seeds {refused}"
          if refused else "\nno motion run refused")
    return 0


if __name__ == "__main__":
    sys.exit(main())
