"""The job machinery of ``bench/stroke_benchmark.py``: code identity, an append-only
results file, resumable runs (local processes or Ray), merging saved runs, and the plan
of a run with its estimated CPU time.

**Code identity.** :func:`identity` names the code a result came from: the git commit,
whether the tree was clean (no change to a tracked file, no untracked file among the
hashed ones), ``code``: a SHA-256 (first 16 hex digits) of every file that decides
results (``src/onearm/**``, the bench files in :data:`HASHED`, the prior network file
when one is used), and ``env``: Python's and the numerical packages' versions. Results
of one run must agree on ``code`` and ``env``; the commit may differ (a commit that
changes only documentation changes no result).

**Results file** (JSON lines, UTF-8): one line per finished job, written whole, flushed
and fsync'd as the job finishes. Kinds: ``run`` (one per invocation: its argv and
identity), ``result`` (``key``, ``phase``, ``identity``, ``result``), ``limit`` (a
robot's best true dx, for the ``limit`` distance) and ``able`` (whether a robot can make
a distance at all, :func:`stroke_benchmark.able`). A last line without its newline (the
process was killed while writing) is not counted, and is cut off before the next append.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import subprocess
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Files outside ``src/onearm`` that decide results (paths from the checkout's root).
HASHED = ("bench/stroke_benchmark.py", "bench/prior.py", "bench/crawl_learning.py",
          "bench/_benchjobs.py")
CODE_DIR = "src/onearm"
#: Packages whose version decides results.
PACKAGES = ("numpy", "scipy", "mujoco", "cma", "optuna", "bayesian-optimization")
#: Result fields that are measurements of the machine, not of the learner.
TIMES = ("wall_s", "cpu_s")


class RefusedResults(SystemExit):
    """Results from other code, or a file that is not a results file: one line."""


# -- code identity -----------------------------------------------------------------------
def code_files(root: Path = ROOT) -> list[Path]:
    """Every file that decides results, sorted: ``src/onearm/**`` (no caches) and
    :data:`HASHED`."""
    files = [p for p in (root / CODE_DIR).rglob("*") if p.is_file()
             and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".pyo")]
    files += [root / h for h in HASHED if (root / h).is_file()]
    return sorted(files)


def code_hash(root: Path = ROOT, prior: str | Path | None = None) -> str:
    """SHA-256 (16 hex digits) of the paths and bytes of :func:`code_files` and of the
    prior network file's bytes (its path does not count)."""
    h = hashlib.sha256()
    for p in code_files(root):
        h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    if prior is not None:
        h.update(b"prior\0" + Path(prior).read_bytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=8)
def worker_code(prior: str | None) -> str:
    """:func:`code_hash` of the checkout this process runs (once per process): each
    result carries it, so a worker (a Ray node) of other code is caught."""
    return code_hash(ROOT, prior)


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                             text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_state(root: Path = ROOT) -> tuple[str, bool]:
    """(commit, clean): clean when no tracked file differs from the commit and no
    untracked file lies among the hashed ones; ("unknown", False) outside a checkout."""
    head = _git(root, "rev-parse", "HEAD")
    tracked = _git(root, "status", "--porcelain", "--untracked-files=no")
    untracked = _git(root, "status", "--porcelain", "--untracked-files=all", "--",
                     CODE_DIR, *HASHED)
    if head is None or tracked is None or untracked is None:
        return "unknown", False
    return head.strip(), not tracked.strip() and not untracked.strip()


def environment() -> str:
    import platform

    vs = []
    for name in PACKAGES:
        try:
            vs.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            vs.append(f"{name} -")
    return f"python {platform.python_version()}, " + ", ".join(vs)


def identity(root: Path = ROOT, prior: str | Path | None = None) -> dict:
    commit, clean = git_state(root)
    return {"commit": commit, "clean": clean, "code": code_hash(root, prior),
            "env": environment()}


def describe(ident: dict) -> str:
    return (f"commit {ident['commit'][:10]}{'' if ident['clean'] else ' (dirty)'}, "
            f"code {ident['code']}, {ident['env']}")


def same_code(a: dict, b: dict) -> bool:
    return a["code"] == b["code"] and a["env"] == b["env"]


def refuse_other(what: str, theirs: dict, ours: dict) -> None:
    """Refuse, in one line naming both identities, unless they are the same code."""
    if not same_code(theirs, ours):
        raise RefusedResults(f"{what} come from other code ({describe(theirs)}) than this "
                             f"run ({describe(ours)}): a run spans sessions only on "
                             "unchanged code; give a new results file")


# -- the results file --------------------------------------------------------------------
def job_key(phase: str, job: dict) -> str:
    """What identifies one job's result (its identity and times aside)."""
    fields = {k: job[k] for k in ("label", "settings", "robot", "seed", "start", "distance",
                                  "group", "budget", "tol", "heading_tol")}
    return json.dumps({"phase": phase, **fields}, sort_keys=True)


class Results:
    """The append-only results file at ``path`` (made if missing), of code ``ident``.

    Opening it reads every whole line; a result or run line of other code is refused
    (:func:`refuse_other`). ``done`` maps job keys to results; ``limits`` robot -> cm;
    ``able`` (group, robot) -> the ``able`` line."""

    def __init__(self, path: Path, ident: dict, argv: list[str]):
        self.path, self.ident = Path(path), ident
        self.done: dict[str, dict] = {}
        self.limits: dict[int, float] = {}
        self.able: dict[tuple[str, int], dict] = {}
        self.costs: dict[str, float] = {}
        for line in read_lines(self.path, cut=True):
            if "identity" in line:
                refuse_other(f"the results in {self.path}", line["identity"], ident)
            self._take(line)
        self.append({"kind": "run", "argv": argv, "identity": ident,
                     "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})

    def _take(self, line: dict) -> None:
        if line.get("kind") == "result":
            self.done[line["key"]] = line["result"]
        elif line.get("kind") == "limit":
            self.limits[int(line["robot"])] = float(line["dx_cm"])
            self.costs[f"limit {line['robot']}"] = float(line.get("cpu_s", 0.0))
        elif line.get("kind") == "able":
            self.able[str(line["group"]), int(line["robot"])] = line

    def append(self, line: dict) -> None:
        """Write ``line`` whole, flushed and fsync'd."""
        data = (json.dumps(line, allow_nan=True) + "\n").encode()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "ab") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        self._take(line)

    def add_result(self, key: str, phase: str, result: dict) -> None:
        self.append({"kind": "result", "phase": phase, "key": key, "identity": self.ident,
                     "result": result})

    def add_limit(self, robot: int, dx_cm: float, cpu_s: float) -> None:
        self.append({"kind": "limit", "robot": int(robot), "dx_cm": float(dx_cm),
                     "cpu_s": float(cpu_s), "identity": self.ident})


    def add_able(self, found: dict) -> None:
        """Save one :func:`stroke_benchmark.able` finding (group, robot, able, ...)."""
        self.append({"kind": "able", **found, "identity": self.ident})


def able_lines(paths: Iterable[Path]) -> dict[tuple[str, int], dict]:
    """(group, robot) -> the ``able`` line, from saved results files."""
    return {(str(ln["group"]), int(ln["robot"])): ln for p in paths for ln in read_lines(p)
            if ln.get("kind") == "able"}


def read_lines(path: Path, cut: bool = False) -> list[dict]:
    """Every whole line of the results file ``path`` ([] when it does not exist). A
    last line without its newline is dropped (and, with ``cut``, cut off the file)."""
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end == 0 and data.strip():  # no whole line at all: not a file this tool began
        raise RefusedResults(f"{path} has no results line of bench/stroke_benchmark.py (a "
                             "file of another tool, or of its version before 2026-12-17?): "
                             "give a file it wrote (--json), or a new file name")
    if cut and end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
            f.flush()
            os.fsync(f.fileno())
    out = []
    for n, raw in enumerate(data[:end].splitlines(), 1):
        if not raw.strip():
            continue
        try:
            line = json.loads(raw)
        except json.JSONDecodeError:
            line = None
        if not isinstance(line, dict) or "kind" not in line:
            raise RefusedResults(f"{path} line {n} is not a results line of "
                                 "bench/stroke_benchmark.py: give a file it wrote (--json)")
        out.append(line)
    return out


def load_merged(paths: Iterable[Path]) -> tuple[dict, list[dict], list[str]]:
    """(identity, result lines, argv of each run) of saved results files, which must
    all be of one code; the same job twice must have the same result."""
    ident, lines, argvs, seen = None, [], [], {}
    for p in paths:
        got = read_lines(p)
        if not got:
            raise RefusedResults(f"{p} holds no results (missing or empty): give a file "
                                 "bench/stroke_benchmark.py --json wrote")
        for line in got:
            if "identity" not in line:
                continue
            if ident is None:
                ident, first = line["identity"], p
            elif not same_code(line["identity"], ident):
                raise RefusedResults(f"{p} comes from other code ({describe(line['identity'])})"
                                     f" than {first} ({describe(ident)}): merge only "
                                     "results of one code")
            if line["kind"] == "run":
                argvs.append(f"{p}: {' '.join(line['argv'])}")
            elif line["kind"] == "result":
                old = seen.get(line["key"])
                if old is None:
                    seen[line["key"]] = line
                    lines.append(line)
                elif strip_times(old["result"]) != strip_times(line["result"]):
                    raise RefusedResults(f"{p}: job {line['key']} has a result that differs "
                                         "from the one already read: these runs disagree")
    return ident, lines, argvs


def strip_times(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in TIMES}


def compare(a: Path, b: Path) -> tuple[bool, str]:
    """Whether two results files hold the same jobs with the same results (times
    aside), and a line saying so or naming the first difference."""
    def results(p):
        return {ln["key"]: strip_times(ln["result"]) for ln in read_lines(p)
                if ln["kind"] == "result"}

    ra, rb = results(a), results(b)
    if set(ra) != set(rb):
        only = sorted(set(ra) ^ set(rb))[0]
        return False, (f"different jobs: {len(ra)} in {a}, {len(rb)} in {b}; e.g. {only} "
                       "is in one only")
    for k in sorted(ra):
        if json.dumps(ra[k], sort_keys=True) != json.dumps(rb[k], sort_keys=True):
            diff = sorted(f for f in set(ra[k]) | set(rb[k]) if ra[k].get(f) != rb[k].get(f))
            return False, f"job {k} differs in {', '.join(diff)}"
    return True, f"identical: {len(ra)} results, every field but {' and '.join(TIMES)}"


# -- running jobs ------------------------------------------------------------------------
def run_jobs(jobs: list[dict], phase: str, fn: Callable[[dict], dict], store: Results | None,
             workers: int, ray_address: str | None, same: Callable[[dict], str],
             connect_ray: Callable[[str], object] | None = None) -> list[dict]:
    """Every job's result, in the order of ``jobs``: those already in ``store`` are read,
    the rest run (jobs of one ``same(job)`` value run once and share the result, relabelled)
    and each saved to ``store`` as it finishes."""
    keys = [job_key(phase, j) for j in jobs]
    todo: dict[str, list[int]] = {}
    done = store.done if store is not None else {}
    new: dict[str, dict] = {}
    for n, (k, j) in enumerate(zip(keys, jobs)):
        if k not in done:
            todo.setdefault(same(j), []).append(n)

    def finished(idx: list[int], r: dict) -> None:
        if store is not None and r.get("code", store.ident["code"]) != store.ident["code"]:
            raise RefusedResults(f"a worker ran other code (code {r['code']}) than this run "
                                 f"({describe(store.ident)}): every node needs this checkout "
                                 "at the same path, unchanged")
        for n in idx:
            rn = {**r, "label": jobs[n]["label"], "settings": jobs[n]["settings"]}
            new[keys[n]] = rn
            if store is not None:
                store.add_result(keys[n], phase, rn)

    first = {s: jobs[idx[0]] for s, idx in todo.items()}
    if not todo:
        pass
    elif ray_address:
        ray = connect_ray(ray_address)
        remote = ray.remote(fn)
        refs = {remote.remote(j): s for s, j in first.items()}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                finished(todo[refs[ref]], ray.get(ref))
    elif workers <= 1:
        for s, j in first.items():
            finished(todo[s], fn(j))
    else:
        pool = ProcessPoolExecutor(workers)
        try:
            futs = {pool.submit(fn, j): s for s, j in first.items()}
            pending = set(futs)
            while pending:
                ready, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in ready:
                    finished(todo[futs[f]], f.result())
        finally:  # stopped (Ctrl-C, an error): the jobs not started are dropped, not run
            pool.shutdown(wait=True, cancel_futures=True)
    return [done[k] if k in done else new[k] for k in keys]


# -- the plan ----------------------------------------------------------------------------
def plan(phases: list[tuple[str, list[dict]]], store_done: dict[str, dict],
         same: Callable[[dict], str], measured: list[dict], workers: int,
         extra: list[tuple[str, int, float | None]] = ()) -> str:
    """The jobs of each phase by learner and start, how many are done, and the CPU time
    of the rest: each job at the mean ``cpu_s`` measured for its learner and start in
    ``measured`` (else for its learner, else every job's mean, flagged). ``extra``:
    further work, (what, count, CPU s each or None)."""
    import numpy as np

    by_ls: dict[tuple[str, str], list[float]] = {}
    by_l: dict[str, list[float]] = {}
    for r in measured:
        if "cpu_s" in r:
            by_ls.setdefault((r["label"], r["start"]), []).append(r["cpu_s"])
            by_l.setdefault(r["label"], []).append(r["cpu_s"])
    every = [c for v in by_l.values() for c in v]

    def cost(label, start):
        v = by_ls.get((label, start)) or by_l.get(label)
        if v:
            return float(np.mean(v)), ""
        return (float(np.mean(every)) if every else float("nan")), " (not measured)"

    out, total, n_all, n_done = [], 0.0, 0, 0
    for phase, jobs in phases:
        rows: dict[tuple[str, str], list[int]] = {}
        seen: set[str] = set()
        for j in jobs:
            k = job_key(phase, j)
            row = rows.setdefault((j["label"], j["start"]), [0, 0, 0])
            row[0] += 1
            if k in store_done:
                row[1] += 1
            elif (phase, same(j)) not in seen:  # one computation for relabelled twins
                row[2] += 1
                seen.add((phase, same(j)))
        out.append(f"\n{phase} jobs (learner x settings x robot x seed, by start):")
        out.append("| learner | start | jobs | done | to run | CPU s per job | CPU h to run |")
        out.append("|---|---|---|---|---|---|---|")
        for (lb, st), (n, d, t) in rows.items():
            c, flag = cost(lb, st)
            out.append(f"| {lb} | {st} | {n} | {d} | {t} | {c:.1f}{flag} | {t * c / 3600:.2f} |")
            total += t * c
            n_all, n_done = n_all + n, n_done + d
    for what, n, each in extra:
        if each is None:
            out.append(f"\n{what}: {n} (not measured)")
        else:
            out.append(f"\n{what}: {n} x {each:.1f} CPU s = {n * each / 3600:.2f} CPU h")
            total += n * each
    out.append(f"\n{n_done} of {n_all} jobs done; to run: {total / 3600:.2f} CPU h, "
               f"{total / 3600 / max(1, workers):.2f} h on {max(1, workers)} worker(s) "
               "(each job alone on a core)")
    return "\n".join(out)
