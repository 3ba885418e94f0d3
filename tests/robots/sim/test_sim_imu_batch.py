"""The simulator's fast paths give what the plain ones do, to the bit: IMU samples taken
per tick and read in one pass against read_imu at each sample, the vectorised quaternion
rotation against MuJoCo's, the estimator's rotations against a loop of single steps."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from onearm.robots.sim.params import make_params  # noqa: E402
from onearm.robots.sim.physics import SimPhysics, _rot_vec_quat  # noqa: E402
from onearm.sensing.estimate import _rotations  # noqa: E402


@pytest.mark.parametrize("variant", [0, 3])  # variant 3: a misaligned (rotated) IMU site
def test_batched_imu_samples_equal_read_imu(variant):
    p = make_params(variant)
    one, many = SimPhysics(params=p), SimPhysics(params=p)
    got, want = [], []
    for target in ([150.0, 40.0], [60.0, 160.0]):
        for ph in (one, many):
            ph.set_targets_deg(target)
        for k in range(40):  # 40 samples, 2 ticks apart, the first right after the reset
            one.advance(2 * one.dt)
            want.append(np.concatenate(one.read_imu()))
            many.advance(2 * many.dt)
            many.sample_imu()
        f, w = many.imu_samples()
        got.extend(np.hstack((f, w)))
    assert np.array_equal(np.array(got), np.array(want))
    assert many.get_state() == one.get_state()  # the IMU's interval carried the same
    assert many.imu_samples()[0].shape == (0, 3)  # nothing twice


def test_rot_vec_quat_is_mujocos_to_the_bit():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[0] = (1.0, 0.0, 0.0, 0.0)  # the identity copies the vector
    v = rng.normal(size=(500, 3)) * 10
    v[0] = (-0.0, 1.0, -2.0)
    ref = np.empty((500, 3))
    for i in range(500):
        mujoco.mju_rotVecQuat(ref[i], v[i], q[i])
    out = _rot_vec_quat(v, q)
    assert out.tobytes() == ref.tobytes()


def test_rotations_equal_the_step_by_step_product():
    rng = np.random.default_rng(1)
    gyro = rng.normal(0, 1.0, (300, 3))
    gyro[100:120] = 0.0  # no turn: the first-order branch
    dt = 0.002
    R = np.eye(3)
    want = [R]
    for k in range(1, len(gyro)):
        w = 0.5 * (gyro[k] + gyro[k - 1]) * dt
        t = np.linalg.norm(w)
        K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        dR = np.eye(3) + K if t < 1e-12 else (
            np.eye(3) + np.sin(t) / t * K + (1 - np.cos(t)) / t**2 * (K @ K))
        R = R @ dR
        want.append(R)
    assert np.array_equal(_rotations(gyro, dt), np.array(want))
    assert _rotations(gyro[:1], dt).shape == (1, 3, 3)


def test_site_rotation_is_the_matrix_product_and_the_same_for_one_row_or_many():
    from onearm.robots.sim.physics import _times

    rng = np.random.default_rng(2)
    rows, m = rng.normal(size=(40, 3)), rng.normal(size=(3, 3))
    many = _times(rows, m)
    assert np.allclose(many, rows @ m, rtol=0, atol=1e-14)
    assert all(_times(rows[i:i + 1], m).tobytes() == many[i].tobytes() for i in range(40))
