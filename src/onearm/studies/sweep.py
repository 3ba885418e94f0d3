"""``onearm sweep``: many runs over a grid of settings, one results table.

A sweep is the cartesian product of *axes* (robot, task, optimizer, schedule, decay,
hidden, lr, tolerance, seed), each given as a list or a range, with every other
:class:`~onearm.config.RunConfig` field fixed. Its output folder holds::

    manifest.json            the grid and how it is cut into chunks (written first)
    parts/part-000012.parquet one finished chunk's rows, written atomically (temp+rename)
    results.parquet          every row, merged, once the whole sweep is done

Interrupted (even by kill -9), a sweep keeps every finished chunk; run again with the
same output it does only the rest. A different grid into the same folder is refused.
:func:`read_results` merges the parts of a finished or unfinished sweep.

Runs of the kinematic robot on the target-angles task are trained many at a time by
:mod:`onearm.studies.batched` (bit-identical to ``learn.train``); every other run (other robots or
tasks, the ``lm`` optimizer, or ``--engine serial``) goes through ``learn.train`` itself
in a temporary run directory. Chunks run in parallel processes, or as Ray tasks with
``--ray ADDRESS``.

Range syntax: ``1:40`` every whole number from 1 to 40; ``0.1:1.0:10`` ten evenly spaced
values from 0.1 to 1.0; ``0.1,0.2,0.5`` a list. ``--seeds 100`` means seeds 0 to 99.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from onearm.errors import BadInput

FORMAT = "onearm-sweep/1"
MANIFEST = "manifest.json"
PARTS = "parts"
RESULTS = "results.parquet"

#: Axes of the grid, in the order runs are numbered (the last varies fastest).
AXES = ("robot", "task", "optimizer", "schedule", "decay", "hidden", "lr", "seed", "tolerance")
INT_AXES = ("hidden", "seed")
FLOAT_AXES = ("decay", "lr", "tolerance")
STR_AXES = ("robot", "task", "optimizer", "schedule")
#: Axes that share one batched group (everything but lr, seed and tolerance).
GROUP_AXES = ("robot", "task", "optimizer", "schedule", "decay", "hidden")

DEFAULT_BATCH_TRAJECTORIES = 1000
DEFAULT_SERIAL_RUNS = 16

COLUMNS: list[tuple[str, str]] = [
    ("run", "int64"), ("chunk", "int64"), ("engine", "string"),
    ("robot", "string"), ("task", "string"), ("optimizer", "string"),
    ("schedule", "string"), ("decay", "float64"), ("hidden", "int64"), ("lr", "float64"),
    ("seed", "int64"), ("tolerance", "float64"), ("momentum", "float64"),
    ("step_every", "int64"), ("max_generations", "int64"), ("angle_range", "string"),
    ("target1_deg", "float64"), ("target2_deg", "float64"), ("input", "float64"),
    ("status", "string"), ("converged", "bool"), ("generations", "int64"),
    ("trials", "int64"), ("error1", "float64"), ("error2", "float64"),
    ("angle1_deg", "float64"), ("angle2_deg", "float64"), ("max_abs_error", "float64"),
    ("sign_changes", "int64"), ("overshoot", "float64"), ("rises", "int64"),
    ("time_s", "float64"),
]
"""The results table. ``error1``/``error2`` are the final errors in the task's units
(degrees for ``target``); ``sign_changes`` counts generations at which an error changed
sign (the servo overshot the target), ``overshoot`` is the largest |error| on the far side
of the target, ``rises`` counts generations at which the largest |error| grew. Batched
runs' ``time_s`` is their chunk's wall time shared equally among its runs."""


# -- parsing axes --------------------------------------------------------------------------
def _fmt_example(name: str) -> str:
    return {"hidden": "--hidden 1:40", "seed": "--seeds 100", "lr": "--lr 0.1:1.0:10",
            "tolerance": "--tolerance 1,5", "decay": "--decay 0.01,0.05"}.get(
        name, f"--{name} gd,adam" if name == "optimizer" else f"--{name} A,B")


def _scalar(name: str, text: Any) -> Any:
    if name in STR_AXES:
        if not isinstance(text, str) or not text.strip():
            raise BadInput(f"sweep: {name} value {text!r} is invalid: give names, e.g. "
                           f"{_fmt_example(name)}")
        return text.strip()
    try:
        v = float(text) if not isinstance(text, bool) else None
    except (TypeError, ValueError):
        v = None
    if v is None or not math.isfinite(v):
        raise BadInput(f"sweep: {name} value {text!r} is not a number: give e.g. "
                       f"{_fmt_example(name)}")
    if name in INT_AXES:
        if v != int(v):
            raise BadInput(f"sweep: {name} value {text!r} is not a whole number: give e.g. "
                           f"{_fmt_example(name)}")
        return int(v)
    return v


def parse_axis(name: str, value: Any) -> list:
    """Values of one axis from a CLI string or a TOML value (list, range string, scalar)."""
    if isinstance(value, (list, tuple)):
        out = [v for item in value for v in parse_axis(name, item)]
    elif isinstance(value, str) and ":" in value and name not in STR_AXES:
        out = _parse_range(name, value)
    elif isinstance(value, str) and "," in value:
        out = [_scalar(name, t) for t in value.split(",") if t.strip()]
    else:
        out = [_scalar(name, value)]
    if not out:
        raise BadInput(f"sweep: {name} {value!r} has no values: give e.g. {_fmt_example(name)}")
    if len(set(out)) != len(out):
        raise BadInput(f"sweep: {name} {value!r} repeats a value: give each value once")
    return out


def _parse_range(name: str, text: str) -> list:
    parts = text.split(":")
    if len(parts) == 2 and name in INT_AXES:
        a, b = (_scalar(name, p) for p in parts)
        if b < a:
            raise BadInput(f"sweep: {name} range {text!r} is empty: give A:B with A <= B")
        return list(range(a, b + 1))
    if len(parts) != 3:
        raise BadInput(f"sweep: {name} range {text!r} is invalid: give A:B:N for N evenly "
                       f"spaced values from A to B, e.g. {_fmt_example(name)}")
    a, b = float(_scalar("lr", parts[0])), float(_scalar("lr", parts[1]))
    n = _scalar("hidden", parts[2])
    if n < 1:
        raise BadInput(f"sweep: {name} range {text!r} asks for {n} values: give N >= 1")
    import numpy as np

    vals = [a] if n == 1 else [float(v) for v in np.linspace(a, b, n)]
    if name in INT_AXES:
        if any(v != round(v) for v in vals):
            raise BadInput(f"sweep: {name} range {text!r} gives fractions: give A:B or an N "
                           "that makes whole numbers")
        return [int(round(v)) for v in vals]
    # 0.1:1.0:10 means 0.1, 0.2, ... written as people write them, not 0.30000000000000004
    return [float(f"{v:.12g}") for v in vals]


def parse_seeds(value: Any) -> list[int]:
    """``--seeds``: a count N (seeds 0..N-1), a range A:B, or a list."""
    if isinstance(value, int) and not isinstance(value, bool) or (
            isinstance(value, str) and value.strip().isdigit()):
        n = int(value)
        if n < 1:
            raise BadInput(f"sweep: --seeds {value!r} is invalid: give a count >= 1, e.g. "
                           "--seeds 100, or a range such as 0:99")
        return list(range(n))
    return parse_axis("seed", value)


# -- the grid --------------------------------------------------------------------------------
@dataclass
class Grid:
    """The sweep's axes (each a list of values) and its fixed RunConfig fields."""

    axes: dict[str, list]
    fixed: dict[str, Any]

    @property
    def n_runs(self) -> int:
        return math.prod(len(self.axes[a]) for a in AXES)

    def to_dict(self) -> dict[str, Any]:
        return {"axes": {a: self.axes[a] for a in AXES}, "fixed": self.fixed}

    def config(self, **values):
        from onearm.config import RunConfig

        return RunConfig(**self.fixed, **values)

    def validate(self) -> "Grid":
        """Check every axis value and the fixed fields, naming the bad one."""
        from onearm.config import RunConfig

        first = {a: self.axes[a][0] for a in AXES}
        for a in AXES:
            for v in self.axes[a]:
                try:
                    RunConfig(**self.fixed, **{**first, a: v}).validate()
                except BadInput as exc:
                    raise BadInput(f"sweep: {exc}") from None
        return self


