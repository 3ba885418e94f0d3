"""Learning to crawl in few trials: onearm against tuned peers, on held-out robots.

    .venv/bin/python bench/crawl_learning.py --seed 0 --workers 2          # the benchmark
    .venv/bin/python bench/crawl_learning.py --seed 0 --workers 2 --quick  # a smoke run

**Robots.** Robot ``i`` is the simulator's robot variant ``i`` (``onearm train --variant
i``: its own 23 physical parameters drawn from their distributions; 0 is the nominal
robot), with its own sensor noise (``[i, 1]``, as ``onearm train --seed i`` makes it) and
its own start pose (``i % 4`` random strokes made before the learner starts, not
counted). Tuning robots are ``10000 + seed*1000 + k``; held-out robots ``seed*1000 + k``:
no learner is tuned on a robot it is scored on.

**Each robot's best.** A grid of strokes (``--grid-step`` degrees over both servos, then
2.5 degrees around its best, each from the settled home pose, ground truth) gives the
robot's best stroke: the highest true dx with |true heading change| <= ``--heading-tol``;
cached under /tmp by the simulator's files and the variant.

**The policy and its quality.** Every learner keeps its *incumbent*, the stroke it would
make if asked to crawl now (onearm: its network's latest stroke; CMA-ES: the mean;
(1+1)-ES and the control: the parent; BO and random search: the best measured;
Q-learning: the pose of highest ``stay`` value). Every ``--check-every`` trials the
incumbent is made ``--eval-strokes`` times on the robot, which is then put back exactly
as it was (the learner never sees those strokes). Its quality: mean true dx minus 1 cm
per degree of true heading change beyond the tolerance, as a fraction of the robot's best.

**Metrics** (held-out robots): trials until reliably good (the first checkpoint at which
the quality is >= 0.9 of the robot's best), the quality after 20, 50 and 100 trials, the
fraction of robots never reliably good within the budget; medians with bootstrap 95 %
intervals (2000 resamples); and each onearm learner against each peer on the same robots:
the mean difference of their trials until reliably good (never = the budget plus one
checkpoint) with a paired bootstrap 95 % interval, and on how many robots each was first.
Checkpoints score the mean of ``--eval-strokes`` (2) strokes, not the next 10 strokes of
the definition: ``bench/eval_strokes.py`` measures the difference (median 0.2 %). Learners learn from the IMU's estimates only; every stroke
they make (exploration and probes included) is a trial.

**Fair tuning.** Every learner with settings, onearm's included, gets the same number of
candidate settings (``TUNE``), each run on the same tuning robots with the same budget;
the candidate with the best mean quality over the checkpoints (the area under its
learning curve) is then scored on the held-out robots. Defaults are shown untuned too.

**Rules** (``RULES``): the one-line rules a look at the landscape suggests, the corner
first and the elbow's upper edge first, each then the (1+1)-ES; rows like the peers'.
Where each robot's best lies (corner, edge, inside) is printed with the robots' best;
``bench/max_objective.py`` shows it for a few robots, by dx and by forward speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

ROBOT_STREAM = 1  # onearm.factory.ROBOT_STREAM
WARMUP_STREAM = 77
PAPER = {"optimizer": "gd", "explore_strokes": 0, "trust_region": False, "line_search": False}

#: label -> (kind, fixed settings, candidate settings for tuning; [] = not tuned)
LEARNERS: dict[str, tuple[str, dict, list[dict]]] = {
    "onearm, defaults": ("onearm", {}, []),
    "onearm, tuned": ("onearm", {}, [{}, {"explore_strokes": 4, "line_step": 0.3},
                                     {"explore_strokes": 8, "line_step": 0.3},
                                     {"explore_strokes": 0, "line_step": 0.45}]),
    "onearm from the user's start, no exploration (tuned)": (
        "onearm", {"explore_strokes": 0, "from_user_start": True},
        [{}, {"line_step": 0.2}, {"line_step": 0.3}, {"line_step": 0.45}]),
    "paper: H20 plain gd, no exploration (tuned lr)": (
        "onearm", PAPER, [{"lr": 0.03}, {"lr": 0.1}, {"lr": 0.3}, {"lr": 1.0}]),
    "Bayesian optimization, Gaussian process (tuned)": (
        "gpbo", {}, [{}, {"n_init": 3}, {"n_init": 10}, {"acquisition": "ucb"}]),
    "Bayesian optimization, optuna TPE (tuned)": (
        "bayesopt", {}, [{"n_startup": 5}, {"n_startup": 10}, {"n_startup": 20},
                         {"n_startup": 10, "multivariate": False}]),
    "CMA-ES (tuned)": ("cmaes", {}, [{"sigma0": 0.1}, {"sigma0": 0.2}, {"sigma0": 0.3},
                                     {"sigma0": 0.2, "popsize": 4}]),
    "(1+1)-ES (tuned)": ("oneplusone", {}, [{"sigma": 0.05}, {"sigma": 0.1},
                                            {"sigma": 0.2}, {"sigma": 0.3}]),
    "random search": ("random", {}, []),
    "Q-learning, CS188 settings (9x13, eps 0.5, gamma 0.8, alpha 0.8)": ("qlearning", {}, []),
    "Q-learning (tuned)": ("qlearning", {}, [{"epsilon": 0.1}, {"epsilon": 0.2,
                                                                 "bins": [5, 7]},
                                             {"epsilon": 0.1, "bins": [5, 7]},
                                             {"epsilon": 0.3, "bins": [9, 9]}]),
    "no-network control: 16 LHS + re-test + (1+1)-ES (tuned)": (
        "control", {}, [{"sigma": 0.05}, {"sigma": 0.1}, {"sigma": 0.2},
                        {"sigma": 0.1, "n_explore": 8}]),
}

#: Each baseline's random stream (its index here, fixed whatever learners are run). Rows
#: added later are appended after these, so the streams of the rows above never shift.
STREAMS = [lb for lb in LEARNERS if not lb.startswith("onearm from")] + [
    lb for lb in LEARNERS if lb.startswith("onearm from")]

#: The one-line rules a look at the landscape suggests (issue 17), each the (1+1)-ES of
#: ``onearm.baselines.oneplusone`` from its rule's first stroke (fractions of each servo's
#: range), with as many candidate settings as every tuned peer. On the straight build the
#: best stroke was the servo box's corner (180, 180 deg) on 95 % of the robots: the corner
#: first, then the tuned (1+1)-ES's step sizes. On the default (yawed) build the corner
#: turns the robot beyond 5 deg and the best stroke lies where the heading reaches the
#: tolerance, mostly on the elbow's upper limit (elbow 180 deg) with the shoulder wherever
#: the heading bound falls: the elbow at its limit first, the shoulder tuned, then small
#: (1+1)-ES steps (``sigma`` 0.05).
RULES: dict[str, tuple[str, dict, list[dict]]] = {
    "corner rule: (180, 180) first, then (1+1)-ES (tuned)": (
        "oneplusone", {"start": [1.0, 1.0]},
        [{"sigma": 0.05}, {"sigma": 0.1}, {"sigma": 0.2}, {"sigma": 0.3}]),
    "edge rule: elbow at 180 first, shoulder tuned, then (1+1)-ES": (
        "oneplusone", {"sigma": 0.05},
        [{"start": [u, 1.0]} for u in (0.65, 0.75, 0.85, 0.95)]),
}
LEARNERS.update(RULES)
STREAMS += list(RULES)


# -- robots ------------------------------------------------------------------------------
def _params(robot_id: int):
    """Robot ``robot_id``'s physical parameters: the simulator's variant ``robot_id``
    (variant 0 is the nominal robot)."""
    from onearm.robots.sim.params import make_params

    return make_params(robot_id)


def make_robot(robot_id: int):
    """Robot ``robot_id``: its variant, its sensor noise, its start pose."""
    from onearm.robots.sim.robot import SimRobot

    r = SimRobot(rng=np.random.default_rng([robot_id, ROBOT_STREAM]), trace=False,
                 params=_params(robot_id))
    w = np.random.default_rng([robot_id, WARMUP_STREAM])
    lo, hi = r.limits_deg[:, 0], r.limits_deg[:, 1]
    for _ in range(robot_id % 4):
        r.perform(w.uniform(lo, hi))
    return r


def _sim_key(robot_id: int) -> str:
    h = hashlib.sha256(json.dumps(_params(robot_id).values, sort_keys=True).encode())
    for p in sorted((ROOT / "src" / "onearm" / "robots" / "sim").glob("*.py")) + [
            ROOT / "src" / "onearm" / "assets" / "onearm.xml"]:
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _strokes(a) -> list[tuple[float, ...]]:
    """True (shoulder, elbow, dx, dheading) of each stroke, each from the settled home pose;
    ``a`` is (robot id, strokes) or (robot id, strokes, True) to add each stroke's
    duration (s) as a fifth value."""
    robot_id, strokes, *timed = a
    from onearm.robots.sim.robot import SimRobot

    r = SimRobot(seed=0, trace=False, params=_params(robot_id))
    start = r.get_state()
    out = []
    for s, e in strokes:
        r.set_state(start)
        o = r.perform([s, e])
        out.append((float(s), float(e), float(o.true_dx_cm), float(o.true_dheading_deg))
                   + ((float(o.duration_s),) if timed and timed[0] else ()))
    r.close()
    return out


def where(shoulder_deg: float, elbow_deg: float, limits_deg) -> str:
    """Where a stroke lies in the servo box: ``"corner"`` (both servos at a limit),
    ``"edge"`` (one) or ``"inside"``."""
    at = [float(a) in (float(lo), float(hi)) for a, (lo, hi) in
          zip((shoulder_deg, elbow_deg), limits_deg)]
    return "corner" if all(at) else "edge" if any(at) else "inside"


REFINE = 2.5  # degrees: the fine grid around the coarse grid's best stroke, +-2 of these


def grid_best(ids: list[int], step: float, tol: float, pool) -> dict[int, dict]:
    """Each robot's best stroke: the highest true dx with |true heading| <= ``tol`` on a
    ``step``-degree grid over both servos, then on a ``REFINE``-degree grid around it
    (within the servo limits); cached under /tmp by the simulator's files and variant."""
    from onearm.robots.sim.robot import SimRobot

    out, todo = {}, []
    for i in ids:
        path = Path(tempfile.gettempdir()) / (
            f"onearm_crawlbest_{_sim_key(i)}_step{step:g}_tol{tol:g}_r{REFINE:g}.json")
        if path.exists():
            out[i] = json.loads(path.read_text())
        else:
            todo.append((i, path))
    if not todo:
        return out
    lim = SimRobot(seed=0, trace=False).limits_deg
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in lim]
    rows = {i: [] for i, _ in todo}
    jobs = [(i, [(s, e) for e in axes[1]]) for i, _ in todo for s in axes[0]]
    for (i, _), part in zip(jobs, pool.map(_strokes, jobs)):
        rows[i].extend(part)

    def best_of(rs):
        ok = [r for r in rs if abs(r[3]) <= tol]
        return max(ok, key=lambda r: r[2])

    fine = []
    for i, _ in todo:
        s0, e0 = best_of(rows[i])[:2]
        d = REFINE * np.arange(-2, 3)
        fine.append((i, [(s, e) for s in np.clip(s0 + d, *lim[0]) for e in
                         np.clip(e0 + d, *lim[1])]))
    for (i, _), part in zip(fine, pool.map(_strokes, fine)):
        rows[i].extend(part)
    for i, path in todo:
        s, e, dx, dh = best_of(rows[i])
        out[i] = {"shoulder_deg": s, "elbow_deg": e, "dx_cm": dx, "dheading_deg": dh,
                  "strokes": len(rows[i])}
        path.write_text(json.dumps(out[i]))
    return out


