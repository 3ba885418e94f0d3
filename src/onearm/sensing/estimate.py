"""One stroke's displacement and heading change from IMU samples (sim and Pi alike).

Input: accelerometer (specific force, m/s^2, sensor frame) and gyro (rad/s) samples at a
known rate covering one stroke, with the robot at rest for ``rest_start_s`` at the start
and ``rest_end_s`` at the end. Output: dx_cm (forward), dy_cm (left) and dheading_deg
(counter-clockwise) in the level body frame at the stroke's start. The sensor's axes are
the body's (x forward, y left, z up), as mounted on the robot.

Method (strapdown with zero-velocity update):

1. Rest at the start gives the gyro bias (mean rate) and the gravity vector as the
   sensor sees it (mean specific force, which also holds the accel bias).
2. The gyro, bias removed, is integrated into the rotation from the sensor frame now to
   the sensor frame at the start (exact exponential map per sample).
3. Each accel sample is rotated into the start frame and the rest vector subtracted:
   gravity and (to first order) the accel bias go away, linear acceleration remains.
4. Integrated once (trapezoid) to velocity, the velocity is forced to zero at rest and
   its drift over the moving part removed linearly (zero at both ends: ZUPT), then
   integrated again to position.
5. Lever arm: that is the motion of the sensor. The robot's motion is that of its
   chassis origin, ``r`` (``imu_position_m``, the sensor's position from the origin in
   the sensor's axes) away: the origin moved by the sensor's displacement minus
   ``(R_end - I) r``, ``R_end`` the rotation over the stroke from step 2. A pure turn
   about the origin moves the sensor on a circle and the origin not at all.
6. Position and the final forward axis are projected onto the level plane (normal to
   the rest gravity vector): dx, dy along the start forward/left axes; heading change is
   the angle of the forward axis about "up".

Stillness (:class:`onearm.sensing.still.StillRule`): both robots end a stroke only once
the IMU says the robot is still (the ZUPT above assumes it), and report the stroke as
unmeasurable (NaN) if it is not still within the gait's ``max_settle_s``; see
:meth:`onearm.robots.stroke.StrokeTiming.wait_still`.

imufusion's AHRS was measured as an alternative for step 2 and was worse (docs/simulator.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from onearm.errors import BadInput


@dataclass(frozen=True)
class Estimate:
    """Displacement in the level body frame at stroke start: cm, cm, deg (CCW +)."""

    dx_cm: float
    dy_cm: float
    dheading_deg: float


def _rotations(gyro_rads: np.ndarray, dt: float) -> np.ndarray:
    """R[k] maps sensor frame at sample k to the frame at sample 0 (gyro bias-free).

    Each sample's increment is the exponential map (Rodrigues) of the midpoint rate times
    ``dt``, computed for all samples at once; only the running product is a loop."""
    n = len(gyro_rads)
    R = np.empty((n, 3, 3))
    R[0] = np.eye(3)
    if n < 2:
        return R
    w = 0.5 * (gyro_rads[1:] + gyro_rads[:-1]) * dt  # rad turned between samples
    th = np.linalg.norm(w, axis=1)
    K = np.zeros((n - 1, 3, 3))  # cross-product matrices of w
    K[:, 0, 1], K[:, 0, 2] = -w[:, 2], w[:, 1]
    K[:, 1, 0], K[:, 1, 2] = w[:, 2], -w[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -w[:, 1], w[:, 0]
    small = th < 1e-12
    t = np.where(small, 1.0, th)
    dR = (np.eye(3) + (np.sin(t) / t)[:, None, None] * K
          + ((1 - np.cos(t)) / t**2)[:, None, None] * (K @ K))
    dR[small] = np.eye(3) + K[small]  # first order where the angle vanishes
    for k in range(1, n):
        np.matmul(R[k - 1], dR[k - 1], out=R[k])
    return R


def estimate_stroke(accel_ms2, gyro_rads, sample_hz: float, rest_start_s: float,
                    rest_end_s: float, imu_position_m=(0.0, 0.0, 0.0)) -> Estimate:
    """Estimate one stroke (see module doc). Arrays are ``(n, 3)``; rates in Hz, times s;
    ``imu_position_m``: the sensor's position from the chassis origin, m, sensor axes
    (the robot's: the model's ``imu`` site, the Pi config's ``[imu] position_m``)."""
    a = np.asarray(accel_ms2, dtype=float)
    w = np.asarray(gyro_rads, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape != w.shape:
        raise BadInput(f"IMU samples: give accel and gyro as (n, 3) arrays, got {a.shape}, {w.shape}")
    r = imu_position(imu_position_m)
    dt = 1.0 / float(sample_hz)
    n = len(a)
    n0 = max(1, int(round(rest_start_s * sample_hz)))
    n1 = max(1, int(round(rest_end_s * sample_hz)))
    if n0 + n1 >= n:
        raise BadInput(f"IMU samples: {n} samples do not cover rests of {rest_start_s} s + {rest_end_s} s")
    w = w - w[:n0].mean(axis=0)
    g0 = a[:n0].mean(axis=0)
    R = _rotations(w, dt)
    lin = np.einsum("nij,nj->ni", R, a) - g0
    v = np.zeros_like(lin)
    v[1:] = np.cumsum(0.5 * (lin[1:] + lin[:-1]) * dt, axis=0)
    # ZUPT: at rest before n0 and after n - n1; remove the drift linearly in between
    i0, i1 = n0 - 1, n - n1
    v_moving = v[i0:i1 + 1] - v[i0]
    ramp = np.linspace(0.0, 1.0, len(v_moving))[:, None]
    v_moving = v_moving - ramp * v_moving[-1]
    v = np.zeros_like(v)
    v[i0:i1 + 1] = v_moving
    p = np.zeros_like(v)
    p[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)
    d = p[-1] - (R[-1] - np.eye(3)) @ r  # the chassis origin's displacement (lever arm)
    up = g0 / np.linalg.norm(g0)
    fwd = np.array([1.0, 0.0, 0.0]) - up[0] * up
    fwd /= np.linalg.norm(fwd)
    left = np.cross(up, fwd)
    f_end = R[-1] @ np.array([1.0, 0.0, 0.0])
    f_end = f_end - (f_end @ up) * up
    dpsi = np.arctan2(np.cross(fwd, f_end) @ up, fwd @ f_end)
    return Estimate(float(100 * d @ fwd), float(100 * d @ left), float(np.rad2deg(dpsi)))


def imu_position(v) -> np.ndarray:
    """The IMU's position ``[x, y, z]`` (m, from the chassis origin in the sensor's axes,
    within 1 m) as an array, or BadInput naming the value and the fix."""
    try:
        r = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        r = np.full(1, np.nan)
    if r.shape != (3,) or not np.all(np.isfinite(r)) or np.any(np.abs(r) > 1.0):
        raise BadInput(f"IMU position (position_m) {v!r} is invalid: give [x, y, z], m from "
                       "the chassis origin in the sensor's axes (within 1 m), e.g. "
                       "[-0.015, 0.0, 0.048]")
    return r
