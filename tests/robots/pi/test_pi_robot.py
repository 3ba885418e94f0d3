"""PiRobot through the bytes and pulses the real devices would see."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from onearm.errors import BadInput, HardwareError
from onearm.hardware.fakes import EmulatedClock, FakeMPU6050Bus, FakePWMTree, G, at_rest
from onearm.robots.pi.config import load_robot_config
from onearm.robots.base import Robot
from onearm.robots.pi.robot import PiRobot
from onearm.stopping import Terminated, sigterm_raises


def emulated_pi_robot(*args, **kwargs):
    from onearm.robots.pi.emulated import (
        emulated_pi_robot as make,  # needs the simulator
    )

    return make(*args, **kwargs)

EXAMPLE = Path(__file__).parents[3] / "examples" / "pi.toml"
REST_DEG = [c.rest_deg for c in load_robot_config(EXAMPLE).servos]
REST_US = tuple(500 + 1900 * a / 180 for a in REST_DEG)  # the SG90's rated 500..2400 us


def assert_rested_and_released(tree):
    for ch, rest in enumerate(REST_US):
        s = tree.state(ch)
        assert s.duty_ns == 0 and not s.enabled, f"channel {ch} still driven: {s}"
        on = [p for _, c, p in tree.history if c == ch and p > 0]
        assert on[-1] == pytest.approx(rest, abs=0.01), "last pulse before release: rest"


# --- without the simulator: the real-config path on fake devices ----------------------

def bench_robot(tmp_path, source=None):
    tree = FakePWMTree(tmp_path)
    bus = FakeMPU6050Bus(source or at_rest(), gyro_noise_rads=1e-3, accel_noise_mps2=0.01)
    clock = EmulatedClock()
    clock.listeners += [tree.service, bus.advance_to]
    robot = PiRobot.from_config(EXAMPLE, bus=bus, pwm_root=tree.root, clock=clock)
    return robot, tree, bus, clock


def test_robot_protocol_and_a_still_stroke(tmp_path):
    robot, tree, bus, clock = bench_robot(tmp_path)
    assert isinstance(robot, Robot)
    assert robot.limits_deg.tolist() == [[0, 180], [0, 180]]
    out = robot.perform([60, 120])
    assert out.angles_deg.tolist() == [60, 120]
    assert abs(out.dx_cm) < 0.5 and abs(out.dheading_deg) < 0.5
    assert np.isnan(out.true_dx_cm)
    n = out.trace["imu_samples"]
    assert n == pytest.approx(out.duration_s * 200, abs=3)  # every sample, evenly spaced
    seen = {c: [p for _, cc, p in tree.history if cc == c and p > 0] for c in (0, 1)}
    assert min(seen[0]) == pytest.approx(500 + 1900 * 60 / 180, abs=0.01)
    assert max(seen[1]) == pytest.approx(500 + 1900 * 120 / 180, abs=0.01)
    assert tree.pulse_us(0) == pytest.approx(REST_US[0], abs=0.01)  # home at the end
    robot.close()
    robot.close()
    assert_rested_and_released(tree)
    assert bus.asleep


def test_commands_are_clamped_and_checked(tmp_path):
    robot, tree, *_ = bench_robot(tmp_path)
    out = robot.perform([1e300, float("nan")])
    assert out.angles_deg.tolist() == [180, REST_DEG[1]]  # clamp; NaN means home
    with pytest.raises(BadInput):
        robot.perform("up")
    with pytest.raises(BadInput):
        robot.perform([1, 2, 3])


@pytest.mark.parametrize("fault", ["stop", "stuck", "halt"])
def test_lost_imu_mid_stroke_ends_in_a_safe_stop(tmp_path, fault):
    robot, tree, bus, clock = bench_robot(tmp_path)

    def breaks(t):
        if t > 0.25:
            if fault == "stop":
                bus.stop_after(0)
            elif fault == "stuck":
                bus.stuck = True
            else:
                bus.halt_sampling = True

    clock.listeners.append(breaks)
    with pytest.raises(HardwareError) as e:
        robot.perform([40, 150])
    assert "\n" not in str(e.value)
    assert_rested_and_released(tree)


def test_ctrl_c_mid_stroke_ends_in_a_safe_stop(tmp_path):
    state = {"fired": False}

    def source(t):
        if t > 0.3 and not state["fired"]:
            state["fired"] = True
            raise KeyboardInterrupt
        return np.array([0, 0, G]), np.zeros(3)

    robot, tree, *_ = bench_robot(tmp_path, source)
    with pytest.raises(KeyboardInterrupt):
        robot.perform([40, 150])
    assert_rested_and_released(tree)


def test_sigterm_mid_stroke_is_a_safe_stop(tmp_path):
    state = {"fired": False}

    def source(t):
        if t > 0.3 and not state["fired"]:
            state["fired"] = True
            os.kill(os.getpid(), signal.SIGTERM)
        return np.array([0, 0, G]), np.zeros(3)

    robot, tree, bus, _ = bench_robot(tmp_path, source)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated):
        with sigterm_raises(), robot:  # as the command runs a robot
            for _ in range(3):
                robot.perform([40, 150])
    assert signal.getsignal(signal.SIGTERM) is before
    assert_rested_and_released(tree)
    assert bus.asleep


def test_the_robot_as_a_context_closes_on_exceptions(tmp_path):
    robot, tree, *_ = bench_robot(tmp_path)
    with pytest.raises(RuntimeError):
        with robot:
            robot.perform([90, 90])
            raise RuntimeError("learner bug")
    assert_rested_and_released(tree)
    with pytest.raises(BadInput, match="closed"):
        robot.perform([90, 90])


def test_imu_position_comes_from_the_config(tmp_path):
    import tomllib

    data = tomllib.loads(EXAMPLE.read_text())
    data["imu"]["position_m"] = [-0.015, 0.0, 0.048]
    tree, bus, clock = FakePWMTree(tmp_path), FakeMPU6050Bus(at_rest()), EmulatedClock()
    clock.listeners += [tree.service, bus.advance_to]
    robot = PiRobot.from_config(data, bus=bus, pwm_root=tree.root, clock=clock)
    assert robot.imu_position_m.tolist() == [-0.015, 0.0, 0.048]
    robot.close()
    for bad in ([0.1, 0.2], "behind", [0.0, 5.0, 0.0]):
        data["imu"]["position_m"] = bad
        fresh = FakePWMTree(tmp_path / "fresh")
        with pytest.raises(BadInput, match="position_m"):
            PiRobot.from_config(data, bus=FakeMPU6050Bus(at_rest()), pwm_root=fresh.root,
                                clock=clock)
        fresh.service()
        assert not fresh.exported(0) and not fresh.exported(1)  # no device touched


def test_pi_modules_import_without_mujoco():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import onearm.robots.pi.robot, onearm.hardware.fakes, onearm.hardware.check, "
            "onearm.hardware.calibration\n"
            "assert 'onearm.robots.sim.robot' not in sys.modules\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


# --- emulation: the MuJoCo world behind the fake devices ------------------------------

sim = pytest.mark.needs("mujoco", "sim")


@sim
def test_example_rest_pose_is_the_simulators_home():
    from onearm.robots.sim.physics import SimPhysics

    assert REST_DEG == pytest.approx(SimPhysics().home_deg.tolist(), abs=1e-6)


@sim
def test_emulated_stroke_matches_the_simulator():
    from onearm.robots.sim.robot import SimRobot

    robot = emulated_pi_robot(seed=0)
    sim = SimRobot(seed=0, trace=False)
    for cmd in ([60, 120], [30, 150], [150, 165]):
        a, b = robot.perform(cmd), sim.perform(cmd)
        # same stroke, same physics: the same true motion through pulses and bytes (both
        # ramp the commands at the rated speed, one 20 ms PWM frame at a time)
        assert a.true_dx_cm == pytest.approx(b.true_dx_cm, abs=0.05)
        assert a.true_dheading_deg == pytest.approx(b.true_dheading_deg, abs=0.1)
        # the IMU estimate through the DLPF and the FIFO, as close as the simulator's
        # (< 0.3 cm on the best stroke, 150/165, there too)
        assert abs(a.dx_cm - a.true_dx_cm) < 0.3 and abs(a.dy_cm - a.true_dy_cm) < 0.3
    robot.close()


@sim
def test_emulated_imu_position_is_the_models_imu_site():
    from onearm.robots.sim.physics import SimPhysics

    robot = emulated_pi_robot(seed=0)
    m = SimPhysics().model
    assert robot.imu_position_m == pytest.approx(m.site_pos[m.site("imu").id])
    assert robot.imu_position_m[0] < 0  # behind the chassis origin
    robot.close()
    with pytest.raises(BadInput, match="position_m"):  # before any fake device exists
        emulated_pi_robot(seed=0, config={"imu": {"position_m": [0.0, 0.0]}})


@sim
def test_emulated_lost_imu_is_a_safe_stop(tmp_path):
    robot = emulated_pi_robot(seed=1, pwm_root=tmp_path)
    tree, bus, clock = (robot.devices[k] for k in ("tree", "bus", "clock"))
    robot.perform([60, 120])
    n0 = bus.samples_taken
    clock.listeners.append(lambda t: bus.stop_after(0) if bus.samples_taken > n0 + 60 else None)
    with pytest.raises(HardwareError):
        robot.perform([60, 120])
    assert_rested_and_released(tree)
    robot.close()


@sim
def test_emulated_stroke_ends_still_by_the_simulators_rule():
    from onearm.sensing.still import StillRule

    robot = emulated_pi_robot(seed=0)
    rule = robot.still_rule()  # the shared rule, thresholds from the MPU6050 noise model
    assert isinstance(rule, StillRule) and rule.window_s == robot.gait.rest_end_s
    out = robot.perform([180, 180])  # the SG90 model's hardest shove
    phys = robot.devices["world"].physics
    assert np.linalg.norm(phys.data.qvel[:6]) < 1e-3
    # measured, forward; not yet accurate: the fake MPU6050 point-samples the 1 ms
    # physics at 200 Hz without the DLPF (here 7.1 cm for a true 10.3 cm)
    assert np.isfinite(out.dx_cm) and out.dx_cm > 0
    robot.close()
    hasty = {"settle_s": 0.0, "settle_end_s": 0.0, "rest_end_s": 0.05, "max_settle_s": 0.05}
    short = emulated_pi_robot(seed=0, config={"stroke": hasty})
    out = short.perform([170, 60])  # judged while the arm still swings back: unmeasurable
    assert np.isnan(out.dx_cm) and np.isnan(out.dy_cm) and np.isnan(out.dheading_deg)
    assert np.isfinite(out.true_dx_cm)
    short.close()


# --- a fault in the middle of training, then --resume -------------------------------

@sim
def test_fault_during_training_stops_safely_and_the_run_resumes(tmp_path):
    from onearm.config import RunConfig
    from onearm.factory import make_angle_map, make_task
    from onearm.learner.loop import train
    from onearm.records import read_rows

    cfg = RunConfig.from_dict(dict(robot="pi", emulate=True, task="crawl", seed=2,
                                   tolerance=1e-9, max_generations=6, explore_strokes=2,
                                   root_search=False))
    strokes = {"n": 0}
    robot = emulated_pi_robot(seed=2, pwm_root=tmp_path / "pwm")
    tree, bus = robot.devices["tree"], robot.devices["bus"]
    perform = robot.perform

    def perform_then_fail(angles):
        strokes["n"] += 1
        if strokes["n"] == 10:  # the IMU stops answering in the 10th stroke
            bus.stop_after(40)
        return perform(angles)

    robot.perform = perform_then_fail
    amap = make_angle_map(cfg, robot)
    run = tmp_path / "run"
    with pytest.raises(HardwareError) as e:
        try:
            train(cfg, run, parts=(amap, robot, make_task(cfg, amap)))
        finally:
            robot.close()
    assert "\n" not in str(e.value)
    assert_rested_and_released(tree)  # servos at rest, then released (no pulse)
    assert [p for _, c, p in tree.history if c == 0][-1] == 0
    done = read_rows(run)
    assert 1 <= len(done) < 6 and not (run / "result.json").exists()
    # resume on a healthy robot: no generation lost or repeated
    res = train(None, run, resume=True)
    gens = [int(r["generation"]) for r in read_rows(run)]
    assert gens == list(range(1, 7)) and res.generations == 6
    assert [r["servo1_deg"] for r in read_rows(run)[:len(done)]] == [r["servo1_deg"] for r in done]
