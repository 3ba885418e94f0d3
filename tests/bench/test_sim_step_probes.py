"""bench/sim_step_probes.py's settings: each names the numerics it runs, so a change of the
model's own integrator or step cannot relabel a setting (the model's own was RK4 1 ms
before 2026-12-17 and is Euler 0.25 ms near the floor now)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
spec = importlib.util.spec_from_file_location("sim_step_probes",
                                              ROOT / "bench" / "sim_step_probes.py")
probes = importlib.util.module_from_spec(spec)
spec.loader.exec_module(probes)

#: MuJoCo's mjtIntegrator values, by the names the settings use
INTEGRATORS = {"Euler": 0, "RK4": 1, "implicitfast": 3}


@pytest.mark.parametrize("name", [n for n in probes.SETTINGS if not n.startswith("as is")])
def test_every_setting_but_as_is_sets_the_integrator_its_name_says(name):
    dt, air, changes = probes.SETTINGS[name]
    first = name.split()[0]
    if first in INTEGRATORS:
        assert changes.get("integrator") == INTEGRATORS[first], name
    else:  # a change to the model before (RK4 1 ms): it must say RK4
        assert changes.get("integrator") == INTEGRATORS["RK4"] and dt == 1e-3, name
    if "RK4 2 ms in the air" in name:
        assert changes.get("air_integrator") == INTEGRATORS["RK4"] and dt * air == 2e-3, name


@pytest.mark.needs("mujoco", "sim")
def test_as_is_is_the_model_itself():
    from onearm.robots.sim.physics import AIR_TICKS, SimPhysics

    (name,) = [n for n in probes.SETTINGS if n.startswith("as is")]
    dt, air, changes = probes.SETTINGS[name]
    ph = SimPhysics()
    assert (dt, air, changes) == (ph.dt, AIR_TICKS, {})
    by_value = {v: k for k, v in INTEGRATORS.items()}
    assert name.split()[2] == by_value[int(ph.model.opt.integrator)]
