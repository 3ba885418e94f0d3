"""The safe stop holds whatever fails: one test per device fault, on the fake devices
(PWM duty write, PWM enable write, I2C read, stuck bus) and through the command on the
emulated Pi (those and a full disk): every output released, each servo to rest on its
own, the first error reported with the safe stop's after it, the run resumable."""

import errno
import json
import os
from pathlib import Path

import pytest

from onearm.errors import HardwareError
from onearm.hardware.fakes import EmulatedClock, FakeMPU6050Bus, FakePWMTree, at_rest
from onearm.robots.pi.config import load_robot_config
from onearm.robots.pi.robot import PiRobot

EXAMPLE = Path(__file__).parents[3] / "examples" / "pi.toml"
CFGS = load_robot_config(EXAMPLE).servos


def bench_robot(tmp_path):
    tree = FakePWMTree(tmp_path)
    bus = FakeMPU6050Bus(at_rest(), gyro_noise_rads=1e-3, accel_noise_mps2=0.01)
    clock = EmulatedClock()
    clock.listeners += [tree.service, bus.advance_to]
    robot = PiRobot.from_config(EXAMPLE, bus=bus, pwm_root=tree.root, clock=clock)
    return robot, tree, bus, clock


def at(clock, t_s, fault):
    """Run ``fault()`` once, when emulated time first reaches ``t_s``."""
    fired = []

    def listener(t):
        if t >= t_s and not fired:
            fired.append(t)
            fault()

    clock.listeners.append(listener)


def last_pulse(tree, ch):
    return [p for _, c, p in tree.history if c == ch and p > 0][-1]


def at_rest_then_released(tree, ch, cfg):
    s = tree.state(ch)
    return (tree.pulse_us(ch) == 0.0 and not s.enabled and s.duty_ns == 0 and
            last_pulse(tree, ch) == pytest.approx(cfg.pulse_us(cfg.rest_deg), abs=0.01))


def test_a_refused_duty_write_mid_stroke(tmp_path):
    """The shoulder's output refuses its duty_cycle mid-stroke: it is still switched off
    (enable 0), the elbow goes to rest on its own, the stroke's write is the error."""
    robot, tree, bus, clock = bench_robot(tmp_path)
    at(clock, 0.15, lambda: tree.refuse(0, "duty_cycle"))
    with pytest.raises(HardwareError) as e:
        robot.perform([40, 150])
    msg = str(e.value)
    assert msg.startswith("PWM write ") and "pwm0/duty_cycle" in msg.split(";")[0]
    assert "; then the safe stop failed: shoulder not moved to rest" in msg
    assert "shoulder released, a write failed" in msg and msg.endswith("the servos are released")
    assert "\n" not in msg
    s = tree.state(0)
    assert not s.enabled and tree.pulse_us(0) == 0.0  # limp at the width it was stuck at
    assert s.duty_ns / 1000 == pytest.approx(last_pulse(tree, 0))
    assert at_rest_then_released(tree, 1, CFGS[1])
    robot.close()  # the same failures again: already told, nothing raised
    assert bus.asleep


def test_a_refused_enable_write_then_an_i2c_fault(tmp_path):
    """The elbow's enable refuses; then the IMU fails mid-stroke: both servos go to rest,
    the elbow's duty 0 stops its pulses, the IMU's error comes first."""
    robot, tree, bus, clock = bench_robot(tmp_path)
    robot.perform([60, 120])
    tree.refuse(1, "enable")
    at(clock, clock.now() + 0.3, lambda: bus.fail_next(10**6, errno.EIO))
    with pytest.raises(HardwareError) as e:
        robot.perform([40, 150])
    msg = str(e.value)
    assert msg.startswith("MPU6050 at 0x68: read of ") and "EIO" in msg.split(";")[0]
    assert "then the safe stop failed: elbow released, a write failed (PWM write" in msg
    assert "pwm1/enable = 0 failed" in msg and "duty_cycle = 0 written: no pulses" in msg
    assert at_rest_then_released(tree, 0, CFGS[0])
    s = tree.state(1)
    assert s.enabled and s.duty_ns == 0 and tree.pulse_us(1) == 0.0
    assert last_pulse(tree, 1) == pytest.approx(CFGS[1].pulse_us(CFGS[1].rest_deg), abs=0.01)
    robot.close()


def test_an_output_refusing_both_writes_is_named_with_the_fix(tmp_path):
    """The shoulder's output takes no write at all: it cannot be released, which the
    error says with what to do; the elbow still goes to rest and is released."""
    robot, tree, bus, clock = bench_robot(tmp_path)
    at(clock, 0.15, lambda: (tree.refuse(0, "duty_cycle"), tree.refuse(0, "enable")))
    with pytest.raises(HardwareError) as e:
        robot.perform([40, 150])
    msg = str(e.value)
    assert "shoulder NOT released" in msg and "pwm0/enable = 0 failed" in msg
    assert msg.endswith("a servo may still be driven: cut the servos' power")
    assert tree.pulse_us(0) > 0 and at_rest_then_released(tree, 1, CFGS[1])
    robot.close()


def test_a_refused_enable_write_at_close_is_raised(tmp_path):
    robot, tree, *_ = bench_robot(tmp_path)
    robot.perform([60, 120])
    tree.refuse(0, "enable")
    with pytest.raises(HardwareError, match=r"^the safe stop failed: shoulder released, a "
                       r"write failed \(PWM write .*pwm0/enable = 0 failed"):
        robot.close()
    assert tree.pulse_us(0) == 0.0 and at_rest_then_released(tree, 1, CFGS[1])
    robot.close()  # idempotent