def make_grid(settings: dict[str, Any]) -> Grid:
    """A grid from merged TOML/CLI settings: axis names map to lists or range strings;
    ``seeds`` is an alias of ``seed``; other keys are fixed RunConfig fields. A physical
    task's defaults (``config.TASK_DEFAULTS``) fill the settings not given, as in train."""
    from onearm.config import TASK_DEFAULTS, RunConfig

    settings = dict(settings)
    if "seeds" in settings:
        if "seed" in settings:
            raise BadInput("sweep: give seeds once, as --seeds or seed, not both")
        settings["seed"] = parse_seeds(settings.pop("seeds"))
    known = {f.name for f in dataclasses.fields(RunConfig)}
    unknown = sorted(set(settings) - known)
    if unknown:
        raise BadInput(f"sweep: unknown setting {unknown[0]!r}: valid settings are "
                       f"{', '.join(sorted(known | {'seeds'}))}")
    tasks = parse_axis("task", settings["task"]) if "task" in settings else ["target"]
    if len(set(tasks)) > 1 and any(TASK_DEFAULTS.get(t) for t in tasks):
        raise BadInput("sweep: give one physical task per sweep (their defaults differ): "
                       f"tasks {tasks}")
    task_defaults = TASK_DEFAULTS.get(tasks[0], {})
    for k, v in task_defaults.items():
        if k not in settings:
            settings[k] = [v] if k in AXES else v
    defaults = RunConfig()
    axes = {}
    for a in AXES:
        axes[a] = parse_axis(a, settings.pop(a)) if a in settings else [getattr(defaults, a)]
    if "init_network" in settings and settings["init_network"]:
        raise BadInput("sweep: init_network is not supported in a sweep: every run starts "
                       "from its seed's random weights")
    fixed = {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.items()}
    return Grid(axes, fixed).validate()