# -- one run -----------------------------------------------------------------------------
def _run_onearm(rec, settings: dict, robot_id: int, budget: int, tol: float) -> str:
    from onearm.baselines.common import BudgetExhausted
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map, make_task
    from onearm.learner.strategies import line_search
    from onearm.learner.loop import train

    settings = dict(settings)
    from_start = settings.pop("from_user_start", False)
    cfg = RunConfig.from_dict(dict(robot="sim", task="crawl", required_dx_cm="max",
                                   heading_tolerance_deg=tol, seed=robot_id,
                                   max_generations=10 * budget, patience=budget, **settings))
    amap = make_angle_map(cfg, rec)
    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    tmp_dir = tempfile.TemporaryDirectory(dir=root)
    if from_start:  # the network starts at the stroke the local searchers start from
        from onearm.baselines.common import USER_START
        from onearm.learner.strategies.fit import fit_outputs
        from onearm.studies.batched import initial

        net, x = initial(cfg.hidden, robot_id)
        fit_outputs(net, x, np.asarray(USER_START))
        start = Path(tmp_dir.name) / "start.json"
        start.write_text(net.to_json())
        cfg = dataclasses.replace(cfg, init_network=str(start))
    task = make_task(cfg, amap)
    from onearm.baselines.common import measured_reward

    error, row = task.error, task.row
    last, explored = [None], [None, -np.inf]  # this stroke; best exploration stroke

    def error_of(outcome):  # of the stroke just made: a generation's or an exploration's
        last[0] = np.array([rec.records[-1].shoulder_deg, rec.records[-1].elbow_deg])
        if explored is not None:  # exploring: the incumbent is the best stroke so far,
            f = measured_reward(outcome, tol)  # which is where the network will start
            if f > explored[1]:
                explored[:] = [last[0], f]
                rec.incumbent = last[0]
        return error(outcome)

    searching = [False]  # the line search keeps the incumbent once it has started

    def incumbent_row(outcome, *counts):  # once per generation, after its stroke's error
        nonlocal explored
        explored = None
        if not searching[0]:  # the network's stroke (commanded; reached angles differ)
            rec.incumbent = last[0]
        return row(outcome, *counts)

    class Tracked(line_search.LineSearch):
        """The line search, telling the benchmark its incumbent (the best measured stroke,
        which the network is fitted back to when the run ends)."""

        def _tell(self):
            if self.best_y is not None:
                searching[0] = True
                rec.incumbent = amap.denormalize(np.asarray(self.best_y))

        def start(self, *a):
            super().start(*a)
            self._tell()

        def generation(self, *a):
            super().generation(*a)
            self._tell()

    task.error, task.row = error_of, incumbent_row
    plain, line_search.LineSearch = line_search.LineSearch, Tracked
    with tmp_dir as tmp:
        try:
            return train(cfg, Path(tmp) / "run", parts=(amap, rec, task)).status
        except BudgetExhausted:
            return "budget"
        except Exception as exc:  # noqa: BLE001 (one run never stops the rest): gd diverging
            return type(exc).__name__
        finally:
            line_search.LineSearch = plain


