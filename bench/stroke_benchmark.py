"""The requested stroke: how many strokes each learner makes before it holds a stroke of
``--distance D`` cm (heading within 5 degrees) that is really within tolerance.

    # development, on tuning robots only (no held-out robot is touched):
    .venv/bin/python bench/stroke_benchmark.py --tuning-only --tune-robots 12 --workers 2
    # the final table (the held-out seed must be given, and written in BENCHMARKS.md first):
    .venv/bin/python bench/stroke_benchmark.py --heldout-seed S --workers 2 --json out.jsonl
    # its jobs, how many are done and the CPU time of the rest (no job is run):
    .venv/bin/python bench/stroke_benchmark.py --plan --heldout-seed S --json out.jsonl
    # continue it in a later session (only on unchanged code), or the same on Ray:
    .venv/bin/python bench/stroke_benchmark.py --heldout-seed S --workers 2 --resume out.jsonl
    .venv/bin/python bench/stroke_benchmark.py --heldout-seed S --ray auto --json out.jsonl
    # the table of saved runs; whether two runs (local and Ray) hold the same results:
    .venv/bin/python bench/stroke_benchmark.py --merge out.jsonl [more.jsonl ...]
    .venv/bin/python bench/stroke_benchmark.py --compare local.jsonl ray.jsonl

**Saved runs** (``bench/_benchjobs.py``). ``--json FILE`` appends each job's result to
FILE (JSON lines, fsync'd) as it finishes; when FILE exists only the jobs not yet in it
run, so a run stopped at any point (a session's end, Ctrl-C, a killed process) loses at
most the jobs under way. Every line names the code it came from (commit, clean tree, a
hash of ``src/onearm`` and the bench files that decide results and of the prior file,
the package versions): results of other code are refused, by a resume and by
``--merge``, and a held-out run needs a committed tree (``--allow-dirty``: tests only).
The held-out run's tuning jobs are the ``--tuning-only`` run's, so a development run of
the same code and size in the same FILE is its first part.

**Robots.** Robot ``i`` is the simulator's variant ``i`` with its own sensor noise and start
pose, as in ``bench/crawl_learning.py`` (its ``make_robot``). Tuning robots are
``TUNE_BASE + k``; the robots the prior (``bench/prior.py``) is trained on are
``PRIOR_BASE + k``; held-out robots are ``HELD_BASE + 10000 * seed + k`` for the
``--heldout-seed`` given (no default). The three ranges never meet.

**Task and score.** ``--distance D`` within ``--tolerance`` (0.5 cm) and heading within
``--heading-tol`` (5 deg), budget ``--budget`` (100) strokes. Every learner is judged by
one confirmation rule (``onearm.baselines.common.confirmed``, onearm's own): a stroke
measured within tolerance made 2 more times, each repeat within tolerance, the mean error
of the three within half the tolerance. The peers, which have no confirmation, have it
done for them (``Confirming``: each stroke measured within tolerance is repeated at once,
counted); onearm's loop makes its own repeats and the same rule judges its stream of
strokes. Score: strokes (every stroke: exploration, probes, repeats) until converged;
``budget + 1`` when never. Success: converged, and the mean true dx (and heading) of 10
replays of the converged stroke, made after it on the same robot and not counted, within
tolerance. Robot-minutes: the strokes' simulated durations summed.

**Start settings.** ``nothing``: no hand-picked stroke (onearm's defaults explore; the local
searchers start at a random stroke; BO and TPE start at random). ``user``: every learner's
first stroke is the user's stroke ``USER_START`` (onearm: its network fitted to it,
``--init-network``). ``prior``: the stroke ``bench/prior.py``'s network, trained in
simulation over the ``PRIOR_BASE`` robots, gives for D (onearm: that network itself).

**Distances.** ``4`` (the headline, ``--robots``), ``2``, ``6`` and ``limit`` (``--limit-
fraction`` of each robot's best true dx within the heading tolerance, from
``crawl_learning.grid_best``), each on ``--robots-other``.

**Robots that cannot make the distance.** A robot variant may have no stroke within
tolerance of D, or none within the confirmation rule's centre (half the tolerance), which
a converged run's mean must reach. For each robot and distance on which no run of any
learner converged within tolerance in truth, :func:`able` searches the true dx over the
servo box (a ``--grid-step`` grid, then bisection along the edges that cross D), once,
saved in the results file. The bars then give the converged bar twice: on every robot,
and on the robots where such a stroke was found.

**Fair tuning.** Every tuned learner gets its first ``--candidates`` settings, each run on
the same tuning robots at the headline distance, per start setting; the one of fewest mean
strokes is scored on the held-out robots. ``--tuning-only`` reports every candidate on the
tuning robots instead (development figures, optimistic for every learner alike).
onearm is tuned too (``onearm, tuned``: its defaults and its other rows' settings, as many
candidates as each peer); the headline row is its shipped defaults, untuned. Each block
ends with the bars of issue 17 for the defaults (>= 98 % converged, >= 98 % of those
within tolerance in truth, no ``cannot_reach`` where a peer converged, fewer strokes than
every peer with the paired interval above zero), and with start ``prior`` a table of
every learner with and without it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# One BLAS and OpenMP thread in every job, locally as in a Ray task (which has one): the
# threads of a local worker's BLAS sum a GP's matrix products in another order, and its
# converged stroke moved by about 1e-8 cm. Set before numpy, scipy or scikit-learn load
# their libraries (they read it then; the workers inherit it); :func:`job` limits the
# ones already loaded in a process that imported them first (a Ray worker, a test).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BENCH = str(ROOT / "bench")
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, BENCH)

import _benchjobs  # noqa: E402  (beside this file)

TUNE_BASE = 700_000
PRIOR_BASE = 800_000
HELD_BASE = 10_000_000
REPLAYS = 10
STARTS = ("nothing", "user", "prior")
DEFAULTS = "onearm, defaults"

#: label -> (kind, fixed settings, candidate settings; the first is the default)
LEARNERS: dict[str, tuple[str, dict, list[dict]]] = {
    DEFAULTS: ("onearm", {}, [{}]),
    "onearm, --no-root-search (exploration, trust region)": (
        "onearm", {"root_search": False}, [{}]),
    "onearm, --no-root-search --optimizer lm": (
        "onearm", {"root_search": False, "optimizer": "lm"}, [{}]),
    "paper: plain gd, no exploration": (
        "onearm", {"root_search": False, "explore_strokes": 0, "trust_region": False}, [{}]),
    "GP Bayesian optimization (EI)": ("gpbo", {}, [{}, {"n_init": 3}, {"acquisition": "ucb"},
                                                   {"noise": 0.05}]),
    "TPE": ("bayesopt", {}, [{"n_startup": 5}, {"n_startup": 10}, {"n_startup": 3},
                             {"n_startup": 5, "multivariate": False}]),
    "CMA-ES": ("cmaes", {}, [{}, {"sigma0": 0.1}, {"sigma0": 0.4}, {"popsize": 4}]),
    "(1+1)-ES": ("oneplusone", {}, [{}, {"sigma": 0.05}, {"sigma": 0.2}, {"sigma": 0.3}]),
    "no-network control": ("control", {}, [{}, {"n_explore": 8}, {"n_explore": 4},
                                           {"sigma": 0.05}]),
    "grid then refine": ("grid", {}, [{}, {"n": 3}, {"n": 5}, {"n": 6}]),
    # the line the default (yawed) build's landscape suggests first, then the corner's
    "diagonal rule": ("diagonal", {}, [{"far": [0.85, 1.0]}, {}, {"far": [1.0, 0.7]},
                                       {"low": 0.6}]),
    "prior's curve, secant on its input (start 'prior' only)": ("prior_curve", {}, [{}]),
}
#: onearm tuned as the peers are: its shipped defaults first, then its other rows'
#: settings (the same number of candidates as every peer); each is computed once, shared
#: with the row of the same settings (``same_run``). The headline row stays the defaults.
TUNED = "onearm, tuned (best of its candidates)"
LEARNERS[TUNED] = ("onearm", {}, [{}, {"root_search": False},
                                  {"root_search": False, "optimizer": "lm"},
                                  {"root_search": False, "explore_strokes": 0,
                                   "trust_region": False}])
#: Each peer's random stream (its index here).
STREAMS = list(LEARNERS)


# -- robots and distances ----------------------------------------------------------------
def held_out(seed: int, n: int) -> list[int]:
    if not 0 <= n <= 10_000:
        raise SystemExit(f"--robots {n} is out of range: give 0..10000")
    return [HELD_BASE + 10_000 * seed + k for k in range(n)]


def tuning(n: int) -> list[int]:
    if not 0 <= n < PRIOR_BASE - TUNE_BASE:
        raise SystemExit(f"--tune-robots {n} is out of range: give 0..{PRIOR_BASE - TUNE_BASE - 1}")
    return [TUNE_BASE + k for k in range(n)]


def limits(ids, args) -> dict[int, float]:
    """Robot -> its best true dx (cm) with |true heading| within the tolerance."""
    from crawl_learning import grid_best

    with ProcessPoolExecutor(args.workers) as pool:
        best = grid_best(sorted(ids), args.grid_step, args.heading_tol, pool)
    return {i: float(best[i]["dx_cm"]) for i in ids}


#: crossing grid edges bisected per robot, and bisection steps per edge (:func:`able`)
ABLE_EDGES, ABLE_STEPS = 8, 7


def able(a: dict) -> dict:
    """Whether robot ``a["robot"]`` can make ``a["distance"]`` cm at all, each stroke from
    the settled home pose: ``able``, a stroke whose true dx is within ``a["tol"]`` of it
    and whose |true heading| is within ``a["heading_tol"]``; ``able_centre``, one within
    the confirmation rule's centre (``TARGET_CENTRE`` of the tolerance in dx,
    ``LIMIT_CENTRE`` of it in heading), which a confirmed stroke's mean must be in.
    Searched on an ``a["step"]``-degree grid over the servo box, then by bisection along
    the grid edges whose ends lie on either side of the distance (heading within the
    tolerance at both ends), the edges nearest the distance first: ``ABLE_EDGES`` edges of
    ``ABLE_STEPS`` steps. False means no such stroke was found, not proof that none exists.
    """
    from crawl_learning import _strokes

    from onearm.robots.sim.robot import SimRobot
    from onearm.tasks.physical import LIMIT_CENTRE, TARGET_CENTRE

    c0 = time.process_time()
    i, d, tol, htol = a["robot"], a["distance"], a["tol"], a["heading_tol"]
    lim = SimRobot(seed=0, trace=False).limits_deg
    axes = [np.arange(lo, hi + 1e-9, a["step"]) for lo, hi in lim]
    rows = [np.array(r) for r in _strokes((i, [(s, e) for s in axes[0] for e in axes[1]]))]
    n = len(rows)
    hits: dict[str, np.ndarray | None] = {"tol": None, "centre": None}

    def take(r) -> bool:
        """Note ``r`` as a hit; True when it is within the centre."""
        if hits["tol"] is None and abs(r[2] - d) <= tol and abs(r[3]) <= htol:
            hits["tol"] = r
        if abs(r[2] - d) <= TARGET_CENTRE * tol and abs(r[3]) <= LIMIT_CENTRE * htol:
            hits["centre"] = r
            return True
        return False

    if not any(take(r) for r in rows):
        g = np.array(rows).reshape(len(axes[0]), len(axes[1]), 4)
        edges = []
        for p, q in [((j, k), (j + 1, k)) for j in range(len(axes[0]) - 1)
                     for k in range(len(axes[1]))] + [
                ((j, k), (j, k + 1)) for j in range(len(axes[0]))
                for k in range(len(axes[1]) - 1)]:
            u, v = g[p], g[q]
            if abs(u[3]) <= htol and abs(v[3]) <= htol and (u[2] - d) * (v[2] - d) < 0:
                edges.append((min(abs(u[2] - d), abs(v[2] - d)), u, v))
        for _, u, v in sorted(edges, key=lambda e: e[0])[:ABLE_EDGES]:
            for _ in range(ABLE_STEPS):
                r = np.array(_strokes((i, [tuple((u[:2] + v[:2]) / 2)]))[0])
                n += 1
                if take(r):
                    break
                u, v = (u, r) if (u[2] - d) * (r[2] - d) < 0 else (r, v)
            if hits["centre"] is not None:
                break
    out = {"group": a["group"], "robot": i, "distance": d, "strokes": n}
    for name, key in (("tol", "able"), ("centre", "able_centre")):
        h = hits[name]
        out[key] = h is not None
        out[key + "_stroke"] = None if h is None else [float(h[0]), float(h[1]),
                                                       float(h[2]), float(h[3])]
    return {**out, "cpu_s": time.process_time() - c0}


def able_saved(results: list[dict], args, store, have: dict | None = None,
               search: bool = True) -> dict[tuple[str, int], dict]:
    """(group, robot) -> whether the robot can make the group's distance: True with
    ``by`` "a learner" when some run on it converged and was within tolerance in truth;
    else the :func:`able` finding in ``have`` (default: ``store``'s), or with ``search``
    searched now and saved in ``store``. Without ``search`` a robot not found is left out
    (the bars then count it as able)."""
    if have is None:
        have = dict(store.able) if store is not None else {}
    out, todo = {}, {}
    for r in results:
        u = (r["group"], r["robot"])
        if r["converged"] and r["true_ok"]:
            out[u] = {"group": u[0], "robot": u[1], "able": True, "able_centre": True,
                      "by": "a learner"}
        else:
            todo.setdefault(u, r["distance"])
    todo = {u: d for u, d in todo.items() if u not in out}
    out.update({u: have[u] for u in todo if u in have})
    run = [dict(group=u[0], robot=u[1], distance=d, tol=args.tolerance,
                heading_tol=args.heading_tol, step=args.grid_step)
           for u, d in todo.items() if u not in have]
    if run and search:
        with ProcessPoolExecutor(max(1, args.workers)) as pool:
            for found in pool.map(able, run):
                found["by"] = "grid"
                if store is not None:
                    store.add_able(found)
                out[found["group"], found["robot"]] = found
    return out


def landscape(n: int, points: int = 7) -> None:
    """Print the true dx (cm) of a ``points`` x ``points`` grid over the servo box, each
    stroke from the settled home pose, for the first ``n`` tuning robots, and the largest
    |true heading change| (the look at the landscape behind the diagonal rule)."""
    from crawl_learning import _strokes

    from onearm.robots.sim.robot import SimRobot

    lim = SimRobot(seed=0, trace=False).limits_deg
    axes = [np.linspace(lo, hi, points) for lo, hi in lim]
    for i in tuning(n):
        rows = _strokes((i, [(s, e) for s in axes[0] for e in axes[1]]))
        dx = np.array([r[2] for r in rows]).reshape(points, points)
        print(f"robot {i}: true dx (cm), rows shoulder {axes[0].round(0).tolist()} deg, "
              f"columns elbow {axes[1].round(0).tolist()} deg; max |true heading| "
              f"{max(abs(r[3]) for r in rows):.2f} deg")
        for s, row in zip(axes[0], dx):
            print(f"  {s:5.0f}: " + " ".join(f"{v:5.1f}" for v in row))


# -- one run -----------------------------------------------------------------------------
def _start_stroke(start: str, distance: float, prior: str | None):
    """The first stroke (fractions of each servo's range) of a start setting; None for
    ``nothing``."""
    from onearm.baselines.common import USER_START

    if start == "nothing":
        return None
    if start == "user":
        return np.asarray(USER_START, dtype=float)
    import prior as prior_mod

    return prior_mod.stroke(prior_mod.load(prior), distance)


def _run_onearm(robot, settings: dict, robot_id: int, seed: int, goal, start: str,
                prior: str | None) -> str:
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map, make_task
    from onearm.learner.loop import train

    d = dict(robot="sim", task="crawl", required_dx_cm=goal.dx_cm, tolerance=goal.tol_cm,
             heading_tolerance_deg=goal.heading_tol_deg, seed=robot_id + 1_000_003 * seed,
             max_generations=10_000, **settings)
    root = "/dev/shm" if os.path.isdir("/dev/shm") else None
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        if start != "nothing":
            path = Path(tmp) / "start.json"
            if start == "user":  # the network fitted to the user's stroke at its input
                from onearm.baselines.common import USER_START
                from onearm.learner.strategies.fit import fit_outputs
                from onearm.studies.batched import initial

                net, x = initial(int(d.get("hidden", 20)), d["seed"])
                fit_outputs(net, x, np.asarray(USER_START))
            else:  # the prior's network, asked for the distance
                import prior as prior_mod

                net = prior_mod.load(prior)
                d["input_value"] = prior_mod.input_of(net, goal.dx_cm)
                net = net.network
            path.write_text(net.to_json())
            d["init_network"] = str(path)
        cfg = RunConfig.from_dict(d)
        amap = make_angle_map(cfg, robot)
        task = make_task(cfg, amap)
        return train(cfg, Path(tmp) / "run", parts=(amap, robot, task)).status


def _run_peer(robot, kind: str, settings: dict, rng, goal, start_u, prior) -> str:
    from onearm.baselines import LEARNERS as PEERS
    from onearm.baselines.common import stroke_objective

    kw = dict(settings)
    if kind == "prior_curve":
        import prior as prior_mod

        prior_mod.curve_search(robot, prior_mod.load(prior), goal.dx_cm)
    if kind == "diagonal":
        kw["required_dx_cm"] = goal.dx_cm
    else:
        kw["objective"] = stroke_objective(goal.dx_cm, goal.heading_tol_deg)
    PEERS[kind](robot, 10**9, rng, goal.heading_tol_deg, start=start_u, **kw)
    return "budget"


def job(a: dict) -> dict:
    """One learner, one setting, one start, one robot, one distance: its score, computed
    with one BLAS thread, as in a Ray task (see the thread variables above; the libraries
    a job loads are imported first, so the limit holds them too)."""
    import scipy.linalg  # noqa: F401  (their BLAS and OpenMP, loaded before the limit)
    from threadpoolctl import threadpool_limits

    try:
        import sklearn.gaussian_process  # noqa: F401  (the GP's, through bayes_opt)
    except ImportError:  # without the bench extra: no GP
        pass
    with threadpool_limits(1):
        return _job(a)


def _job(a: dict) -> dict:
    sys.path.insert(0, BENCH)
    from crawl_learning import make_robot

    from onearm.baselines.common import (
        BudgetExhausted,
        Confirming,
        Converged,
        RecordingRobot,
        StrokeGoal,
    )
    from onearm.errors import BadInput

    kind, fixed, _ = LEARNERS[a["label"]]
    goal = StrokeGoal(a["distance"], a["tol"], a["heading_tol"])
    t0, c0 = time.perf_counter(), time.process_time()
    sim = make_robot(a["robot"])
    rec = RecordingRobot(sim, a["budget"])
    conf = Confirming(rec, goal, repeat=kind != "onearm")
    converged_at = None
    try:
        if kind == "onearm":
            status = _run_onearm(conf, {**fixed, **a["settings"]}, a["robot"], a["seed"], goal,
                                 a["start"], a.get("prior"))
        else:
            rng = np.random.default_rng([a["seed"], a["robot"], STREAMS.index(a["label"])])
            status = _run_peer(conf, kind, a["settings"], rng, goal,
                               _start_stroke(a["start"], goal.dx_cm, a.get("prior")),
                               a.get("prior"))
    except Converged as c:
        status, converged_at = "converged", c.angles_deg
    except BudgetExhausted:
        status = "budget"
    except BadInput as exc:  # onearm refusing the goal (beyond what its exploration saw)
        status = "refused: " + str(exc).splitlines()[0][:80]
    if status == "converged":  # after the confirmation rule, not onearm's own verdict
        truth = [sim.perform(converged_at) for _ in range(REPLAYS)]
        true_dx = float(np.mean([o.true_dx_cm for o in truth]))
        true_dh = float(np.mean([o.true_dheading_deg for o in truth]))
        ok = goal.within(true_dx, true_dh)
    else:
        true_dx = true_dh = float("nan")
        ok = False
    sim.close()
    return {**{k: a[k] for k in ("label", "settings", "robot", "seed", "start", "distance",
                                 "group")},
            "status": status, "strokes": conf.strokes, "converged": status == "converged",
            "true_ok": bool(ok), "true_dx_cm": true_dx, "true_dheading_deg": true_dh,
            "robot_s": conf.seconds, "code": _benchjobs.worker_code(a.get("prior")),
            "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}


def same_run(a: dict) -> str:
    """Jobs of one value here compute the same result: onearm's rows depend on their
    settings, not their label (its seed is the robot's and the learner seed's)."""
    kind, fixed, _ = LEARNERS[a["label"]]
    who = ({"kind": kind, "settings": {**fixed, **a["settings"]}} if kind == "onearm"
           else {"label": a["label"], "settings": a["settings"]})
    return json.dumps({**who, **{k: a.get(k) for k in ("robot", "seed", "start", "distance",
                                                       "budget", "tol", "heading_tol",
                                                       "prior")}}, sort_keys=True)


def run_all(jobs: list[dict], args, phase: str = "tuning", store=None) -> list[dict]:
    """Every job's result in the order of ``jobs``: those in ``store`` read, the rest run
    by local processes or Ray tasks, each saved to ``store`` as it finishes."""
    from parallel import connect_ray

    return _benchjobs.run_jobs(jobs, phase, job, store, args.workers, args.ray, same_run,
                               connect_ray)


# -- statistics --------------------------------------------------------------------------
def score(r: dict, budget: int) -> int:
    """Strokes until converged; ``budget + 1`` when the run did not converge."""
    return r["strokes"] if r["converged"] else budget + 1


def boot_median(v, rng, n=2000) -> tuple[float, float, float]:
    v = np.asarray(v, dtype=float)
    meds = np.median(v[rng.integers(0, len(v), size=(n, len(v)))], axis=1)
    lo, hi = np.percentile(meds, [2.5, 97.5])
    return float(np.median(v)), float(lo), float(hi)


def _fmt(v: float, budget: int) -> str:
    return f">{budget}" if v > budget else f"{v:g}"


def table(results: list[dict], budget: int, rng, able: dict | None = None) -> str:
    """Per (distance, start, learner, settings): the headline figures, and each against
    the shipped defaults of the same start on the same (robot, seed) units; ``able``
    ((group, robot) -> :func:`able_saved`'s finding) adds the bars on the robots that
    can make the distance."""
    out = []
    keys = sorted({(r["group"], r["start"]) for r in results},
                  key=lambda k: (k[0] != "4", k[0], STARTS.index(k[1])))
    for group, start in keys:
        rows = [r for r in results if r["group"] == group and r["start"] == start]
        groups: dict[tuple[str, str], dict] = {}
        for r in rows:
            groups.setdefault((r["label"], json.dumps(r["settings"], sort_keys=True)),
                              {})[(r["robot"], r["seed"])] = r
        order = sorted(groups, key=lambda g: (STREAMS.index(g[0]), g[1]))
        base = next((groups[g] for g in order if g[0] == DEFAULTS and g[1] == "{}"), None)
        what = "each robot's limit" if group == "limit" else f"{float(group):g} cm"
        out.append(f"\n**distance {what}, start: {start}** ({len({u for g in groups.values() for u in g})} "
                   f"(robot, seed) units)\n")
        out.append("| learner | settings | median strokes [95 % CI] | converged | within "
                   "tolerance in truth | cannot_reach | out of budget | robot-min per run | "
                   "minus defaults, mean strokes [95 % CI] | first / tied / behind |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for g in order:
            runs = groups[g]
            v = [score(runs[u], budget) for u in sorted(runs)]  # the same in a run and a merge
            m, lo, hi = boot_median(v, rng)
            conv = [r for r in runs.values() if r["converged"]]
            cr = sum(r["status"] == "cannot_reach" for r in runs.values())
            ob = sum(r["status"] == "budget" for r in runs.values())
            mins = np.mean([r["robot_s"] for r in runs.values()]) / 60
            paired = ""
            if base is not None and not (g[0] == DEFAULTS and g[1] == "{}"):
                p = _paired(runs, base, budget, rng)
                if p is not None:
                    d, plo, phi = p
                    paired = (f"{d.mean():+.1f} [{plo:+.1f}, {phi:+.1f}] | {int(np.sum(d < 0))} / "
                              f"{int(np.sum(d == 0))} / {int(np.sum(d > 0))}")
            paired = paired or " | "
            out.append(f"| {g[0]} | {'defaults' if g[1] == '{}' else g[1]} | {_fmt(m, budget)} "
                       f"[{_fmt(lo, budget)}, {_fmt(hi, budget)}] | {len(conv)}/{len(runs)} | "
                       f"{sum(r['true_ok'] for r in conv)}/{len(conv)} | {cr} | {ob} | "
                       f"{mins:.2f} | {paired} |")
        if base is not None:
            out.append("\n" + bars(groups, base, budget,
                                    None if able is None else
                                    {u[1]: f for u, f in able.items() if u[0] == group}))
    out.append(prior_comparison(results, budget))
    return "\n".join(out)


def _paired(runs: dict, base: dict, budget: int, rng):
    """(differences row minus base on their common units, 95 % bootstrap interval of the
    mean: lo, hi); None without a common unit."""
    units = sorted(set(runs) & set(base))
    d = np.array([score(runs[u], budget) - score(base[u], budget) for u in units])
    if not len(d):
        return None
    b = d[rng.integers(0, len(d), size=(2000, len(d)))].mean(axis=1)
    lo, hi = np.percentile(b, [2.5, 97.5])
    return d, float(lo), float(hi)


def bars(groups: dict, base: dict, budget: int, able: dict | None = None) -> str:
    """Issue 17's bars for the shipped defaults (``base``: unit -> result) in one block
    (``groups``: (label, settings) -> unit -> result): >= 98 % converged, >= 98 % of those
    within tolerance in truth, no ``cannot_reach`` on a unit a peer converged on, and
    fewer strokes than every peer row (every learner not onearm's), the paired 95 %
    interval of the peer minus the defaults above zero. With ``able`` (robot -> whether
    it can make the distance), the first bar again on the units of robots that can.
    """
    rng = np.random.default_rng(1)
    conv = [r for r in base.values() if r["converged"]]
    ok = sum(r["true_ok"] for r in conv)
    peers = {g: v for g, v in groups.items() if LEARNERS.get(g[0], ("?",))[0] != "onearm"}
    peer_conv = {u for v in peers.values() for u, r in v.items() if r["converged"]}
    cr = sum(r["status"] == "cannot_reach" and u in peer_conv for u, r in base.items())
    short = []
    for (lb, st), runs in peers.items():
        p = _paired(runs, base, budget, rng)
        if p is None or p[1] <= 0:
            short.append(lb if st == "{}" else f"{lb} {st}")

    def yes(b):
        return "yes" if b else "NO"

    return (f"bars for {DEFAULTS}: converged {len(conv)}/{len(base)} (>= 98 %: "
            f"{yes(len(conv) >= 0.98 * len(base))}); within tolerance in truth {ok}/"
            f"{len(conv)} (>= 98 %: {yes(conv and ok >= 0.98 * len(conv))}); cannot_reach "
            f"where a peer converged {cr} ({yes(cr == 0)}); fewer strokes than every peer, "
            f"interval above zero: {yes(not short)}"
            + (f" (not against: {', '.join(short)})" if short else "")
            + ("" if able is None else _able_bar(base, able)))


def _able_bar(base: dict, able: dict) -> str:
    """The converged bar again on the units whose robot can make the distance within the
    confirmation rule's centre (``able``: robot -> :func:`able_saved`'s finding; a robot
    with none counts as able)."""
    robots = sorted({u[0] for u in base})

    def n(key):
        return sum(able.get(i, {}).get(key, True) for i in robots)

    no = [i for i in robots if not able.get(i, {}).get("able_centre", True)]
    units = [u for u in base if u[0] not in no]
    conv = sum(base[u]["converged"] for u in units)
    return (f"\nrobots that can make it (a learner converged within tolerance in truth, or "
            f"a grid and bisection search in truth): within tolerance {n('able')} of "
            f"{len(robots)}, within the confirmation rule's centre {n('able_centre')}"
            + (f" (not found on {', '.join(map(str, no))})" if no else "")
            + f"; converged on those within the centre {conv}/{len(units)} (>= 98 %: "
            + ("yes" if units and conv >= 0.98 * len(units) else "NO") + ")")


def prior_comparison(results: list[dict], budget: int) -> str:
    """With and without the prior: per distance and learner (its first candidate's
    settings, or its chosen ones), median strokes from each start and the paired
    difference prior minus each other start; empty without start ``prior``."""
    rng = np.random.default_rng(2)
    out = []
    for group in sorted({r["group"] for r in results if r["start"] == "prior"}):
        starts = [s for s in STARTS if any(r["group"] == group and r["start"] == s
                                           for r in results)]
        others = [s for s in starts if s != "prior"]
        if not others:
            continue
        what = "each robot's limit" if group == "limit" else f"{float(group):g} cm"
        out.append(f"\n**with and without the prior, distance {what}** (strokes; prior "
                   "minus the other start, paired mean [95 % CI], units first / tied / "
                   "behind)\n")
        out.append("| learner | " + " | ".join(f"median from {s}" for s in starts) + " | "
                   + " | ".join(f"prior minus {s}" for s in others) + " |")
        out.append("|---|" + "---|" * (len(starts) + len(others)))
        for lb in STREAMS:
            by = {}
            for st in starts:
                rs = [r for r in results if r["label"] == lb and r["group"] == group
                      and r["start"] == st]
                if lb in LEARNERS and len({json.dumps(r["settings"]) for r in rs}) > 1:
                    rs = [r for r in rs if r["settings"] == LEARNERS[lb][2][0]]
                by[st] = {(r["robot"], r["seed"]): r for r in rs}
            if not by["prior"] or not any(by[s] for s in others):
                continue
            cells = [_fmt(float(np.median([score(r, budget) for r in by[s].values()])), budget)
                     if by[s] else "" for s in starts]
            for s in others:
                p = _paired(by["prior"], by[s], budget, rng)
                cells.append("" if p is None else
                             f"{p[0].mean():+.1f} [{p[1]:+.1f}, {p[2]:+.1f}], "
                             f"{int(np.sum(p[0] < 0))} / {int(np.sum(p[0] == 0))} / "
                             f"{int(np.sum(p[0] > 0))}")
            out.append(f"| {lb} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def plot(results: list[dict], budget: int, path: Path) -> None:
    """Fraction of runs converged against strokes, one panel per start setting (headline
    distance), each learner's row of the table: the settings chosen for it there (its
    first candidate, when it ran several, as in tuning), onearm's tuned row left out (it
    repeats a row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    starts = [s for s in STARTS if any(r["start"] == s for r in results)]
    group = "4" if any(r["group"] == "4" for r in results) else results[0]["group"]
    fig, axes = plt.subplots(1, len(starts), figsize=(5.5 * len(starts), 4.2), squeeze=False)
    t = np.arange(0, budget + 1)
    for ax, start in zip(axes[0], starts):
        for k, label in enumerate(STREAMS):
            rs = [r for r in results if r["label"] == label and r["start"] == start
                  and r["group"] == group]
            settings = {json.dumps(r["settings"], sort_keys=True) for r in rs}
            if not rs or label == TUNED:
                continue
            if len(settings) > 1:  # tuning: each candidate's runs; its first one's drawn
                first = LEARNERS[label][2][0] if LEARNERS[label][2] else {}
                rs = [r for r in rs if r["settings"] == first]
            v = np.array([score(r, budget) for r in rs])
            ax.step(t, [(v <= x).mean() for x in t], where="post", label=label,
                    lw=2.2 if label.startswith("onearm") else 1.2,
                    ls="-" if label.startswith("onearm") else "--",
                    color=plt.cm.tab20(k / max(1, len(STREAMS) - 1)))
        ax.set_title(f"--distance {group}, start: {start}")
        ax.set_xlabel("strokes (confirmations included)")
        ax.set_ylabel("fraction of runs converged")
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, path)


def report(results: list[dict], args, header: list[str], able: dict | None = None) -> None:
    rng = np.random.default_rng(0)
    print("\n".join(header))
    print(table(results, args.budget, rng, able))
    ends = sorted({r["status"] for r in results})
    print("\nhow runs ended: " + ", ".join(
        f"{s} {sum(r['status'] == s for r in results)}" for s in ends))
    plot(results, args.budget, args.figure)
    print(f"figure {args.figure}")


# -- main --------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heldout-seed", type=int, help="the sealed robots' seed (no default: "
                    "write it in BENCHMARKS.md before the final run)")
    ap.add_argument("--tuning-only", action="store_true", help="development: every "
                    "candidate on the tuning robots, no held-out robot")
    ap.add_argument("--robots", type=int, default=100, help="held-out robots at --distance 4")
    ap.add_argument("--robots-other", type=int, default=30,
                    help="held-out robots at each other distance")
    ap.add_argument("--tune-robots", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=1, help="learner seeds per robot")
    ap.add_argument("--candidates", type=int, default=4,
                    help="candidate settings per tuned learner (the first is its default)")
    ap.add_argument("--distances", nargs="+", default=["4", "2", "6", "limit"],
                    help="cm, or 'limit' (--limit-fraction of each robot's best)")
    ap.add_argument("--limit-fraction", type=float, default=0.9)
    ap.add_argument("--starts", nargs="+", default=["nothing", "user"], choices=STARTS)
    ap.add_argument("--prior", type=Path, help="the prior network of bench/prior.py (start "
                    "'prior')")
    ap.add_argument("--learners", nargs="*", help="only learners whose label contains one "
                    "of these")
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--tolerance", type=float, default=0.5, help="cm")
    ap.add_argument("--heading-tol", type=float, default=5.0, help="degrees")
    ap.add_argument("--grid-step", type=float, default=10.0, help="degrees, for 'limit'")
    ap.add_argument("--workers", type=int, default=2, help="local processes")
    ap.add_argument("--ray", metavar="ADDRESS", help="run the jobs as Ray tasks (auto, "
                    "local, HOST:PORT), as onearm sweep --ray; every node needs onearm and "
                    "this checkout at the same path")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "stroke_benchmark.png")
    ap.add_argument("--json", type=Path, help="the results file (JSON lines): each job's "
                    "result is appended as it finishes; when it exists, only the jobs not "
                    "yet in it run (the same code only)")
    ap.add_argument("--resume", type=Path, metavar="FILE", help="continue the run saved in "
                    "FILE (as --json FILE, but FILE must exist)")
    ap.add_argument("--allow-dirty", action="store_true", help="allow a --heldout-seed run "
                    "from a tree with uncommitted changes (tests only)")
    ap.add_argument("--plan", action="store_true", help="run nothing: the jobs, how many "
                    "are done in --json/--resume FILE, and the CPU time of the rest from "
                    "the per-job times measured in it and in --costs files")
    ap.add_argument("--costs", type=Path, nargs="+", default=[], metavar="FILE",
                    help="results files whose per-job CPU times --plan uses")
    ap.add_argument("--calibrate", action="store_true", help="with --plan: first measure "
                    "one job per learner and start on the first tuning robot (not saved)")
    ap.add_argument("--merge", type=Path, nargs="+", metavar="JSON",
                    help="run nothing: the table and figure of saved results (one code)")
    ap.add_argument("--compare", type=Path, nargs=2, metavar="JSON", help="run nothing: "
                    "whether two saved runs hold the same jobs with the same results (every "
                    "field but the times), e.g. a local run and its --ray run")
    ap.add_argument("--landscape", type=int, metavar="N", help="run nothing else: the dx "
                    "map over the servo box of the first N tuning robots")
    args = ap.parse_args(argv)
    if args.landscape:
        landscape(args.landscape)
        return 0
    if args.compare:
        same, line = _benchjobs.compare(*args.compare)
        print(line)
        return 0 if same else 1
    if args.merge:
        ident, lines, argvs = _benchjobs.load_merged(args.merge)
        phase = "final" if any(ln["phase"] == "final" for ln in lines) else "tuning"
        results = [ln["result"] for ln in lines if ln["phase"] == phase]
        budgets = {json.loads(ln["key"])["budget"] for ln in lines}
        if len(budgets) != 1:
            ap.error(f"the files hold runs of budgets {sorted(budgets)}: merge one budget")
        args.budget = budgets.pop()
        able_found = able_saved(results, args, None, _benchjobs.able_lines(args.merge),
                                search=False)
        report(results, args, ["merged runs:"] + argvs
               + [f"code: {_benchjobs.describe(ident)}",
                  "held-out robots (final)" if phase == "final" else
                  "DEVELOPMENT: tuning robots only; every candidate shown"], able_found)
        return 0
    for d in args.distances:
        try:
            ok = d == "limit" or float(d) > 0
        except ValueError:
            ok = False
        if not ok:
            ap.error(f"--distances {d!r} is not a distance: give cm > 0, or 'limit'")
    if args.budget < 1 or args.seeds < 1 or args.candidates < 1:
        ap.error("--budget, --seeds and --candidates must be whole numbers >= 1")
    if args.heldout_seed is not None and args.heldout_seed < 0:
        ap.error(f"--heldout-seed {args.heldout_seed} is invalid: give a whole number >= 0")
    if args.tuning_only == (args.heldout_seed is not None) and not (
            args.plan and not args.tuning_only):
        ap.error("give --heldout-seed S (the final run, on sealed robots) or --tuning-only "
                 "(development, tuning robots only), one of them")
    if "prior" in args.starts and not (args.prior and args.prior.exists()):
        ap.error(f"start 'prior' needs --prior FILE (made by bench/prior.py); got {args.prior}")
    if args.resume and args.json and args.resume != args.json:
        ap.error(f"--resume {args.resume} and --json {args.json} differ: give one file")
    if args.resume and not args.resume.exists():
        ap.error(f"--resume {args.resume}: no such results file; start the run with --json "
                 "FILE")
    if args.learners:
        for lb in [lb for lb in LEARNERS if not any(s in lb for s in args.learners)]:
            del LEARNERS[lb]
    argv_used = sys.argv[1:] if argv is None else list(argv)
    ident = _benchjobs.identity(ROOT, args.prior)  # as every job hashes it (common_of)
    path = args.resume or args.json
    if args.plan:
        return _plan(args, ident, path)
    if args.heldout_seed is not None and not path:
        ap.error("a held-out run saves its results as they finish: give --json FILE (and "
                 "--resume FILE to continue it in a later session)")
    if args.heldout_seed is not None and not ident["clean"] and not args.allow_dirty:
        ap.error(f"the tree is not clean ({_benchjobs.describe(ident)}): commit before the "
                 "held-out run, so its results name the code they come from")
    store = _benchjobs.Results(path, ident, argv_used) if path else None
    t0 = time.perf_counter()
    tune_ids = tuning(args.tune_robots)
    header = [f"command: python bench/stroke_benchmark.py {' '.join(argv_used)}",
              f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
              f"{platform.python_version()}, "
              + (f"Ray {args.ray}" if args.ray else f"{args.workers} workers"),
              f"code: {_benchjobs.describe(ident)}",
              f"tuning robots {tune_ids[0]}..{tune_ids[-1]} ({len(tune_ids)}), {args.seeds} "
              f"seed(s), budget {args.budget}, tolerance {args.tolerance:g} cm, heading "
              f"{args.heading_tol:g} deg, candidate settings per learner: "
              + ", ".join(f"{lb} {len(LEARNERS[lb][2][:args.candidates])}" for lb in LEARNERS)]
    try:
        results = run_all(tuning_jobs(args, tune_ids), args, "tuning", store)
        if args.tuning_only:
            final = results
            header.append("DEVELOPMENT: tuning robots only; every candidate shown")
        else:
            chosen = choose(results, args)
            header.append("chosen settings: " + "; ".join(
                f"{lb} ({st}): {json.dumps(c)}" for (lb, st), c in chosen.items() if c))
            final = []
            for dist in args.distances:
                n = args.robots if dist == "4" else args.robots_other
                ids = held_out(args.heldout_seed, n)
                lim = limits_saved(ids, args, store) if dist == "limit" else None
                final += run_all(final_jobs(args, ids, dist, chosen, lim), args, "final",
                                 store)
            header.append(f"held-out robots: seed {args.heldout_seed}")
        able_found = able_saved(final, args, store)
    except KeyboardInterrupt:
        if store is not None:
            print(f"stopped: {sum(1 for _ in store.done)} job results are saved in "
                  f"{store.path}; run the same command again (or --resume {store.path}) "
                  "to do the rest", file=sys.stderr)
        return 130
    header.append(f"wall time {time.perf_counter() - t0:.0f} s")
    report(final, args, header, able_found)
    return 0