# -- chunks ------------------------------------------------------------------------------------
def plan(grid: Grid, engine: str = "auto", batch_trajectories: int = DEFAULT_BATCH_TRAJECTORIES,
         serial_runs: int = DEFAULT_SERIAL_RUNS) -> list[dict[str, Any]]:
    """Cut the grid into chunks: each a group (one value per GROUP_AXES) and the lr, seed
    and tolerance values it covers. Batched chunks hold every lr and tolerance for a block
    of seeds; serial chunks at most ``serial_runs`` runs. Deterministic for a grid."""
    from onearm.studies.batched import vectorizable

    chunks = []
    ax = grid.axes
    for combo in itertools.product(*(ax[a] for a in GROUP_AXES)):
        group = dict(zip(GROUP_AXES, combo))
        batched = engine != "serial" and vectorizable(
            group["robot"], group["task"], group["optimizer"], group["schedule"],
            grid.fixed.get("input_value"))
        if engine == "batched" and not batched:
            raise BadInput(f"sweep: --engine batched cannot run robot {group['robot']!r}, task "
                           f"{group['task']!r}, optimizer {group['optimizer']!r}: use "
                           "--engine auto, which runs those one at a time")
        if batched:
            block = max(1, batch_trajectories // len(ax["lr"]))
            for i in range(0, len(ax["seed"]), block):
                chunks.append({"group": group, "engine": "batched", "lr": ax["lr"],
                               "seed": ax["seed"][i:i + block], "tolerance": ax["tolerance"]})
        else:
            runs = list(itertools.product(ax["lr"], ax["seed"], ax["tolerance"]))
            for i in range(0, len(runs), serial_runs):
                chunks.append({"group": group, "engine": "serial", "runs": runs[i:i + serial_runs]})
    for i, c in enumerate(chunks):
        c["id"] = i
    return chunks


def _run_index(grid: Grid, values: dict[str, Any]) -> int:
    idx = 0
    for a in AXES:
        idx = idx * len(grid.axes[a]) + grid.axes[a].index(values[a])
    return idx


def run_chunk(grid_dict: dict[str, Any], chunk: dict[str, Any]) -> dict[str, list]:
    """Train one chunk's runs; returns its rows as columns (plain lists). Runs anywhere:
    a local worker process or a Ray task."""
    grid = Grid(grid_dict["axes"], grid_dict["fixed"])
    t0 = time.perf_counter()
    rows = _batched_rows(grid, chunk) if chunk["engine"] == "batched" else _serial_rows(grid, chunk)
    if chunk["engine"] == "batched" and rows:
        share = (time.perf_counter() - t0) / len(rows)
        for r in rows:
            r["time_s"] = share
    for r in rows:
        r["chunk"] = chunk["id"]
        r["engine"] = chunk["engine"]
        r["run"] = _run_index(grid, r)
    return {name: [r[name] for r in rows] for name, _ in COLUMNS}


def _base_row(config) -> dict[str, Any]:
    return {"robot": config.robot, "task": config.task, "optimizer": config.optimizer,
            "schedule": config.schedule, "decay": float(config.decay), "hidden": config.hidden,
            "lr": float(config.lr), "seed": config.seed, "tolerance": float(config.tolerance),
            "momentum": float(config.momentum), "step_every": config.step_every,
            "max_generations": config.max_generations, "angle_range": config.angle_range,
            "target1_deg": float(config.target[0]), "target2_deg": float(config.target[1])}


def _batched_rows(grid: Grid, chunk: dict[str, Any]) -> list[dict[str, Any]]:
    import numpy as np

    from onearm.studies.batched import STATUS, run_group

    g = chunk["group"]
    lrs, seeds, tols = chunk["lr"], chunk["seed"], chunk["tolerance"]
    pairs = [(s, lr) for s in seeds for lr in lrs]
    proto = grid.config(**g, lr=lrs[0], seed=seeds[0], tolerance=tols[0])
    res = run_group(g["hidden"], [p[0] for p in pairs], [p[1] for p in pairs], tols,
                    target=proto.target, angle_range=proto.angle_range,
                    max_generations=proto.max_generations, optimizer=g["optimizer"],
                    schedule=g["schedule"], decay=g["decay"], step_every=proto.step_every,
                    momentum=proto.momentum, input_value=proto.input_value)
    base = _base_row(proto)
    rows = []
    for i, (s, lr) in enumerate(pairs):
        for j, tol in enumerate(tols):
            st = STATUS[res.status[i, j]]
            err = res.error_deg[i, j]
            rows.append({**base, "lr": float(lr), "seed": int(s), "tolerance": float(tol),
                         "input": float(res.input[i]), "status": st,
                         "converged": st == "converged",
                         "generations": int(res.generations[i, j]),
                         "trials": int(res.generations[i, j]),
                         "error1": float(err[0]), "error2": float(err[1]),
                         "angle1_deg": float(res.angles_deg[i, j, 0]),
                         "angle2_deg": float(res.angles_deg[i, j, 1]),
                         "max_abs_error": float(np.max(np.abs(err))),
                         "sign_changes": int(res.sign_changes[i, j]),
                         "overshoot": float(res.overshoot_deg[i, j]),
                         "rises": int(res.rises[i, j])})
    return rows


def _serial_rows(grid: Grid, chunk: dict[str, Any]) -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory(prefix="onearm-sweep-") as tmp:
        return [serial_run(grid.config(**chunk["group"], lr=lr, seed=s, tolerance=tol),
                           Path(tmp) / f"run{k}")
                for k, (lr, s, tol) in enumerate(chunk["runs"])]


def serial_run(config, run_dir: Path) -> dict[str, Any]:
    """One run through ``learn.train`` (any robot and task); its row of the table, with
    the overshoot statistics read back from the run's generations.csv."""
    from onearm.learner.loop import train
    from onearm.learner.runlog import read_rows

    t0 = time.perf_counter()
    nan = float("nan")
    try:
        res = train(config, run_dir)
        status, gens, trials = res.status, res.generations, res.trials
        err = [float(e) for e in res.error] + [nan, nan]
        ang = [float(a) for a in res.angles_deg]
    except BadInput as exc:
        if "diverge" not in str(exc):
            raise
        status, err, ang = "diverged", [nan, nan], [nan, nan]
        gens = len(read_rows(run_dir)) + 1
        trials = gens
    rows = read_rows(run_dir)
    stats = _stats(rows, len(res.error) if status != "diverged" else 2, run_dir)
    x = float(rows[0]["input"]) if rows else nan
    return {**_base_row(config), "input": x, "status": status,
            "converged": status == "converged", "generations": int(gens),
            "trials": int(trials), "error1": err[0], "error2": err[1],
            "angle1_deg": ang[0], "angle2_deg": ang[1],
            "max_abs_error": max((abs(e) for e in err[:2] if e == e), default=nan),
            **stats, "time_s": time.perf_counter() - t0}


def _stats(rows: list[dict[str, str]], n_err: int, run_dir: Path) -> dict[str, Any]:
    """sign_changes, overshoot and rises over a run's generations (see COLUMNS); the
    same definitions as :mod:`onearm.studies.batched`."""
    columns = json.loads((run_dir / "config.json").read_text())["columns"]
    names = columns[3:3 + n_err]  # learn.columns_for: base columns, then the errors
    flips, rises, over = 0, 0, 0.0
    first = prev = prev_mx = None
    for r in rows:
        e = [float(r[c]) if r[c] != "" else float("nan") for c in names]
        mx = max(abs(v) for v in e)
        if first is None:
            first = e
        else:
            flips += sum(1 for a, b in zip(e, prev) if a * b < 0)
            rises += mx > prev_mx
        over = max([over] + [abs(a) for a, b in zip(e, first) if a * b < 0])
        prev, prev_mx = e, mx
    return {"sign_changes": flips, "overshoot": over, "rises": int(rises)}


# -- the output folder ---------------------------------------------------------------------------
def _schema():
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string(),
             "bool": pa.bool_()}
    return pa.schema([(n, types[t]) for n, t in COLUMNS])


