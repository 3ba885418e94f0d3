"""The simulator as a prior: an inverse model network (input: the requested dx; outputs:
the two servo angles) trained in simulation over robot variants, to start a learner on a
robot it has never seen.

    .venv/bin/python bench/prior.py --out bench/results/stroke_prior.json --workers 2

(48 prior robots, a 5-degree grid: about 5 minutes on 2 cores.)

**Data.** Each prior robot (``stroke_benchmark.PRIOR_BASE + k``, disjoint from the tuning
and held-out robots) makes every stroke of a ``--step``-degree grid over the upper quarter
of the servo box (both servos from the middle of their range up; the rest of the box
barely moves these robots), each from the settled home pose, ground truth
(``crawl_learning._strokes``).

**Targets.** For each requested dx ``D`` in ``--range`` (every 0.25 cm), the stroke of a
2-degree grid over that quarter (each robot's dx interpolated bilinearly) that minimizes
the mean over the prior robots of (dx - D)^2: the stroke most likely to give D on a robot
of this population (its bias and its spread across robots both count).

**Network.** onearm's own network (H = ``--hidden``, sigmoid outputs = fractions of each
servo's range, as ``onearm train`` denormalizes them), input ``x = (D - lo) / (hi - lo)``,
fitted to the targets by Adam on the mean squared error.

**Size.** 48 robots on a 5-degree grid, not the 8 on a 10-degree grid of the prior of the
seed-2044 and seed-3779 tables: at 4 cm from the prior on 100 tuning robots onearm's
defaults converged in at most 4 strokes on 74 robots, against 49 with the smaller prior
(its first stroke was already within the confirmation's centre on 30, against 11; median
4 against 5; BENCHMARKS.md, "The prior's size: development figures"). ``onearm train --init-network
FILE --input x`` starts from it (``stroke_benchmark.py --starts prior``); the peers start
at its stroke for D.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "bench"))

from onearm.learner.network import Network  # noqa: E402

#: Strokes whose mean squared miss over the prior robots is within this factor of the
#: smallest count as equally good targets (the contour of dx is a line, not a point).
NEAR = 1.15


@dataclass
class Prior:
    network: Network
    lo_cm: float
    hi_cm: float


def input_of(prior: Prior, dx_cm: float) -> float:
    """The network's input asking for ``dx_cm`` (clipped to its range)."""
    return float(np.clip((dx_cm - prior.lo_cm) / (prior.hi_cm - prior.lo_cm), 0.0, 1.0))


def stroke(prior: Prior, dx_cm: float) -> np.ndarray:
    """The prior's stroke for ``dx_cm``: fractions of each servo's range."""
    return prior.network.forward(input_of(prior, dx_cm))


def curve_search(robot, prior: Prior, required_dx_cm: float) -> None:
    """A learner built on the prior alone (a prototype of what onearm could do with it):
    strokes only on the prior's curve, ``network.forward(x)``, a 1-D search of its input
    ``x`` for the measured dx. First the prior's stroke for the request; while the strokes
    made do not bracket the request, ask the prior for the request minus the last miss
    (the inverse model as feedback); once they bracket it, regula falsi on ``x``
    (``onearm.baselines.diagonal.illinois``). Runs until ``robot`` raises (the budget, or
    the confirmation of the benchmark's :class:`~onearm.baselines.common.Confirming`)."""
    from onearm.baselines.common import to_deg
    from onearm.baselines.diagonal import illinois

    def g(x: float) -> float:  # measured dx minus the request, cm
        o = robot.perform(to_deg(robot, prior.network.forward(x)))
        return float(o.dx_cm) - required_dx_cm if np.isfinite(o.dx_cm) else 0.0

    ask = required_dx_cm
    x = input_of(prior, ask)
    neg, pos = None, None  # (x, g) with g <= 0 and g > 0
    while neg is None or pos is None:
        gx = g(x)
        if gx > 0:
            pos = (x, gx)
        else:
            neg = (x, gx)
        ask -= gx
        x = input_of(prior, ask)
    illinois(g, neg[0], neg[1], pos[0], pos[1])


def load(path) -> Prior:
    d = json.loads(Path(path).read_text())
    return Prior(Network.from_dict(d["network"], str(path)), *d["range_cm"])


