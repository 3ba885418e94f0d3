"""The root search's edge (docs/learning.md, "The box's edge"), measured on tuning robots
only: onearm's defaults at 2 cm, 6 cm and the limit (0.9 of each robot's farthest stroke
within 5 deg), from nothing, the user's stroke and the prior, scored as
``bench/stroke_benchmark.py`` scores (its ``job``: strokes until converged under the one
confirmation rule, success in truth over 10 replays), for the code of any checkout:

    .venv/bin/python bench/root_edge.py --code /path/to/checkout-before --out before.jsonl
    .venv/bin/python bench/root_edge.py --out after.jsonl        # this checkout
    .venv/bin/python bench/root_edge.py --compare before.jsonl after.jsonl

``--code DIR`` runs DIR's ``src/onearm`` and bench files (a ``git worktree`` of an earlier
commit), so a change is measured against the code before it on the same robots; the
tuning robots are ``stroke_benchmark.TUNE_BASE + k`` (no held-out robot is touched).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

GROUPS = ("2", "6", "limit")
STARTS = ("nothing", "user", "prior")


def _code(root: Path):
    sys.path.insert(0, str(root / "src"))
    sys.path.insert(0, str(root / "bench"))
    import crawl_learning
    import stroke_benchmark

    return stroke_benchmark, crawl_learning


def run(root: Path, out: Path, n: int, workers: int) -> None:
    sb, cl = _code(root)
    ids = [sb.TUNE_BASE + k for k in range(n)]
    prior = str(root / "bench" / "results" / "stroke_prior.json")
    with ProcessPoolExecutor(workers) as pool:
        best = cl.grid_best(ids, 10.0, 5.0, pool)
        jobs = [dict(budget=100, tol=0.5, heading_tol=5.0, prior=prior, label=sb.DEFAULTS,
                     settings={}, robot=i, seed=0, start=st, distance=d, group=g)
                for i in ids
                for g, d in zip(GROUPS, (2.0, 6.0, round(0.9 * best[i]["dx_cm"], 2)))
                for st in STARTS]
        tmp = out.with_name(out.name + ".tmp")
        with open(tmp, "w") as f:
            for r in pool.map(sb.job, jobs):
                f.write(json.dumps(r) + "\n")
        tmp.replace(out)


def compare(a: Path, b: Path) -> None:
    def load(p):
        return {(r["robot"], r["group"], r["start"]): r
                for r in map(json.loads, p.read_text().splitlines())}

    A, B = load(a), load(b)
    score = lambda r: r["strokes"] if r["converged"] and r["true_ok"] else 101  # noqa: E731
    print(f"| distance | start | robots | {a.name}: median strokes, converged in truth | "
          f"{b.name}: median strokes, converged in truth | robots whose score changed |")
    print("|---|---|---|---|---|---|")
    for g in GROUPS:
        for st in STARTS:
            ks = sorted(k for k in A if k[1:] == (g, st) and k in B)
            if not ks:
                continue
            sa, sb_ = [score(A[k]) for k in ks], [score(B[k]) for k in ks]
            fmt = lambda v: ">100" if v > 100 else f"{v:g}"  # noqa: E731
            print(f"| {g} | {st} | {len(ks)} | {fmt(np.median(sa))}, {sum(v <= 100 for v in sa)} "
                  f"| {fmt(np.median(sb_))}, {sum(v <= 100 for v in sb_)} "
                  f"| {sum(x != y for x, y in zip(sa, sb_))} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--code", type=Path, default=Path(__file__).resolve().parents[1],
                    help="the checkout whose code runs (default: this one)")
    ap.add_argument("--out", type=Path, help="the results file (JSON lines)")
    ap.add_argument("--robots", type=int, default=24, help="tuning robots")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--compare", type=Path, nargs=2, metavar="JSONL")
    args = ap.parse_args(argv)
    if args.compare:
        compare(*args.compare)
        return 0
    if args.out is None:
        ap.error("give --out FILE (or --compare A B)")
    if not (args.code / "src" / "onearm").is_dir():
        ap.error(f"--code {args.code} is not an onearm checkout: give the folder holding "
                 "src/onearm")
    run(args.code.resolve(), args.out, args.robots, args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
