"""Running a bench's jobs: in this process, on N local worker processes, or as Ray tasks.

    from parallel import run_jobs
    results = run_jobs(fn, jobs, workers=2)             # local processes
    results = run_jobs(fn, jobs, ray_address="auto")    # a Ray cluster (as onearm sweep --ray)

``fn`` takes one job and returns its result (both picklable); the results come back in the
order of ``jobs`` whatever ran them, so a bench prints the same table either way. Ray's
address is ``auto`` (the cluster of this machine), ``local`` (a new one here), HOST:PORT or
ray://HOST:PORT; every node needs onearm and this checkout at the same path (a local
cluster's workers are given ``src/`` and ``bench/`` on their PYTHONPATH).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent


def connect_ray(address: str):
    """The ``ray`` module, connected to the cluster at ``address`` (as ``onearm sweep
    --ray``); a local cluster's workers are given ``src/`` and ``bench/`` on their path."""
    from onearm.cli.sweep import _connect_ray
    from onearm.errors import require

    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT / "src"), str(BENCH)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    _connect_ray(address)
    return require("ray", "ray")


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int = 1,
             ray_address: str | None = None) -> list[Any]:
    """``[fn(j) for j in jobs]``: on Ray at ``ray_address`` if given, else on ``workers``
    local processes (1: in this process)."""
    if ray_address:
        ray = connect_ray(ray_address)
        remote = ray.remote(fn)
        return ray.get([remote.remote(j) for j in jobs])
    if workers <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(fn, jobs, chunksize=1))