def common_of(args) -> dict:
    return dict(budget=args.budget, tol=args.tolerance, heading_tol=args.heading_tol,
                prior=str(args.prior) if args.prior else None)


def jobs_for(args, ids, dist, choice, group=None) -> list[dict]:
    """One job per start x learner x chosen setting x robot x seed."""
    return [dict(common_of(args), label=lb, settings=s, robot=i, seed=sd, start=st,
                 distance=float(dist), group=group or f"{float(dist):g}")
            for st in args.starts for lb in LEARNERS for s in choice(lb, st)
            for i in ids for sd in range(args.seeds)
            if st == "prior" or LEARNERS[lb][0] != "prior_curve"]


def tuning_jobs(args, tune_ids) -> list[dict]:
    """Every learner's first ``--candidates`` settings on the tuning robots, at the first
    distance (4 cm when it is ``limit``)."""
    dist = float(args.distances[0]) if args.distances[0] != "limit" else 4.0
    return jobs_for(args, tune_ids, dist, lambda lb, st: LEARNERS[lb][2][:args.candidates])


def choose(results: list[dict], args) -> dict[tuple[str, str], dict]:
    """(learner, start) -> its candidate of fewest mean strokes on the tuning robots."""
    chosen = {}
    for st in args.starts:
        for lb in LEARNERS:
            cands = LEARNERS[lb][2][:args.candidates]
            scores = [[score(r, args.budget) for r in results if r["label"] == lb
                       and r["start"] == st and r["settings"] == c] for c in cands]
            means = [np.mean(v) if v else np.inf for v in scores]  # none: not run
            chosen[lb, st] = cands[int(np.argmin(means))]
    return chosen