def targets(axes, dx: np.ndarray, distances, fine_deg: float = 2.0):
    """For each distance, the stroke (degrees) minimizing the mean over robots of
    (dx - D)^2 on a ``fine_deg`` grid, each robot's dx (``dx[r, i, j]`` on ``axes``)
    interpolated bilinearly; and that mean's square root at it (cm). Of the strokes within
    ``NEAR`` times the smallest mean, each distance takes the nearest to the last one's, so
    the targets follow one path along which the network can bend."""
    s_ax, e_ax = axes
    fs = np.arange(s_ax[0], s_ax[-1] + 1e-9, fine_deg)
    fe = np.arange(e_ax[0], e_ax[-1] + 1e-9, fine_deg)
    # bilinear interpolation of every robot onto the fine grid
    def interp(ax, f):
        i = np.clip(np.searchsorted(ax, f, side="right") - 1, 0, len(ax) - 2)
        return i, (f - ax[i]) / (ax[i + 1] - ax[i])
    i, a = interp(s_ax, fs)
    j, b = interp(e_ax, fe)
    v = (dx[:, i][:, :, j] * (1 - a)[None, :, None] * (1 - b)[None, None, :]
         + dx[:, i + 1][:, :, j] * a[None, :, None] * (1 - b)[None, None, :]
         + dx[:, i][:, :, j + 1] * (1 - a)[None, :, None] * b[None, None, :]
         + dx[:, i + 1][:, :, j + 1] * a[None, :, None] * b[None, None, :])
    out, prev = [], None
    S, E = np.meshgrid(fs, fe, indexing="ij")
    for d in distances:
        cost = np.mean((v - d) ** 2, axis=0)
        near = cost <= NEAR * cost.min() + 1e-3  # as good as the best, nearly
        if prev is not None:  # of those, the nearest to the last distance's stroke
            cost = np.where(near, np.hypot(S - prev[0], E - prev[1]), np.inf)
        k = np.unravel_index(np.argmin(cost), cost.shape)
        prev = (float(fs[k[0]]), float(fe[k[1]]))
        out.append(prev + (float(np.sqrt(np.mean((v[:, k[0], k[1]] - d) ** 2))),))
    return out


def fit(xs: np.ndarray, ys: np.ndarray, hidden: int, seed: int, steps: int = 4000,
        lr: float = 0.02) -> Network:
    """onearm's network fitted to outputs ``ys`` (fractions) at inputs ``xs`` by Adam on
    the mean squared error."""
    net = Network.random(hidden, np.random.default_rng(seed), n_in=1, n_out=ys.shape[1])
    theta = net.get_params()
    m, v = np.zeros_like(theta), np.zeros_like(theta)
    for t in range(1, steps + 1):
        g = sum(net.backprop(x, net.forward(x) - y) for x, y in zip(xs, ys)) / len(xs)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        theta = theta - lr * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8)
        net.set_params(theta)
    return net


def main(argv=None) -> int:
    from crawl_learning import _strokes
    from stroke_benchmark import PRIOR_BASE

    from onearm.robots.sim.robot import SimRobot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=48, help="prior robots (simulated variants)")
    ap.add_argument("--step", type=float, default=5.0, help="grid step, degrees")
    ap.add_argument("--range", type=float, nargs=2, default=[0.5, 10.0], metavar=("LO", "HI"),
                    help="requested dx the network is asked for, cm")
    ap.add_argument("--hidden", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="the network's initial weights")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--refit", type=Path, metavar="FILE", help="no strokes: the data of a "
                    "prior written before (its robots and grid), fitted again")
    args = ap.parse_args(argv)
    lim = SimRobot(seed=0, trace=False).limits_deg
    if args.refit:
        old = json.loads(args.refit.read_text())
        ids, args.step, dx = old["robots"], old["step_deg"], np.asarray(old["dx_cm"])
        axes = [np.arange((lo + hi) / 2, hi + 1e-9, args.step) for lo, hi in lim]
    else:
        axes = [np.arange((lo + hi) / 2, hi + 1e-9, args.step) for lo, hi in lim]
        ids = [PRIOR_BASE + k for k in range(args.robots)]
        grid = [(s, e) for s in axes[0] for e in axes[1]]
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(_strokes, [(i, grid) for i in ids]))
        dx = np.array([[r[2] for r in rs] for rs in rows]).reshape(len(ids), len(axes[0]),
                                                                     len(axes[1]))
    lo, hi = args.range
    ds = np.arange(lo, hi + 1e-9, 0.25)
    tg = targets(axes, dx, ds)
    span = lim[:, 1] - lim[:, 0]
    ys = np.array([((s - lim[0, 0]) / span[0], (e - lim[1, 0]) / span[1]) for s, e, _ in tg])
    xs = (ds - lo) / (hi - lo)
    net = fit(xs, ys, args.hidden, args.seed)
    err = np.max(np.abs(np.array([net.forward(x) for x in xs]) - ys)) * span.max()
    args.out.write_text(json.dumps({"network": net.to_dict(), "range_cm": [lo, hi],
                                    "robots": ids, "step_deg": args.step,
                                    "dx_cm": dx.tolist(),
                                    "targets": [{"dx_cm": float(d), "shoulder_deg": s,
                                                 "elbow_deg": e, "rms_cm": r}
                                                for d, (s, e, r) in zip(ds, tg)]}))
    for d, (s, e, r) in zip(ds, tg):
        if abs(d - round(d)) < 1e-9:
            print(f"D {d:4.1f} cm: stroke {s:5.1f} / {e:5.1f} deg, rms over the prior robots "
                  f"{r:.2f} cm")
    print(f"{len(ids)} prior robots x {dx[0].size} strokes; network fit, worst {err:.2f} deg; "
          f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