def _write_parquet(table, path: Path) -> None:
    import pyarrow.parquet as pq

    from onearm.learner.runlog import atomic_path

    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def _part_path(out: Path, chunk_id: int) -> Path:
    return out / PARTS / f"part-{chunk_id:06d}.parquet"


def open_output(out: Path, manifest: dict[str, Any]) -> None:
    """Create the folder and its manifest, or check an existing one holds this sweep."""
    from onearm.learner.runlog import atomic_write

    mpath = out / MANIFEST
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            raise BadInput(f"{str(mpath)!r} is corrupt: give a new --out") from None
        if old.get("grid") != manifest["grid"] or old.get("chunking") != manifest["chunking"]:
            raise BadInput(f"output {str(out)!r} holds a different sweep "
                           f"({_difference(old, manifest)}): give a new --out, or the same "
                           "settings to finish that one")
        return
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BadInput(f"output {str(out)!r} exists and is not a sweep folder: give a new --out")
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    atomic_write(mpath, json.dumps(manifest, indent=1) + "\n")


def _difference(old: dict, new: dict) -> str:
    og, ng = old.get("grid", {}), new["grid"]
    for sec in ("axes", "fixed"):
        a, b = og.get(sec, {}), ng[sec]
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                return f"{key} was {_short(a.get(key))}, now {_short(b.get(key))}"
    return "its chunking or engine differs"