def job(a) -> dict:
    """One learner with one setting on one robot: its checkpoints' true values (cm)."""
    label, settings, robot_id, budget, check_every, eval_strokes, tol, seed = a
    from onearm.baselines import LEARNERS as BASELINES
    from onearm.baselines.common import RecordingRobot, true_value

    kind = LEARNERS[label][0]
    t0 = time.perf_counter()
    robot = make_robot(robot_id)
    rec = RecordingRobot(robot, budget, check_every, eval_strokes)
    try:
        if kind == "onearm":
            status = _run_onearm(rec, {**LEARNERS[label][1], **settings}, robot_id, budget, tol)
        else:
            rng = np.random.default_rng([seed, robot_id, STREAMS.index(label)])
            BASELINES[kind](rec, budget, rng, tol, **{**LEARNERS[label][1], **settings})
            status = "budget"
        while len(rec.checks) < budget // check_every:  # stopped early: keeps its incumbent
            rec.records.append(rec.records[-1])
            rec._check()
    finally:
        robot.close()
    return {"label": label, "settings": settings, "robot": robot_id, "status": status,
            "checks": [t for t, _ in rec.checks],
            "value": [float(np.mean([true_value(o, tol) for o in outs]))
                      for _, outs in rec.checks],
            "strokes": len(rec.records), "wall_s": time.perf_counter() - t0}


