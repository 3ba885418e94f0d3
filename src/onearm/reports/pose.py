"""The robot's side and top view geometry, from a run's records: the arm's points per trace
sample (traced by the simulator, or worked out from the servo angles for the real robot),
the chassis outline from assets/onearm.xml. Shared by the animations
(:mod:`onearm.reports.animate`) and the live page (:mod:`onearm.serve`); numpy only.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

CONTACT_Z_M = 0.0075  # the sim's tip-contact threshold (robots/sim/robot.py)

# Chassis drawing (m, chassis frame: origin at axle height, x forward, z up), from
# assets/onearm.xml: plate 16 x 10 cm, the Pi on top, rear wheels r 33 mm, caster r 12 mm.
BODY_XZ = [(-0.08, 0.0025), (0.08, 0.0025), (0.08, 0.0075), (0.028, 0.0075),
            (0.028, 0.046), (-0.058, 0.046), (-0.058, 0.0075), (-0.08, 0.0075)]
SERVO_XZ = [(0.075, 0.010), (0.095, 0.010), (0.095, 0.070), (0.075, 0.070)]
WHEEL = ((-0.055, 0.0), 0.033)
CASTER = ((0.06, -0.021), 0.012)
PLATE_XY = [(-0.08, -0.05), (0.08, -0.05), (0.08, 0.05), (-0.08, 0.05), (-0.08, -0.05)]


@dataclass
class TracedStroke:
    """One traced stroke: world positions per trace sample (m), angles (deg)."""

    generation: int
    kind: str
    number: int  # 0 for the main stroke, 1.. for the probes of its generation
    angles_deg: list[float]
    t: np.ndarray
    chassis: np.ndarray  # (n, 3) x, y, z
    yaw_deg: np.ndarray
    pitch_deg: np.ndarray
    shoulder: np.ndarray  # (n, 3)
    elbow: np.ndarray
    tip: np.ndarray
    contact: np.ndarray  # (n,) bool
    servo_deg: np.ndarray  # (n, 2) servo angles as traced
    phase: list[str]
    posed: bool  # chassis pose traced (sim) or held at the origin (real robot)

    @property
    def n(self) -> int:
        return len(self.t)

    def key_sample(self) -> int:
        """The commanded pose: the last sample of the sweep (else the farthest reach)."""
        sweep = [i for i, p in enumerate(self.phase) if p == "sweep"]
        if sweep:
            return sweep[-1]
        reach = np.linalg.norm(self.tip[:, [0, 2]] - self.shoulder[:, [0, 2]], axis=1)
        return int(np.argmax(reach))


def record_strokes(rec: dict[str, Any]) -> list[TracedStroke]:
    """The traced strokes of one networks.jsonl record, in the order they were made (the
    main stroke numbered 0, its probes and explorations 1, 2, ...)."""
    out, probes = [], 0
    g = int(rec["generation"])
    for s in rec.get("strokes", []):
        tr = s.get("trace")
        if not tr or not tr.get("time_s"):
            continue
        number = 0 if s.get("kind") == "main" else (probes := probes + 1)
        out.append(make_stroke(g, s, number, tr, None if "tip_xyz_m" in tr else arm_geometry()))
    return out


def pose_of_angles(g: int, angles_deg) -> TracedStroke:
    """A one-sample stroke holding the arm at ``angles_deg`` (a robot that traces no
    motion, such as the kinematic one): the chassis at rest at the origin."""
    a = [float(v) for v in angles_deg][:2]
    tr = {"time_s": [0.0], "shoulder_deg": [a[0]], "elbow_deg": [a[1]], "phase": ["pose"]}
    return make_stroke(g, {"kind": "main", "angles_deg": a}, 0, tr, arm_geometry())


def make_stroke(g: int, s: dict[str, Any], number: int, tr: dict[str, Any],
                geometry) -> TracedStroke:
    t = np.asarray(tr["time_s"], dtype=float)
    n = len(t)
    servo = np.column_stack([np.asarray(tr["shoulder_deg"], dtype=float),
                             np.asarray(tr["elbow_deg"], dtype=float)])
    phase = list(tr.get("phase", ["?"] * n))
    if "tip_xyz_m" in tr:  # the simulator: world positions traced
        chassis = np.column_stack([tr["x_m"], tr["y_m"], tr["z_m"]]).astype(float)
        sh, el, tip = (np.asarray(tr[k], dtype=float).reshape(n, 3)
                       for k in ("shoulder_xyz_m", "elbow_xyz_m", "tip_xyz_m"))
        contact = np.asarray(tr.get("tip_contact", tip[:, 2] < CONTACT_Z_M), dtype=bool)
        return TracedStroke(g, s.get("kind", "main"), number, list(s.get("angles_deg", [])), t,
                      chassis, np.asarray(tr["yaw_deg"], dtype=float),
                      np.asarray(tr.get("pitch_deg", np.zeros(n)), dtype=float),
                      sh, el, tip, contact, servo, phase, True)
    sh, el, tip, z0 = arm_points(servo, geometry)
    chassis = np.tile([0.0, 0.0, z0], (n, 1))
    pitch, chassis, sh, el, tip = lifted(chassis, sh, el, tip, z0)
    return TracedStroke(g, s.get("kind", "main"), number, list(s.get("angles_deg", [])), t, chassis,
                  np.zeros(n), pitch, sh, el, tip, tip[:, 2] < CONTACT_Z_M, servo,
                  phase, False)


def lifted(chassis, sh, el, tip, z0: float):
    """Where the arm drawn from the angles alone would put its tip below the ground, the
    robot pitched nose up about its rear wheels' axle until the tip is on the ground (what
    the real robot does: the arm lifts the front). Returns (pitch_deg, chassis, shoulder,
    elbow, tip), all per sample."""
    pivot = np.array([WHEEL[0][0], 0.0, z0])  # the axle, in the world (chassis at rest)
    d = tip - pivot
    r = np.hypot(d[:, 0], d[:, 2])
    phi = np.arctan2(d[:, 2], d[:, 0])
    theta = np.where(tip[:, 2] < 0.0, phi + np.arcsin(np.clip(z0 / r, -1.0, 1.0)), 0.0)
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]

    def turn(p):  # about y through the pivot, as rot() turns chassis points by a pitch
        q = p - pivot
        return pivot + np.column_stack([c[:, 0] * q[:, 0] + s[:, 0] * q[:, 2], q[:, 1],
                                        -s[:, 0] * q[:, 0] + c[:, 0] * q[:, 2]])

    return np.degrees(theta), turn(chassis), turn(sh), turn(el), turn(tip)


@lru_cache(maxsize=1)
def arm_geometry() -> dict[str, Any]:
    """Chassis height, shoulder, elbow and tip offsets (m) and the arm plane's yaw (deg,
    positive to the left) read from assets/onearm.xml: the default build."""
    root = ET.parse(str(resources.files("onearm") / "assets" / "onearm.xml")).getroot()

    def pos(tag: str, name: str) -> np.ndarray:
        el = root.find(f".//{tag}[@name='{name}']")
        return np.array([float(v) for v in el.get("pos").split()])

    arm = root.find(".//body[@name='upper_arm']")
    return {"chassis": pos("body", "chassis"), "shoulder": pos("body", "upper_arm"),
            "elbow": pos("body", "forearm"), "tip": pos("site", "tip"),
            "yaw_deg": float(arm.get("euler", "0 0 0").split()[2])}


def arm_points(servo_deg: np.ndarray, geo) -> tuple[np.ndarray, ...]:
    """Forward kinematics of the arm for a chassis at rest at the origin (servo = joint +
    90 deg; a positive joint angle turns the link down, about the arm plane's own y axis,
    the plane turned ``geo["yaw_deg"]`` about the vertical)."""
    z0 = float(geo["chassis"][2])
    q1 = np.deg2rad(servo_deg[:, 0] - 90.0)
    q2 = q1 + np.deg2rad(servo_deg[:, 1] - 90.0)
    n = len(q1)
    yaw = math.radians(float(geo.get("yaw_deg", 0.0)))
    c, s = math.cos(yaw), math.sin(yaw)
    sh = np.tile(geo["shoulder"] + [0.0, 0.0, z0], (n, 1))
    l1, l2 = float(geo["elbow"][0]), float(geo["tip"][0])
    el = sh + np.column_stack([l1 * c * np.cos(q1), l1 * s * np.cos(q1), -l1 * np.sin(q1)])
    tip = el + np.column_stack([l2 * c * np.cos(q2), l2 * s * np.cos(q2), -l2 * np.sin(q2)])
    return sh, el, tip, z0


def rot(points, yaw_deg: float, pitch_deg: float = 0.0) -> np.ndarray:
    """Chassis-frame points (x, y, z) to world offsets: pitch about y, then yaw about z."""
    p, y = math.radians(pitch_deg), math.radians(yaw_deg)
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return np.asarray(points, dtype=float) @ (rz @ ry).T


def side_xz(shape_xz, s: TracedStroke, i: int) -> np.ndarray:
    pts = np.array([(x, 0.0, z) for x, z in shape_xz])
    w = rot(pts, s.yaw_deg[i], s.pitch_deg[i]) + s.chassis[i]
    return w[:, [0, 2]]


def circle_xz(center_xz, r: float, s: TracedStroke, i: int) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, 25)
    cx, cz = center_xz
    return side_xz([(cx + r * math.cos(t), cz + r * math.sin(t)) for t in a], s, i)


def side_views(s: TracedStroke, samples: list[int]) -> dict[str, list]:
    """The side view (x-z, m, rounded to 0.1 mm) of the chosen samples of a stroke, as
    :func:`side_xz` and :func:`circle_xz` draw them, worked out for all samples at once:
    per sample the closed outlines ``body``, ``servo``, ``wheel``, ``caster`` and the arm
    polyline ``arm`` (shoulder, elbow, tip)."""
    idx = np.asarray(samples, dtype=int)
    p, y = np.deg2rad(s.pitch_deg[idx]), np.deg2rad(s.yaw_deg[idx])
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    zero, one = np.zeros_like(p), np.ones_like(p)
    ry = np.stack([np.stack([cp, zero, sp], -1), np.stack([zero, one, zero], -1),
                   np.stack([-sp, zero, cp], -1)], -2)
    rz = np.stack([np.stack([cy, -sy, zero], -1), np.stack([sy, cy, zero], -1),
                   np.stack([zero, zero, one], -1)], -2)
    rot_n = rz @ ry  # (n, 3, 3), as rot() per sample
    a = np.linspace(0, 2 * np.pi, 25)

    def shape(xz) -> list:
        pts = np.array([(x, 0.0, z) for x, z in xz])
        w = np.einsum("nij,pj->npi", rot_n, pts) + s.chassis[idx][:, None, :]
        return np.round(w[..., [0, 2]], 4).tolist()

    def circle(center, r: float) -> list:
        return shape([(center[0] + r * math.cos(t), center[1] + r * math.sin(t)) for t in a])

    arm = np.stack([s.shoulder[idx], s.elbow[idx], s.tip[idx]], 1)[..., [0, 2]]
    return {"body": shape(BODY_XZ), "servo": shape(SERVO_XZ), "wheel": circle(*WHEEL),
            "caster": circle(*CASTER), "arm": np.round(arm, 4).tolist()}