def _short(v) -> str:
    if isinstance(v, list) and len(v) > 6:
        return f"[{v[0]!r}, {v[1]!r}, ... {v[-1]!r}] ({len(v)} values)"
    return repr(v)


def done_chunks(out: Path) -> set[int]:
    """Chunks whose part file is complete (temp files of a killed write are ignored)."""
    return {int(p.stem.split("-")[1]) for p in (out / PARTS).glob("part-*.parquet")}


def read_results(path: str | Path):
    """The results table (pyarrow.Table) of a sweep folder (its parts merged, finished or
    not) or of a Parquet file, sorted by run."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_dir():
        if (p / RESULTS).exists():
            return pq.read_table(p / RESULTS)
        files = sorted((p / PARTS).glob("part-*.parquet"))
        if not files:
            raise BadInput(f"{str(p)!r} holds no finished sweep chunks: give a sweep output "
                           "folder or a results .parquet file")
        table = pa.concat_tables([pq.read_table(f) for f in files])
    elif p.exists():
        try:
            table = pq.read_table(p)
        except Exception as exc:  # pyarrow raises several kinds
            raise BadInput(f"{str(p)!r} is not a Parquet results table ({exc.__class__.__name__}):"
                           " give the output of onearm sweep") from None
    else:
        raise BadInput(f"results {str(p)!r} do not exist: check the path")
    missing = [n for n, _ in COLUMNS if n not in table.column_names]
    if missing:
        raise BadInput(f"{str(p)!r} is not an onearm sweep table (no column {missing[0]!r})")
    return table.sort_by("run")


# -- running -----------------------------------------------------------------------------------------
@dataclass
class SweepSummary:
    n_runs: int
    n_chunks: int
    skipped: int
    """Chunks found finished and not rerun."""
    seconds: float
    out: Path


def sweep(grid: Grid, out: str | Path, *, engine: str = "auto", workers: int | None = None,
          ray_address: str | None = None, batch_trajectories: int = DEFAULT_BATCH_TRAJECTORIES,
          serial_runs: int = DEFAULT_SERIAL_RUNS, progress=None) -> SweepSummary:
    """Run (or finish) a sweep into ``out``; see the module docstring."""
    t0 = time.perf_counter()
    out = Path(out)
    chunks = plan(grid, engine, batch_trajectories, serial_runs)
    _preflight(grid)
    manifest = {"format": FORMAT, "grid": grid.to_dict(), "n_runs": grid.n_runs,
                "chunking": {"engine": engine, "batch_trajectories": batch_trajectories,
                             "serial_runs": serial_runs, "n_chunks": len(chunks)}}
    open_output(out, manifest)
    for stale in (out / PARTS).glob(".part-*.tmp"):  # a write cut by a kill
        stale.unlink(missing_ok=True)
    finished = done_chunks(out)
    todo = [c for c in chunks if c["id"] not in finished]
    schema = _schema()
    gd = grid.to_dict()

    def save(chunk, cols) -> None:
        import pyarrow as pa

        _write_parquet(pa.Table.from_pydict(cols, schema=schema), _part_path(out, chunk["id"]))
        if progress is not None:
            progress(chunk, cols)

    if ray_address is not None:
        _run_ray(ray_address, gd, todo, save)
    elif (workers or 1) <= 1 or len(todo) <= 1:
        for c in todo:
            save(c, run_chunk(gd, c))
    else:
        _run_pool(workers, gd, todo, save)
    _merge(out, len(chunks))
    return SweepSummary(grid.n_runs, len(chunks), len(chunks) - len(todo),
                        time.perf_counter() - t0, out)


def _preflight(grid: Grid) -> None:
    """Build each robot/task pair once, so a missing simulator fails before any run."""
    from onearm.learner.loop import build

    for robot, task in itertools.product(grid.axes["robot"], grid.axes["task"]):
        cfg = grid.config(**{a: grid.axes[a][0] for a in AXES})
        cfg = dataclasses.replace(cfg, robot=robot, task=task)
        _, r, _ = build(cfg.validate())
        r.close()


def _run_pool(workers: int, gd, todo, save) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # forkserver/spawn: the parent may hold threads (Ray, BLAS); fork would copy them.
    ctx = mp.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(run_chunk, gd, c): c for c in todo}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    save(pending.pop(f), f.result())
        except BaseException:
            for f in pending:
                f.cancel()
            raise


def _run_ray(address: str, gd, todo, save) -> None:
    from onearm.errors import require

    ray = require("ray", "ray")
    if not ray.is_initialized():  # a driver that already joined a cluster keeps it
        ray.init(address=address)
    task = ray.remote(run_chunk)
    pending = {task.remote(gd, c): c for c in todo}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            save(pending.pop(ref), ray.get(ref))


def _merge(out: Path, n_chunks: int) -> None:
    if len(done_chunks(out)) == n_chunks and not (out / RESULTS).exists():
        _write_parquet(read_results(out), out / RESULTS)


# -- CLI ---------------------------------------------------------------------------------------
def _settings_from_args(args) -> dict[str, Any]:
    from onearm.config import load_toml

    settings: dict[str, Any] = {}
    if args.config:
        settings.update(load_toml(args.config))
        settings.pop("sweep", None)
    for a in AXES:
        flag = "seeds" if a == "seed" else a
        v = getattr(args, flag, None)
        if v is not None:
            if a == "seed":  # the command line's seeds replace the file's, however given
                settings.pop("seed", None)
                settings.pop("seeds", None)
            settings[flag] = v
    for name in ("max_generations", "angle_range", "step_every", "momentum", "input_value"):
        v = getattr(args, name)
        if v is not None:
            settings[name] = v
    if args.target is not None:
        settings["target"] = list(args.target)
    return settings


def _cmd_sweep(args) -> int:
    grid = make_grid(_settings_from_args(args))
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers {args.workers} is invalid: give a whole number >= 1")
    workers = args.workers or os.cpu_count() or 1
    t_last = [0.0]
    done = [0]

    def progress(chunk, cols):
        done[0] += len(cols["run"])
        now = time.monotonic()
        if sys.stderr.isatty() and not args.quiet and now - t_last[0] > 0.2:
            t_last[0] = now
            sys.stderr.write(f"\r{done[0]} runs done")
            sys.stderr.flush()

    try:
        s = sweep(grid, args.out, engine=args.engine, workers=workers, ray_address=args.ray,
                  batch_trajectories=args.batch, serial_runs=args.serial_chunk,
                  progress=progress)
    except KeyboardInterrupt:
        print(f"onearm: sweep stopped; finished chunks are kept in {args.out}: run the same "
              "command again to do the rest", file=sys.stderr)
        return 130
    if sys.stderr.isatty() and not args.quiet:
        sys.stderr.write("\n")
    print(f"{s.n_runs} runs in {s.n_chunks} chunks ({s.skipped} already done) in "
          f"{s.seconds:.1f} s: {s.out / RESULTS}")
    print(f"report: onearm study-report {s.out} --out {s.out / 'report'}")
    return 0


def _cmd_study_report(args) -> int:
    from onearm.studies.report import study_report

    path = study_report(args.results, args.out)
    print(f"report written to {path}")
    return 0


def add_commands(sub) -> dict[str, Any]:
    """Add ``sweep`` and ``study-report`` to the ``onearm`` subparsers."""
    p = sub.add_parser(
        "sweep", help="run many trainings over a grid of settings into one results table",
        description="Train every combination of the given settings and write one results "
        "table (Parquet), one row per run. Lists: 0.1,0.2,0.5; ranges: 1:40 (whole numbers), "
        "0.1:1.0:10 (10 values). Rerun with the same --out to finish an interrupted sweep. "
        "The paper's study: onearm sweep --hidden 1:40 --lr 0.1:1.0:10 --tolerance "
        "0.1,0.5,1,2,5 --seeds 100 --out studies/paper")
    p.add_argument("--config", metavar="FILE.toml", help="sweep settings (flags override)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--robot", help="robots, e.g. kinematic")
    p.add_argument("--task", help="tasks, e.g. target")
    p.add_argument("--hidden", help="hidden sizes, e.g. 1:40")
    p.add_argument("--lr", help="learning rates, e.g. 0.1:1.0:10 or 0.1,0.5")
    p.add_argument("--tolerance", help="tolerances (task units, degrees for target)")
    p.add_argument("--optimizer", help="optimizers, e.g. gd,momentum,adam,lm")
    p.add_argument("--schedule", help="schedules, e.g. constant,exp,step,inverse,bold")
    p.add_argument("--decay", help="decays of the exp/inverse schedules")
    p.add_argument("--seeds", help="seeds: a count N (0..N-1), a range A:B, or a list")
    p.add_argument("--target", nargs=2, type=float, metavar=("A", "B"),
                   help="required servo angles in degrees (default 90 120)")
    p.add_argument("--max-generations", type=int, help="per run (default 10000)")
    p.add_argument("--angle-range", help="servo (0..180, default) or paper-tables")
    p.add_argument("--step-every", type=int, help="halving period of the step schedule")
    p.add_argument("--momentum", type=float, help="momentum coefficient (default 0.9)")
    p.add_argument("--input", type=float, dest="input_value",
                   help="value of the input neuron (default: random, seeded)")
    p.add_argument("--engine", choices=["auto", "batched", "serial"], default="auto",
                   help="auto: vectorized where exact, else one at a time (default)")
    p.add_argument("--workers", type=int, help="local processes (default: all cores)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run the chunks on a Ray cluster (e.g. auto, ray://host:10001, local)")
    p.add_argument("--batch", type=int, default=DEFAULT_BATCH_TRAJECTORIES,
                   help=argparse.SUPPRESS)
    p.add_argument("--serial-chunk", type=int, default=DEFAULT_SERIAL_RUNS,
                   help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help="no progress line")
    r = sub.add_parser("study-report", help="figures and a markdown report of a sweep",
                       description="Write study.md and its figures (PNG) from a results "
                       "table alone: generations vs hidden size, learning rate and tolerance, "
                       "final errors, optimizers and schedules.")
    r.add_argument("results", metavar="RESULTS", help="sweep folder or results .parquet")
    r.add_argument("--out", metavar="DIR", required=True, help="folder for the report")
    return {"sweep": _cmd_sweep, "study-report": _cmd_study_report}
