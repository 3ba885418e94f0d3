"""bench/population.py: a population of robots gives the same rows on local worker
processes as on a Ray cluster (bench/parallel.py, the runner of the benches)."""

from pathlib import Path

import pytest

pytestmark = pytest.mark.needs("mujoco", "sim")

BENCH = Path(__file__).resolve().parents[3] / "bench"

TINY = dict(variants=2, coarse_deg=90.0, max_generations=1)


@pytest.fixture
def population(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))
    monkeypatch.setenv("PYTHONPATH", "")  # parallel.run_jobs sets it for Ray's workers
    import population

    return population


@pytest.mark.slow
@pytest.mark.needs("ray", "ray")
def test_ray_local_cluster_equals_local_workers(population):
    import ray

    local = population.population(jobs=2, **TINY)
    assert [r["variant"] for r in local] == [1, 2]
    assert all(r["grid_strokes"] > 0 and r["trials"] > 0 for r in local)
    try:
        on_ray = population.population(ray="local", **TINY)
    finally:
        ray.shutdown()
    assert on_ray == local


def test_bad_ray_address_is_one_clear_line(population):
    from onearm.errors import BadInput

    with pytest.raises(BadInput, match="not a Ray address"):
        population.population(ray="no such place", **TINY)