# -- statistics --------------------------------------------------------------------------
def boot_median(v, rng, n=2000) -> tuple[float, float, float]:
    v = np.asarray(v, dtype=float)
    idx = rng.integers(0, len(v), size=(n, len(v)))
    meds = np.median(v[idx], axis=1)
    with np.errstate(invalid="ignore"):  # inf medians (never reliably good) give inf/nan
        lo, hi = np.percentile(meds, [2.5, 97.5])
    return float(np.median(v)), float(lo), float(hi)


def fraction_curves(results, best_of) -> dict[str, np.ndarray]:
    out: dict[str, list] = {}
    for r in results:
        out.setdefault(r["label"], []).append(np.asarray(r["value"]) / best_of[r["robot"]])
    return {k: np.array(v) for k, v in out.items()}


def summarize(results, labels, best_of, budget, check_every, rng) -> str:
    curves = fraction_curves(results, best_of)
    checks = np.arange(1, budget // check_every + 1) * check_every

    def fmt_t(v):
        return f">{budget}" if not np.isfinite(v) else f"{v:.0f}"

    lines = ["| learner | settings | trials until reliably good, median [95 % CI] | never "
             "reliably good | quality after 20 trials | after 50 | after 100 |",
             "|---|---|---|---:|---|---|---|"]
    for label in labels:
        c = curves[label]
        ok = c >= 0.9
        t = np.where(ok.any(axis=1), checks[np.argmax(ok, axis=1)], np.inf)
        m, lo, hi = boot_median(t, rng)
        cells = []
        for at in (20, 50, 100):
            if at > budget:
                cells.append("")
                continue
            q = c[:, list(checks).index(at)] if at in checks else c[:, -1]
            qm, ql, qh = boot_median(q, rng)
            cells.append(f"{qm:.2f} [{ql:.2f}, {qh:.2f}]")
        s = next(r["settings"] for r in results if r["label"] == label)
        lines.append(f"| {label} | {json.dumps(s) if s else 'defaults'} | {fmt_t(m)} "
                     f"[{fmt_t(lo)}, {fmt_t(hi)}] | {100 * np.mean(~ok.any(axis=1)):.0f} % | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def trials_per_robot(results, label, best_of, budget, check_every) -> dict[int, float]:
    """Robot -> trials until reliably good (``budget + check_every`` when never)."""
    checks = np.arange(1, budget // check_every + 1) * check_every
    out = {}
    for r in results:
        if r["label"] == label:
            ok = np.asarray(r["value"]) / best_of[r["robot"]] >= 0.9
            out[r["robot"]] = float(checks[np.argmax(ok)] if ok.any() else budget + check_every)
    return out


def paired(results, labels, best_of, budget, check_every, rng, n=2000) -> str:
    """Each onearm learner against each peer on the same robots: the mean difference of
    trials until reliably good (never = the budget plus one checkpoint) with a paired
    bootstrap 95 % interval, and on how many robots each was first."""
    ours = [lb for lb in labels if lb.startswith("onearm")]
    peers = [lb for lb in labels if not lb.startswith("onearm")]
    lines = ["| onearm learner | peer | mean trials, onearm - peer [95 % CI] | onearm first "
             "/ tie / peer first |", "|---|---|---|---|"]
    for a in ours:
        ta = trials_per_robot(results, a, best_of, budget, check_every)
        for b in peers:
            tb = trials_per_robot(results, b, best_of, budget, check_every)
            ids = sorted(set(ta) & set(tb))
            d = np.array([ta[i] - tb[i] for i in ids])
            boot = d[rng.integers(0, len(d), size=(n, len(d)))].mean(axis=1)
            lo, hi = np.percentile(boot, [2.5, 97.5])
            lines.append(f"| {a} | {b} | {d.mean():+.1f} [{lo:+.1f}, {hi:+.1f}] | "
                         f"{int(np.sum(d < 0))} / {int(np.sum(d == 0))} / {int(np.sum(d > 0))} |")
    return "\n".join(lines)


def plot(results, labels, best_of, budget, check_every, path: Path, rng) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = fraction_curves(results, best_of)
    checks = np.arange(1, budget // check_every + 1) * check_every
    fig, ax = plt.subplots(figsize=(10.5, 5))
    colors = plt.cm.tab20(np.linspace(0, 1, 20))
    for k, label in enumerate(labels):
        c = curves[label]
        band = np.array([boot_median(c[:, j], rng, 500) for j in range(c.shape[1])])
        ours = label.startswith("onearm")
        (line,) = ax.plot(checks, band[:, 0], label=label, color=colors[(2 * k) % 20 + k // 10],
                          lw=2.2 if ours else 1.2, ls="-" if ours else "--")
        ax.fill_between(checks, band[:, 1], band[:, 2], color=line.get_color(), alpha=0.15)
    ax.axhline(0.9, color="k", ls="--", lw=1, label="reliably good: 0.9 of the robot's best")
    ax.set_xlabel("trials (strokes the learner made, exploration and probes included)")
    ax.set_ylabel("incumbent's true quality / robot's best")
    ax.set_title("Crawl learning on held-out simulated robots: median and bootstrap 95 % band")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def merged(args) -> int:
    """The table and figure of saved runs (``--merge``)."""
    by_label: dict[str, list] = {}
    tuned: dict[str, dict] = {}
    for path in args.merge:
        data = json.loads(path.read_text())
        runs = data if isinstance(data, list) else data["results"]
        labels = {r["label"] for r in runs}
        for lb in labels:
            by_label[lb] = [r for r in runs if r["label"] == lb]
            if isinstance(data, dict):
                tuned[lb] = data["tuning"].get(lb, {})
        print(f"{path}: {', '.join(sorted(labels))}"
              + (f" (command: {' '.join(data['argv'])})" if isinstance(data, dict) else ""))
    labels = [lb for lb in LEARNERS if lb in by_label]
    results = [r for lb in labels for r in by_label[lb]]
    ids = sorted({r["robot"] for r in results})
    with ProcessPoolExecutor(args.workers) as pool:
        bests = grid_best(ids, args.grid_step, args.heading_tol, pool)
    best_of = {i: bests[i]["dx_cm"] for i in ids}
    rng = np.random.default_rng(args.seed)
    print(f"\n{len(ids)} robots\n")
    print(summarize(results, labels, best_of, args.budget, args.check_every, rng))
    print("\n" + paired(results, labels, best_of, args.budget, args.check_every, rng))
    if tuned:
        print("\ntuning (mean quality over the checkpoints, tuning robots): " + "; ".join(
            f"{lb.split(',')[0].split(' (')[0]}: " + ", ".join(
                f"{k} {np.mean(v):.2f}" for k, v in tuned[lb].items())
            for lb in labels if tuned.get(lb)))
    plot(results, labels, best_of, args.budget, args.check_every, args.figure, rng)
    print(f"figure {args.figure}")
    return 0


# -- main --------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="picks the robots and learners' draws")
    ap.add_argument("--robots", type=int, default=100, help="held-out robots")
    ap.add_argument("--tune-robots", type=int, default=6)
    ap.add_argument("--budget", type=int, default=100, help="trials per run")
    ap.add_argument("--check-every", type=int, default=5)
    ap.add_argument("--eval-strokes", type=int, default=2)
    ap.add_argument("--heading-tol", type=float, default=2.0)
    ap.add_argument("--grid-step", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run (about 2 minutes): 4 robots, 1 tuning robot, budget 30, "
                    "2 candidates, 1 evaluation stroke")
    ap.add_argument("--learners", nargs="*", help="only learners whose label contains one "
                    "of these (default: all)")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "crawl_learning.png")
    ap.add_argument("--json", type=Path, help="also write every run's result (and the "
                    "tuning) here")
    ap.add_argument("--merge", type=Path, nargs="+", metavar="JSON",
                    help="run nothing: the table and figure of runs saved with --json, a "
                    "later file's learners replacing an earlier's (each run depends only on "
                    "its learner, settings and robot); give the flags those runs had")
    args = ap.parse_args(argv)
    n_cand = 4
    if args.quick:
        args.robots, args.tune_robots, args.budget, n_cand, args.eval_strokes = 4, 1, 30, 2, 1
    if args.merge:
        return merged(args)
    if args.budget % args.check_every:
        ap.error("--budget must be a multiple of --check-every")
    if args.learners:
        for lb in [lb for lb in LEARNERS if not any(s in lb for s in args.learners)]:
            del LEARNERS[lb]
    t0 = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    held = [args.seed * 1000 + k for k in range(args.robots)]
    tune = [10000 + args.seed * 1000 + k for k in range(args.tune_robots)]
    run_args = (args.budget, args.check_every, args.eval_strokes, args.heading_tol, args.seed)
    with ProcessPoolExecutor(args.workers) as pool:
        bests = grid_best(held + tune, args.grid_step, args.heading_tol, pool)
        best_of = {i: bests[i]["dx_cm"] for i in held + tune}
        t_grid = time.perf_counter() - t0
        # tuning: each candidate on the tuning robots
        todo = [(lb, cand, i) + run_args for lb, (_, _, cands) in LEARNERS.items()
                for cand in cands[:n_cand] for i in tune]
        tuned = {lb: {} for lb in LEARNERS}
        for r in pool.map(job, todo):
            score = np.mean(np.asarray(r["value"]) / best_of[r["robot"]])
            tuned[r["label"]].setdefault(json.dumps(r["settings"], sort_keys=True), []).append(score)
        choice = {lb: (json.loads(max(tuned[lb], key=lambda k: np.mean(tuned[lb][k])))
                       if tuned[lb] else {}) for lb in LEARNERS}
        t_tune = time.perf_counter() - t0 - t_grid
        results = list(pool.map(job, [(lb, choice[lb], i) + run_args
                                      for lb in LEARNERS for i in held]))
    wall = time.perf_counter() - t0
    labels = list(LEARNERS)
    print(f"command: python {' '.join(sys.argv)}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, {args.workers} workers; simulator files "
          f"{_sim_key(0)} (the nominal robot's key)")
    dx = np.array([bests[i]["dx_cm"] for i in held])
    from onearm.robots.sim.robot import SimRobot

    lim = SimRobot(seed=0, trace=False).limits_deg
    at = [where(bests[i]["shoulder_deg"], bests[i]["elbow_deg"], lim) for i in held]
    top = np.mean([(bests[i]["shoulder_deg"], bests[i]["elbow_deg"]) == tuple(lim[:, 1])
                   for i in held])
    print(f"robots' best (grid step {args.grid_step:g} deg, then {REFINE:g} deg around its best; "
          f"|true heading| <= {args.heading_tol:g} deg): true dx median {np.median(dx):.2f} cm "
          f"[min {dx.min():.2f}, max {dx.max():.2f}]; of the held-out robots at the servo "
          f"box's corner (180/180 deg) {100 * top:.0f} %, at another corner "
          f"{100 * (at.count('corner') / len(at) - top):.0f} %, on an edge "
          f"{100 * at.count('edge') / len(at):.0f} %, inside {100 * at.count('inside') / len(at):.0f} %")
    print(f"{len(held)} held-out robots, {len(tune)} tuning robots, {n_cand} candidate settings "
          f"per tuned learner, budget {args.budget} trials, checkpoint every "
          f"{args.check_every} trials ({args.eval_strokes} evaluation strokes)\n")
    print(summarize(results, labels, best_of, args.budget, args.check_every, rng))
    print("\n" + paired(results, labels, best_of, args.budget, args.check_every, rng))
    print("\ntuning (mean quality over the checkpoints, tuning robots): " + "; ".join(
        f"{lb.split(',')[0].split(' (')[0]}: " + ", ".join(
            f"{k} {np.mean(v):.2f}" for k, v in tuned[lb].items())
        for lb in labels if tuned[lb]))
    ends = {lb: sorted({r["status"] for r in results if r["label"] == lb}) for lb in labels}
    print("how runs ended: " + "; ".join(f"{lb.split(',')[0]}: {', '.join(s)}"
                                          for lb, s in ends.items()))
    plot(results, labels, best_of, args.budget, args.check_every, args.figure, rng)
    if args.json:
        args.json.write_text(json.dumps({"results": results, "tuning": tuned,
                                         "argv": sys.argv[1:]}))
    print(f"\nwall time {wall:.0f} s (grid {t_grid:.0f} s, tuning {t_tune:.0f} s); figure "
          f"{args.figure.relative_to(ROOT) if args.figure.is_relative_to(ROOT) else args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