def final_jobs(args, ids, dist, chosen, lim) -> list[dict]:
    """The held-out jobs of one distance (``limit``: ``lim`` robot -> its best, cm)."""
    if dist != "limit":
        return jobs_for(args, ids, dist, lambda lb, st: [chosen[lb, st]])
    js = []
    for i in ids:
        js += jobs_for(args, [i], round(args.limit_fraction * lim[i], 2),
                       lambda lb, st: [chosen[lb, st]], group="limit")
    return js


def limits_saved(ids, args, store) -> dict[int, float]:
    """:func:`limits` of ``ids``, those in ``store`` read, the rest computed and saved."""
    have = store.limits if store is not None else {}
    todo = [i for i in ids if i not in have]
    if todo:
        t0 = time.perf_counter()
        got = limits(todo, args)
        each = (time.perf_counter() - t0) * max(1, args.workers) / len(todo)  # CPU s, about
        for i in todo:
            if store is not None:
                store.add_limit(i, got[i], each)
        have = {**have, **got}
    return {i: have[i] for i in ids}


def _plan(args, ident, path) -> int:
    """Print the plan of the run ``args`` asks for (see ``--plan``)."""
    store = _benchjobs.read_lines(path) if path else []
    for ln in store:
        if "identity" in ln:
            _benchjobs.refuse_other(f"the results in {path}", ln["identity"], ident)
    done = {ln["key"]: ln["result"] for ln in store if ln["kind"] == "result"}
    lim_saved = {int(ln["robot"]): ln for ln in store if ln["kind"] == "limit"}
    measured = list(done.values())
    for p in args.costs:
        measured += [ln["result"] for ln in _benchjobs.read_lines(p) if ln["kind"] == "result"]
    if args.calibrate:
        cal = [j for j in tuning_jobs(args, tuning(1)) if j["seed"] == 0]
        firsts = {(j["label"], j["start"]): j for j in reversed(cal)}  # first candidate
        measured += run_all(list(firsts.values()), args, "calibration")
    tune_ids = tuning(args.tune_robots)
    tune = tuning_jobs(args, tune_ids)
    phases = [("tuning", tune)]
    extra = []
    if not args.tuning_only:
        tuned = [done.get(_benchjobs.job_key("tuning", j)) for j in tune]
        chosen = (choose([r for r in tuned if r], args) if all(tuned) else
                  {(lb, st): LEARNERS[lb][2][0] for lb in LEARNERS for st in args.starts})
        final = []
        for dist in args.distances:
            n = args.robots if dist == "4" else args.robots_other
            ids = (held_out(args.heldout_seed, n) if args.heldout_seed is not None
                   else [-1 - k for k in range(n)])  # a size only: no held-out robot named
            lim = {i: lim_saved[i]["dx_cm"] if i in lim_saved else 0.0 for i in ids}
            if dist == "limit":
                costs = [ln["cpu_s"] for ln in lim_saved.values()]
                extra.append(("limit grids (each robot's best stroke) to compute",
                              sum(i not in lim_saved for i in ids),
                              float(np.mean(costs)) if costs else None))
            final += final_jobs(args, ids, dist, chosen, lim)
        phases.append(("final", final))
    print(f"plan of: python bench/stroke_benchmark.py {' '.join(sys.argv[1:])}")
    print(f"code: {_benchjobs.describe(ident)}; {len(measured)} measured job times")
    print(_benchjobs.plan(phases, done, same_run, measured, args.workers, extra))
    return 0


if __name__ == "__main__":
    sys.exit(main())
