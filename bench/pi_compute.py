"""Compute the Pi's device layer spends per generation, measured in emulation.

Runs the emulated Pi stack (fake sysfs PWM + fake MPU6050 fed by the MuJoCo world) and
times, per stroke: servo writes (sysfs files), FIFO reads (I2C transfers + decoding), the
estimator, and the emulated world (the simulator and the fake devices, which the real
robot does not pay), beside the stroke's servo time (what the arm takes). Then the
sustained IMU sample rate the read path decodes (FIFO drain at 1 kHz).

    python bench/pi_compute.py [--strokes 20] [--repeats 5]

Prints markdown tables (medians over repeats). On a laptop the driver figures are a lower
bound for a Pi 3 (about 5-10x slower per Python operation); the I2C wire time is
computed from the bytes moved at the Pi's default 100 kHz bus clock.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np


def timed(store: dict, key: str, fn):
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            store[key] = store.get(key, 0.0) + time.perf_counter() - t
    return wrapper


def one_run(strokes: int, seed: int) -> dict[str, float]:
    import onearm.robots.stroke as pi_mod  # the stroke driver calls the estimator
    from onearm.hardware.pwm import SysfsPWM
    from onearm.robots.pi.emulated import emulated_pi_robot

    robot = emulated_pi_robot(seed)
    acc: dict[str, float] = {}
    bus, clock, world = (robot.devices[k] for k in ("bus", "clock", "world"))
    orig_set = SysfsPWM.set_pulse_us
    SysfsPWM.set_pulse_us = timed(acc, "servo", orig_set)
    robot.imu.read_fifo = timed(acc, "fifo", robot.imu.read_fifo)
    orig_est = pi_mod.estimate_stroke
    pi_mod.estimate_stroke = timed(acc, "estimate", orig_est)
    clock.listeners = [timed(acc, "world", f) for f in clock.listeners]
    rng = np.random.default_rng(seed)
    stroke_s = 0.0
    t0 = bus.transfers
    wall = time.perf_counter()
    try:
        for _ in range(strokes):
            out = robot.perform(rng.uniform(0, 180, 2))
            stroke_s += out.duration_s
    finally:
        wall = time.perf_counter() - wall
        SysfsPWM.set_pulse_us = orig_set
        pi_mod.estimate_stroke = orig_est
        robot.close()
    n = strokes
    res = {k: v / n for k, v in acc.items()}
    res["stroke"] = stroke_s / n
    res["total"] = wall / n
    res["transfers"] = (bus.transfers - t0) / n
    return res


def fifo_rate(seconds: float = 2.0) -> float:
    from onearm.hardware.fakes import EmulatedClock, FakeMPU6050Bus, at_rest
    from onearm.hardware.mpu6050 import MPU6050

    bus = FakeMPU6050Bus(at_rest(), gyro_noise_rads=1e-3)
    clock = EmulatedClock()
    clock.listeners.append(bus.advance_to)
    imu = MPU6050(bus, sleep=clock.sleep, sample_rate_hz=1000)
    imu.start_fifo()
    got, spent = 0, 0.0
    while got < seconds * 1000:
        clock.sleep(0.02)  # 20 frames arrive between drains, as during a stroke
        t = time.perf_counter()
        a, _ = imu.read_fifo()
        spent += time.perf_counter() - t
        got += len(a)
    return got / spent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--strokes", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    runs = [one_run(args.strokes, seed) for seed in range(args.repeats)]
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    rates = [fifo_rate() for _ in range(args.repeats)]
    # bytes on the wire per stroke: 12-byte frames at 200 Hz, plus ~4 bytes of overhead
    # per transfer (address, register, repeated start); 9 bits per byte at 100 kHz
    frames = med["stroke"] * 200
    wire_s = (frames * 12 + med["transfers"] * 4) * 9 / 100e3
    print(f"Machine: {platform.machine()} {platform.processor() or ''} Python "
          f"{platform.python_version()}; {args.strokes} random strokes x {args.repeats} "
          "repeats, medians\n")
    print("| per generation (one stroke) | ms |")
    print("|---|---:|")
    print(f"| stroke's servo time (emulated, the arm moving and resting) | {1e3 * med['stroke']:.0f} |")
    print(f"| servo writes (sysfs duty_cycle/enable) | {1e3 * med.get('servo', 0):.2f} |")
    print(f"| FIFO reads (I2C transfers + decode, fake bus) | {1e3 * med.get('fifo', 0):.2f} |")
    print(f"| estimator (onearm.sensing.estimate) | {1e3 * med.get('estimate', 0):.2f} |")
    print(f"| I2C wire time at 100 kHz (computed, {med['transfers']:.0f} transfers) | {1e3 * wire_s:.1f} |")
    print(f"| emulated world (MuJoCo + fake devices; not on the Pi) | {1e3 * med.get('world', 0):.1f} |")
    print(f"| wall time of the emulated generation | {1e3 * med['total']:.1f} |")
    print()
    print("| IMU read path | samples/s |")
    print("|---|---:|")
    print(f"| sustained FIFO decode (1 kHz source, 20 ms drains), median | {statistics.median(rates):,.0f} |")


if __name__ == "__main__":
    main()