@pytest.mark.parametrize("fault", ["i2c read", "stuck bus"])
def test_an_i2c_fault_mid_stroke_is_the_error_reported(tmp_path, fault):
    """The first failed transfer is the error, not the FIFO stop that follows it on the
    same dead bus; both servos at rest, then released; nothing else failed."""
    robot, tree, bus, clock = bench_robot(tmp_path)

    def breaks():
        if fault == "stuck bus":
            bus.stuck = True
        else:
            bus.fail_next(10**6, errno.EIO)

    at(clock, 0.3, breaks)
    with pytest.raises(HardwareError) as e:
        robot.perform([40, 150])
    msg = str(e.value)
    assert msg.startswith("MPU6050 at 0x68: read of ")
    assert ("ETIMEDOUT" if fault == "stuck bus" else "EIO") in msg
    assert "safe stop failed" not in msg
    for ch in (0, 1):
        assert at_rest_then_released(tree, ch, CFGS[ch])
    robot.close()


# --- through the command, on the emulated Pi ------------------------------------------

sim = pytest.mark.needs("mujoco", "sim")
ARGS = ["train", "--robot", "pi", "--emulate", "--task", "crawl", "--distance", "5",
        "--seed", "0", "--no-root-search", "--explore", "4", "--max-generations", "3",
        "--quiet"]
#: the seeded run makes 14 strokes in its 3 generations (not converged: exit 3),
#: generation 1 recorded after 9: a fault in the 10th stroke leaves one generation to
#: resume from and two to make after it
FAULT_STROKE = 10


def records(run):
    rows = (run / "generations.csv").read_text().splitlines()
    i = rows[0].split(",").index("time_s")
    return [r.split(",")[:i] + r.split(",")[i + 1:] for r in rows]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    from onearm.cli.main import main

    run = tmp_path_factory.mktemp("whole") / "run"
    assert main(ARGS + ["--out", str(run)]) == 3
    return records(run)


@sim
@pytest.mark.slow
@pytest.mark.parametrize("fault", ["duty write", "enable write", "i2c read", "stuck bus",
                                   "full disk"])
def test_a_fault_in_a_run_stops_safely_and_the_run_resumes_identically(
        tmp_path, monkeypatch, capsys, uninterrupted, fault):
    from onearm.cli.main import main
    from onearm.robots.pi import emulated

    made = {}
    make = emulated.emulated_pi_robot

    def faulty(*args, **kwargs):
        robot = make(*args, pwm_root=tmp_path / "pwm", **kwargs)
        tree, bus, clock = (robot.devices[k] for k in ("tree", "bus", "clock"))
        made.update(tree=tree)
        perform, n = robot.perform, [0]

        def full(fd):
            raise OSError(errno.ENOSPC, "No space left on device")

        def stroke(angles):
            n[0] += 1
            if n[0] == FAULT_STROKE:
                at(clock, clock.now() + 0.3, {
                    "duty write": lambda: tree.refuse(0, "duty_cycle"),
                    "enable write": lambda: (tree.refuse(1, "enable"),
                                             bus.fail_next(10**6, errno.EIO)),
                    "i2c read": lambda: bus.fail_next(10**6, errno.EIO),
                    "stuck bus": lambda: setattr(bus, "stuck", True),
                    "full disk": lambda: monkeypatch.setattr(os, "fsync", full),
                }[fault])
            return perform(angles)

        robot.perform = stroke
        return robot

    monkeypatch.setattr(emulated, "emulated_pi_robot", faulty)
    run = tmp_path / "run"
    code = main(ARGS + ["--out", str(run)])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    monkeypatch.undo()  # the disk has room again, the devices are healthy
    tree = made["tree"]
    first = {"duty write": "PWM write ", "enable write": "MPU6050 at 0x68: read of ",
             "i2c read": "MPU6050 at 0x68: read of ", "stuck bus": "MPU6050 at 0x68: read of ",
             "full disk": "the disk is full"}[fault]
    assert err.startswith("onearm: error: " + first), err
    if fault == "full disk":
        assert code == 1 and f"free space on the disk that holds {run}" in err
        assert err.endswith(f"then continue with onearm train --resume {run}")
    else:
        assert code == 4
        stop = json.loads((run / "stop.json").read_text())
        assert stop["reason"] == "hardware_fault" and err.endswith(stop["message"])
    if fault == "duty write":  # the faulty output off, the other at rest then off
        assert "then the safe stop failed: shoulder not moved to rest" in err
        assert not tree.state(0).enabled and at_rest_then_released(tree, 1, emulated_servo(1))
    elif fault == "enable write":
        assert "elbow released, a write failed" in err and "pwm1/enable = 0 failed" in err
        assert tree.state(1).duty_ns == 0 and at_rest_then_released(tree, 0, emulated_servo(0))
    else:
        assert "safe stop failed" not in err
        assert all(at_rest_then_released(tree, ch, emulated_servo(ch)) for ch in (0, 1))
    assert not (run / "result.json").exists() and len(records(run)) >= 2  # generation 1 kept
    assert main(["train", "--resume", str(run), "--quiet"]) == 3  # not converged, as it
    assert records(run) == uninterrupted


def emulated_servo(ch):
    """The emulated robot's servo calibration (the simulator's limits and home pose)."""
    from onearm.hardware.servo import ServoConfig
    from onearm.robots.sim.physics import SimPhysics

    ph = SimPhysics()
    return ServoConfig(channel=ch, min_deg=float(ph.limits_deg[ch, 0]),
                       max_deg=float(ph.limits_deg[ch, 1]), rest_deg=float(ph.home_deg[ch]))
