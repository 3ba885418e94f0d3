"""The MuJoCo robot: still arm stays still, a known stroke crawls, determinism, limits."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from onearm.robots.base import Robot  # noqa: E402
from onearm.robots.sim.physics import SimPhysics
from onearm.robots.sim.robot import SimRobot  # noqa: E402

GOOD = (150.0, 165.0)  # a good stroke of the model (about 5.6 cm; docs/simulator.md)


def test_is_a_robot():
    with SimRobot(seed=0) as r:
        assert isinstance(r, Robot)
        assert r.n_servos == 2


def test_still_arm_leaves_robot_still():
    r = SimRobot(seed=0, trace=False)
    home = r.physics.home_deg.copy()
    x0 = r.physics.chassis_pose()
    for _ in range(10):
        o = r.perform(home)
        assert abs(o.true_dx_cm) < 0.1 and abs(o.true_dy_cm) < 0.1
    x1 = r.physics.chassis_pose()
    assert np.hypot(x1[0] - x0[0], x1[1] - x0[1]) < 1e-3  # < 1 mm in total
    assert abs(np.rad2deg(x1[2] - x0[2])) < 0.1


def test_known_stroke_crawls_forward_consistently():
    r = SimRobot(seed=0, trace=False)
    dx = [r.perform(GOOD).true_dx_cm for _ in range(4)]
    assert min(dx) > 3.0  # cm per stroke
    assert max(dx) - min(dx) < 0.3  # not reset between strokes, yet consistent


def test_strokes_differ_in_how_far_they_go():
    r = SimRobot(seed=0, trace=False)
    start = r.get_state()
    far = r.perform([170.0, 170.0]).true_dx_cm
    r.set_state(start)
    near = r.perform([120.0, 150.0]).true_dx_cm
    r.set_state(start)
    none = r.perform([140.0, 90.0]).true_dx_cm  # tip down, no sweep: no crawl (the
    # shoulder pressing the tip down shoves the robot back by under a centimetre)
    assert far > 5.0 and 0.5 < near < 3.0 and abs(none) < 1.0


def test_same_seed_same_trajectory_bitwise():
    def run():
        r = SimRobot(seed=7)
        outs = [r.perform(a) for a in ([100, 150], [150, 165], [30, 60])]
        return [(o.dx_cm, o.dy_cm, o.dheading_deg, o.true_dx_cm, o.true_dy_cm,
                 o.true_dheading_deg, o.trace["x_m"]) for o in outs]

    assert run() == run()


def test_get_state_set_state_continues_identically():
    a = SimRobot(seed=3, trace=False)
    a.perform([120, 150])
    state = json.loads(json.dumps(a.get_state()))
    ref = [a.perform(s) for s in ([150, 165], [90, 120])]
    b = SimRobot(seed=99, trace=False)
    b.set_state(state)
    got = [b.perform(s) for s in ([150, 165], [90, 120])]
    for o, p in zip(ref, got):
        assert (o.dx_cm, o.true_dx_cm, o.true_dheading_deg) == (p.dx_cm, p.true_dx_cm, p.true_dheading_deg)


def test_limits_come_from_the_model():
    ph = SimPhysics()
    m = ph.model
    act = [m.actuator("shoulder").id, m.actuator("elbow").id]
    expect = np.rad2deg(m.actuator_ctrlrange[act]) + 90.0  # the commanded travel
    np.testing.assert_allclose(ph.limits_deg, expect)
    joint = np.rad2deg(m.jnt_range[[m.joint("shoulder").id, m.joint("elbow").id]]) + 90.0
    assert np.all(joint[:, 0] < expect[:, 0]) and np.all(joint[:, 1] > expect[:, 1])
    np.testing.assert_allclose(SimRobot().limits_deg, [[0, 180], [0, 180]])


def test_out_of_range_commands_are_clamped():
    r = SimRobot(seed=0, trace=False)
    o = r.perform([-500.0, 999.0])
    assert np.all(o.angles_deg >= r.limits_deg[:, 0] - 3)
    assert np.all(o.angles_deg <= r.limits_deg[:, 1] + 3)
    assert np.all(np.isfinite(r.physics.data.qpos))


def test_nan_commands_hold_pose():
    r = SimRobot(seed=0, trace=False)
    o = r.perform([np.nan, np.nan])
    assert np.all(np.isfinite(r.physics.data.qpos))
    assert abs(o.true_dx_cm) < 0.01
    np.testing.assert_allclose(o.angles_deg, r.physics.home_deg, atol=2.0)


def test_trace_is_json_and_drawable():
    o = SimRobot(seed=0).perform(GOOD)
    tr = json.loads(json.dumps(o.trace))
    n = len(tr["time_s"])
    assert 40 <= n <= 80  # ~50 Hz over ~1.1 s
    for k in ("x_m", "y_m", "yaw_deg", "shoulder_deg", "elbow_deg", "tip_xyz_m",
              "shoulder_xyz_m", "elbow_xyz_m", "phase"):
        assert len(tr[k]) == n


def test_the_imu_at_rest_reads_gravity_and_no_rotation():
    ph = SimPhysics()
    ph.set_targets_deg(ph.home_deg)
    samples = []
    every = round(0.002 / ph.dt)  # a sample every 2 ms (500 Hz), whatever the step
    ph.advance(0.2, lambda k: samples.append(ph.read_imu()) if (k + 1) % every == 0 else None)
    acc, gyr = (np.array([s[i] for s in samples]) for i in (0, 1))
    assert acc.shape == (100, 3) and gyr.shape == (100, 3)
    np.testing.assert_allclose(acc.mean(axis=0), [0, 0, 9.81], atol=0.05)
    np.testing.assert_allclose(gyr, 0, atol=1e-3)


# --- strokes end still (gaits.StrokeTiming.wait_still), the IMU follows the integrated motion


def test_a_stroke_ends_with_the_robot_at_rest():
    r = SimRobot(seed=0)
    o = r.perform((180.0, 180.0))  # the hardest shove of the grid
    assert np.linalg.norm(r.physics.data.qvel[:6]) < 1e-3  # m/s, rad/s: at rest
    x = np.asarray(o.trace["x_m"])
    assert np.all(np.abs(np.diff(x[-5:])) < 1e-5)  # the last 0.1 s of the trace: still
    assert abs(o.dx_cm - o.true_dx_cm) < 0.5


def test_not_still_within_max_settle_is_unmeasurable():
    from onearm.robots.stroke import StrokeTiming

    # judged right after the arm's return move, before anything could settle
    hasty = StrokeTiming(settle_s=0.0, settle_end_s=0.0, rest_end_s=0.05, max_settle_s=0.05)
    r = SimRobot(seed=0, trace=False, gait=hasty)
    o = r.perform((170.0, 60.0))  # the arm is still swinging back when it is judged
    assert np.isnan(o.dx_cm) and np.isnan(o.dy_cm) and np.isnan(o.dheading_deg)
    assert np.isfinite(o.true_dx_cm)
    fresh = SimRobot(seed=0, trace=False, gait=StrokeTiming(max_settle_s=0.2))
    good = fresh.perform(GOOD)  # a stroke that settles in time is measured as usual
    assert np.isfinite(good.dx_cm)


@pytest.mark.slow
def test_no_gross_estimate_errors_over_random_strokes():
    r = SimRobot(seed=4, trace=False)
    rng = np.random.default_rng(4)
    err = []
    for _ in range(100):
        o = r.perform(rng.uniform(r.limits_deg[:, 0], r.limits_deg[:, 1]))
        if np.isfinite(o.dx_cm):
            err.append(abs(o.dx_cm - o.true_dx_cm))
    assert len(err) >= 95  # unmeasurable strokes are rare
    assert max(err) < 3.0  # cm: no gross errors (docs/simulator.md: max ~0.2 cm)
    assert np.median(err) < 0.1


def test_clean_imu_integrates_to_the_chassis_motion():
    """With a noise-free, bias-free IMU the estimate of good strokes is within 0.15 cm:
    read_imu is the integrated motion's, not MuJoCo's explicit qacc (-0.7 cm bias). What
    is left is mostly the IMU's lever arm (it sits 1.5 cm behind, 4.8 cm above the
    chassis origin, and the chassis pitches while the arm lifts its front)."""
    from onearm.sensing.mpu6050_spec import MPU6050Config

    clean = MPU6050Config(accel_noise_ug_rthz=0, gyro_noise_dps_rthz=0, accel_bias_mg=0,
                          gyro_bias_dps=0)
    r = SimRobot(seed=0, trace=False, imu=clean)
    for cmd in (GOOD, (145.0, 165.0), (120.0, 150.0)):
        o = r.perform(cmd)
        assert abs(o.dx_cm - o.true_dx_cm) < 0.15
        assert abs(o.dy_cm - o.true_dy_cm) < 0.1
        assert abs(o.dheading_deg - o.true_dheading_deg) < 0.05
