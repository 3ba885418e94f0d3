"""The MuJoCo model of the one-armed robot: servos, contacts, the IMU site and the ground truth."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import resources
from typing import Any

import numpy as np

from onearm.errors import BadInput, require
from onearm.robots.sim.params import SimParams, nominal
from onearm.servo_spec import NO_LOAD_RADS, SG90

SERVO_OFFSET_DEG = 90.0  # servo angle = joint angle + 90 (see module doc)

SERVOS = ("shoulder", "elbow")

#: The SG90's datasheet figures at its rated 4.8 V (also in assets/onearm.xml's dcmotor).
RATED_V = 4.8
STALL_NM = 0.1765          # 1.8 kg cm
US_PER_DEG = SG90.us_per_deg   # the SG90's pulse map (500-2400 us over 180 deg), us per deg

#: Physics steps (of the model's ``timestep``, 0.25 ms of semi-implicit Euler) taken as
#: one step of :data:`AIR_INTEGRATOR` while the tip is clear of the floor
#: (``SimPhysics.advance(..., coarse=True)``): the arm swings in the air and the chassis
#: rests on its wheels and caster, smooth motion a 2 ms RK4 step resolves, while the
#: tip's contact needs the short step (bench/sim_timestep.py checks the whole stroke grid
#: with both steps halved).
AIR_TICKS = 8
#: The integrator of those coarse steps (MuJoCo's ``mjtIntegrator``; the model's own,
#: ``Euler``, makes the fine steps near the floor).
AIR_INTEGRATOR = 1  # mjINT_RK4
#: The tip counts as clear when its lowest point is this far above the floor, m (at most
#: ~1.5 m/s x 3 ms travel before the next check: the coarse step never starts a contact).
AIR_CLEARANCE_M = 0.008


def motor_line(stall_nm: float, no_load_rads: float, friction_nm: float,
               damping_nms: float) -> tuple[float, float]:
    """The motor's own (stall torque N m, no-load speed rad/s) for which the output shaft,
    after the gear train's Coulomb ``friction_nm`` and viscous ``damping_nms``, gives the
    datasheet's ``stall_nm`` (torque at the horn, just moving) and ``no_load_rads`` (free
    speed of the horn): tau_m(w) = S (1 - w / W) with S = stall + friction and
    S (1 - no_load / W) = damping no_load + friction."""
    s = stall_nm + friction_nm
    loss = damping_nms * no_load_rads + friction_nm
    if loss >= s:
        raise BadInput(f"servo: gear losses {loss:.4g} N m at the no-load speed exceed the motor's "
                       f"{s:.4g} N m: give a smaller gear_friction_nm or gear_damping_nms")
    return s, no_load_rads / (1.0 - loss / s)


def model_path() -> str:
    return str(resources.files("onearm") / "assets" / "onearm.xml")


def model_xml(params: SimParams | None = None, xml_path: str | None = None) -> str:
    """The MJCF text of the robot with ``params`` written into it (see params.py).

    Masses go to the named geoms, frictions to the contact geoms (times the floor
    scale), the supply voltage to the dcmotor's controller ``Vmax``, the torque scale to
    its nominal stall torque (and the matching back-EMF term ``kd = stall / w0``),
    the backlash to the play joints' range, the gear friction to the servo joints'
    ``frictionloss``, the contact time constant to every contact's ``solref``, the IMU
    misalignment to the ``imu`` site's orientation."""
    p = params or nominal()
    root = ET.parse(xml_path or model_path()).getroot()

    def find(tag, name):
        el = root.find(f".//{tag}[@name='{name}']")
        if el is None:
            raise BadInput(f"model: no {tag} named {name!r}: use the packaged onearm.xml")
        return el

    for geom, key in (("plate", "mass_plate_kg"), ("powerbank", "mass_powerbank_kg"),
                      ("pi", "mass_pi_kg"), ("battery9v", "mass_battery_kg"),
                      ("upper_arm", "mass_upper_arm_kg"), ("forearm", "mass_forearm_kg"),
                      ("elbow_servo", "mass_servo_kg")):
        find("geom", geom).set("mass", repr(p[key]))
    # the shoulder servo geom carries its bracket too (6 g, see the model)
    find("geom", "shoulder_servo").set("mass", repr(p["mass_servo_kg"] + 0.006))
    fs = p["floor_friction_scale"]
    for geom, key in (("tip", "tip_friction"), ("wheel_left", "wheel_friction"),
                      ("wheel_right", "wheel_friction"), ("caster", "caster_friction")):
        el = find("geom", geom)
        rest = el.get("friction").split()[1:]
        el.set("friction", " ".join([repr(p[key] * fs)] + rest))
    for j in ("wheel_left", "wheel_right"):
        find("joint", j).set("frictionloss", repr(p["axle_friction_nm"]))
    tc = repr(p["contact_timeconst_s"])
    for el in root.iter("geom"):
        if el.get("class") == "contact" or el.get("name") == "floor":
            el.set("solref", f"{tc} 1")
    servo = root.find(".//default[@class='servo']")
    stall, w0 = motor_line(STALL_NM * p["torque_scale"], NO_LOAD_RADS, p["gear_friction_nm"],
                           p["gear_damping_nms"])
    servo.find("dcmotor").set("nominal", f"{RATED_V!r} {stall!r} {w0!r}")
    ctl = servo.find("dcmotor").get("controller").split()
    ctl[0], ctl[2], ctl[5] = repr(p["servo_kp_nm_rad"]), repr(stall / w0), repr(p["supply_voltage_v"])
    servo.find("dcmotor").set("controller", " ".join(ctl))
    joint = servo.find("joint")
    joint.set("frictionloss", repr(p["gear_friction_nm"]))
    joint.set("damping", repr(p["gear_damping_nms"]))
    joint.set("armature", repr(p["armature_kgm2"]))
    half = max(p["backlash_deg"], 1e-3) / 2
    root.find(".//default[@class='play']/joint").set("range", f"{-half!r} {half!r}")
    # the build's geometry (params.GEOMETRY): the arm's mount and its links
    ax, ay, yaw = p["arm_x_m"], p["arm_y_m"], p["arm_yaw_deg"]
    l1, l2 = p["upper_arm_m"], p["forearm_m"]
    arm = find("body", "upper_arm")
    az = arm.get("pos").split()[2]
    arm.set("pos", f"{ax!r} {ay!r} {az}")
    arm.set("euler", f"0 0 {yaw!r}")
    sv = find("geom", "shoulder_servo")
    c, sn = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    sv.set("pos", f"{ax - 0.010 * c!r} {ay - 0.010 * sn!r} {sv.get('pos').split()[2]}")
    sv.set("euler", f"0 0 {yaw!r}")
    find("geom", "upper_arm").set("fromto", f"0 0 0 {l1!r} 0 0")
    find("geom", "elbow_servo").set("pos", f"{l1!r} 0 0")
    find("body", "forearm").set("pos", f"{l1!r} 0 0")
    find("geom", "forearm").set("fromto", f"0 0 0 {l2!r} 0 0")
    find("geom", "tip").set("pos", f"{l2!r} 0 0")
    find("site", "tip").set("pos", f"{l2!r} 0 0")
    r, pt, y = p["imu_misalign_deg"]
    find("site", "imu").set("euler", f"{r!r} {pt!r} {y!r}")
    return ET.tostring(root, encoding="unicode")


def _yaw(q) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))



def _times(rows: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``rows @ m`` for (n, 3) rows and a 3x3 ``m``, each row's sums taken in one fixed
    order (elementwise, no BLAS), so a row's result is the same to the bit however many
    rows are given: a matrix product's kernel may sum in another order for one row than
    for forty, which moved readings by an ulp between :meth:`SimPhysics.read_imu` and
    :meth:`SimPhysics.imu_samples` on some CPUs."""
    return rows[:, :1] * m[0] + rows[:, 1:2] * m[1] + rows[:, 2:3] * m[2]


def _rot_vec_quat(v: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (n, 3) rotated by the unit quaternions ``q`` (n, 4, wxyz): MuJoCo's
    ``mju_rotVecQuat`` for many rows at once, its arithmetic in its order (so the results
    are the same to the bit), the identity quaternion copying the vector as it does."""
    w, x, y, z = q.T
    a, b, c = v.T
    t0 = w * a + y * c - z * b
    t1 = w * b + z * a - x * c
    t2 = w * c + x * b - y * a
    out = np.stack((a + 2 * (y * t2 - z * t1), b + 2 * (z * t0 - x * t2),
                    c + 2 * (x * t1 - y * t0)), axis=1)
    ident = (w == 1) & (x == 0) & (y == 0) & (z == 0)
    if ident.any():
        out[ident] = v[ident]
    return out


class SimPhysics:
    """The MuJoCo robot driven by servo targets; raw IMU values out (see module doc).

    The physics is deterministic; sensor noise is added by the MPU6050 model, not here.

    Args:
        xml_path: MJCF file; default the packaged ``assets/onearm.xml``.
        params: the robot's physical parameters (:mod:`onearm.robots.sim.params`);
            default the nominal robot.
        timestep_s: override the model's physics step, seconds (for convergence checks).
        air_ticks: physics steps taken as one while the tip is clear of the floor, in
            ``advance(..., coarse=True)`` (default :data:`AIR_TICKS`; 1: never).
    """

    def __init__(self, xml_path: str | None = None, params: SimParams | None = None,
                 timestep_s: float | None = None, air_ticks: int = AIR_TICKS):
        mujoco = require("mujoco", "sim")
        self._mj = mujoco
        self.params = params or nominal()
        self.model = mujoco.MjModel.from_xml_string(model_xml(self.params, xml_path))
        if timestep_s is not None:
            self.model.opt.timestep = float(timestep_s)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in SERVOS])
        self._play = np.array([m.jnt_qposadr[m.joint(n + "_play").id] for n in SERVOS])
        self._act = np.array([m.actuator(n).id for n in SERVOS])
        self._ctrl_lo = m.actuator_ctrlrange[self._act, 0]
        self._ctrl_hi = m.actuator_ctrlrange[self._act, 1]
        # the commanded travel (the servo's 0..180 deg) is the actuator's ctrlrange; the
        # joints themselves turn a little further, to the gear's stop tab
        self.limits_deg = np.rad2deg(m.actuator_ctrlrange[self._act]) + SERVO_OFFSET_DEG
        #: the datasheet's rated speed (4.8 V, no load), deg/s: what open-loop timing assumes
        self.rated_speed_dps = math.degrees(NO_LOAD_RADS)
        self._db_half = math.radians(self.params["deadband_us"] / US_PER_DEG) / 2
        self._qadr_f = [int(a) for a in self._qadr]
        self._act_f = [int(a) for a in self._act]
        self._chassis = m.body("chassis").id
        self._tip = m.site("tip").id
        self._shoulder_body = m.body("upper_arm").id
        self._elbow_body = m.body("forearm").id
        if isinstance(air_ticks, bool) or not isinstance(air_ticks, int) or air_ticks < 1:
            raise BadInput(f"air_ticks = {air_ticks!r} is invalid: give a whole number >= 1")
        self.air_ticks = air_ticks
        tip_geom = m.geom("tip").id
        self._tip_clear_z = float(m.geom_size[tip_geom, 0]) + AIR_CLEARANCE_M
        self._tip_geom = tip_geom
        # the IMU as the integrated motion sees it (see read_imu): site offset and
        # orientation in the chassis frame, the chassis free joint's addresses
        site = m.site("imu").id
        if m.site_bodyid[site] != self._chassis or m.jnt_type[m.body_jntadr[self._chassis]] != 0:
            raise BadInput("model: the imu site must sit on the chassis, which needs a free joint")
        self._site_r = m.site_pos[site].copy()
        self._site_R = np.empty(9)
        mujoco.mju_quat2Mat(self._site_R, m.site_quat[site])
        self._site_R = self._site_R.reshape(3, 3)  # site axes in chassis axes
        self._site_rotated = not np.allclose(self._site_R, np.eye(3))
        jnt = m.body_jntadr[self._chassis]
        self._fq = int(m.jnt_qposadr[jnt])
        self._fv = int(m.jnt_dofadr[jnt])
        self._gravity_f = tuple(float(g) for g in m.opt.gravity)
        self._site_r_f = tuple(float(c) for c in self._site_r)
        self._gravity_row = np.asarray(self._gravity_f)
        self._pending: list[tuple[float, ...]] = []  # sample_imu's states, not yet read
        self._ready: list[tuple[np.ndarray, np.ndarray]] = []  # read, not yet taken
        # views into self.data (its buffers never move), so the per-step code does not
        # build new arrays
        d = self.data
        self._opt = m.opt
        self._qpos, self._ctrl = d.qpos, d.ctrl
        self._tip_xpos = d.geom_xpos[tip_geom]
        self._quat_view = d.qpos[self._fq + 3:self._fq + 7]
        self._vel_view = d.qvel[self._fv:self._fv + 6]
        self._interval = None
        self.ticks, self._align = 0, 0
        self.home_deg = np.zeros(2)
        self.reset()

    # -- state ------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the ``home`` keyframe at the origin, settled."""
        mj = self._mj
        mj.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        self.home_deg = self.servo_deg()
        self.targets_deg = self.home_deg.copy()
        self._set_ctrl_targets()
        mj.mj_forward(self.model, self.data)
        self._mark(reset=True)
        self.advance(0.3)  # let it sit on its contacts
        self.data.time = 0.0

    def _spec(self):
        return self._mj.mjtState.mjSTATE_INTEGRATION

    def get_state(self) -> dict[str, Any]:
        mj = self._mj
        spec = self._spec()
        s = np.empty(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self.model, self.data, s, spec)
        self._flush_imu()  # the IMU's interval up to date
        return {"mj_state": s.tolist(), "targets_deg": self.targets_deg.tolist(),
                "imu_prev": list(self._prev_quat) + list(self._prev_vel),
                "imu_interval": None if self._interval is None
                else [self._interval[0], *self._interval[1]]}

    def set_state(self, state: dict[str, Any]) -> None:
        mj = self._mj
        s = np.asarray(state["mj_state"], dtype=float)
        mj.mj_setState(self.model, self.data, s, self._spec())
        self.targets_deg = np.asarray(state["targets_deg"], dtype=float)
        self._set_ctrl_targets()
        mj.mj_forward(self.model, self.data)
        prev = state.get("imu_prev")
        self._mark(reset=True)
        if prev is not None:
            self._prev_quat = [float(c) for c in prev[:4]]
            self._prev_vel = [float(c) for c in prev[4:]]
            self._prev_t = float(self.data.time) - self.dt
        iv = state.get("imu_interval")
        if iv is not None:
            self._interval = (float(iv[0]), tuple(float(c) for c in iv[1:]))

    # -- servos -----------------------------------------------------------------------
    def clamp_deg(self, angles_deg) -> np.ndarray:
        """Clamp to the servo range; NaN entries keep the current target."""
        a = np.asarray(angles_deg, dtype=float).reshape(-1)
        if a.shape != (2,):
            raise BadInput(f"servo angles {list(a)}: give 2 angles (shoulder, elbow), degrees")
        a = np.where(np.isfinite(a), a, self.targets_deg)
        return np.clip(a, self.limits_deg[:, 0], self.limits_deg[:, 1])

    def set_targets_deg(self, angles_deg) -> np.ndarray:
        """Command the servos (degrees, 0..180); returns the targets after clamping."""
        self.targets_deg = self.clamp_deg(angles_deg)
        self._set_ctrl_targets()
        return self.targets_deg.copy()

    def _set_ctrl_targets(self) -> None:
        t = np.clip(np.deg2rad(self.targets_deg - SERVO_OFFSET_DEG), self._ctrl_lo, self._ctrl_hi)
        self._target_rad = [float(v) for v in t]

    def servo_deg(self) -> np.ndarray:
        """Angles of the arm's links (output shaft + gear play), servo degrees."""
        q = self.data.qpos
        return np.rad2deg(q[self._qadr] + q[self._play]) + SERVO_OFFSET_DEG

    # -- stepping ---------------------------------------------------------------------
    def align(self) -> None:
        """Start coarse steps (:meth:`advance`) on whole multiples of ``air_ticks`` from now."""
        self._align = self.ticks

    def advance(self, duration_s: float, record=None, coarse: bool = False) -> int:
        """Simulate ``duration_s`` seconds (whole steps of ``dt``); ``record(k)`` after each.

        With ``coarse``, ``air_ticks`` steps are taken as one step of ``air_ticks * dt``
        whenever the tip is clear of the floor (by ``AIR_CLEARANCE_M``) and the tick count
        since :meth:`align` is a multiple of ``air_ticks``; ``record`` is then called for
        each tick the step covered, after it (so a caller that reads the IMU only every
        ``air_ticks`` ticks from its ``align`` sees the same intervals)."""
        # the hot loop of the simulator, locals only. Before every step, the SG90's
        # deadband: within +-half the deadband of the target the controller gives no drive
        # (its set-point is the shaft's own angle, so the drive voltage (R/K) kp
        # (set-point - angle) is zero and the shorted motor brakes); outside it the
        # set-point is the target (see the dcmotor in assets/onearm.xml)
        step, m, d, opt = self._mj.mj_step, self.model, self.data, self._opt
        n = max(0, int(round(duration_s / self.dt)))
        air = self.air_ticks if coarse else 1
        dt, big_dt, zc = self.dt, air * self.dt, self._tip_clear_z
        fine_int, air_int = int(opt.integrator), AIR_INTEGRATOR
        q, ctrl, tip, h = self._qpos, self._ctrl, self._tip_xpos, self._db_half
        (qa, qb), (ca, cb) = self._qadr_f, self._act_f
        ticks, align = self.ticks, self._align
        k = 0
        try:
            while k < n:
                ta, tb = self._target_rad
                a, b = q[qa], q[qb]
                ctrl[ca] = a if abs(ta - a) <= h else ta
                ctrl[cb] = b if abs(tb - b) <= h else tb
                if self._interval is None and not self._pending:
                    self._mark()
                if air > 1 and n - k >= air and (ticks - align) % air == 0 and tip[2] > zc:
                    opt.timestep, opt.integrator = big_dt, air_int
                    step(m, d)
                    opt.timestep, opt.integrator = dt, fine_int
                    covered = air
                else:
                    step(m, d)
                    covered = 1
                if record is None:
                    ticks += covered
                    k += covered
                    continue
                for _ in range(covered):
                    ticks += 1
                    self.ticks = ticks
                    record(k)
                    k += 1
        finally:
            self.ticks = ticks
        return n

    def _mark(self, reset: bool = False) -> None:
        """Remember the chassis orientation, velocity and time before a step (for the first
        read_imu after a reset)."""
        if reset:
            self.ticks, self._align, self._interval = 0, 0, None
            self._pending, self._ready = [], []
        self._prev_quat = self._quat_view.tolist()
        self._prev_vel = self._vel_view.tolist()
        self._prev_t = float(self.data.time)

    def _site_velocities(self, quat: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """World velocities (n, 3) of the IMU site for free-joint states (quat (n, 4) wxyz;
        vel (n, 6): world linear velocity of the chassis origin, then angular velocity in
        the chassis frame, MuJoCo's free-joint convention)."""
        rx, ry, rz = self._site_r_f
        wx, wy, wz = vel[:, 3], vel[:, 4], vel[:, 5]
        u = np.stack((wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx), axis=1)
        return vel[:, :3] + _rot_vec_quat(u, quat)  # w x r, chassis frame, to world

    def sample_imu(self) -> None:
        """Take an IMU sample now: remember the time and the chassis state;
        :meth:`imu_samples` turns the samples taken into readings (the per-tick part of
        :meth:`read_imu`, kept small)."""
        self._pending.append((self.data.time, *self._quat_view.tolist(),
                              *self._vel_view.tolist()))

    def _flush_imu(self) -> None:
        """Readings of the samples taken (see :meth:`read_imu`), for :meth:`imu_samples`."""
        if not self._pending:
            return
        raw = np.array(self._pending)
        self._pending = []
        t1, quat, vel = raw[:, 0], raw[:, 1:5], raw[:, 5:11]
        v1 = self._site_velocities(quat, vel)
        if self._interval is None:
            v_prev = self._site_velocities(np.asarray([self._prev_quat]),
                                           np.asarray([self._prev_vel]))[0]
            t_prev = self._prev_t
        else:
            t_prev, v_prev = self._interval
        self._interval = (float(t1[-1]), tuple(v1[-1].tolist()))
        t0 = np.concatenate(([t_prev], t1[:-1]))
        v0 = np.vstack((np.asarray(v_prev, dtype=float), v1[:-1]))
        h = np.maximum(t1 - t0, 1e-12)[:, None]
        f = (v1 - v0) / h - self._gravity_row  # specific force, world frame
        f_body = _rot_vec_quat(f, quat * np.array([1.0, -1.0, -1.0, -1.0]))
        w_body = vel[:, 3:6].copy()
        if self._site_rotated:
            f_body, w_body = _times(f_body, self._site_R), _times(w_body, self._site_R)
        self._ready.append((f_body, w_body))

    def imu_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The readings (as :meth:`read_imu` gives them, rows in order: specific force
        m/s^2 and rate rad/s, (n, 3) each) of the samples taken by :meth:`sample_imu`
        since the last call."""
        self._flush_imu()
        if not self._ready:
            return np.zeros((0, 3)), np.zeros((0, 3))
        ready, self._ready = self._ready, []
        if len(ready) == 1:
            return ready[0]
        return np.concatenate([f for f, _ in ready]), np.concatenate([w for _, w in ready])

    def read_imu(self) -> tuple[np.ndarray, np.ndarray]:
        """True specific force (m/s^2) and angular velocity (rad/s) at the IMU site, now.

        Both are those of the motion the integrator actually produced: specific force =
        the site's velocity change since the previous sample (or over the last physics
        step, the first time after a reset or set_state) / that interval - gravity, in
        the site frame; rate = the chassis angular velocity now. Read every physics step
        it is the step's mean acceleration; read at a sample rate coarser than the step
        it is the mean over the sample interval, what a sampled accelerometer
        integrates to (a point sample of the last step would alias the contact jolts:
        1 cm of error per good stroke at 1 ms steps and 500 Hz samples). MuJoCo's own
        ``accelerometer``/``gyro`` sensors report the explicit acceleration ``qacc`` at
        the start of the step, which the ``implicitfast`` integrator does not follow
        (its implicit actuator/joint damping couples into the chassis): at the
        off-centre site their double integral missed the chassis motion by ~0.7 cm per
        good stroke (docs/simulator.md). A real accelerometer measures the motion that
        happens, so this one does too. The same as :meth:`sample_imu` then the last row
        of :meth:`imu_samples`."""
        self.sample_imu()
        f, w = self.imu_samples()
        return f[-1], w[-1]

    # -- poses ------------------------------------------------------------------------
    def chassis_pose(self) -> tuple[float, float, float]:
        """Chassis x, y (m, world) and yaw (rad, CCW)."""
        q = self.data.qpos
        return float(q[0]), float(q[1]), _yaw(q[3:7])

    def points(self) -> dict[str, list[float]]:
        """World positions (m) of shoulder, elbow and tip, for drawing."""
        d = self.data
        return {"shoulder": d.xpos[self._shoulder_body].tolist(),
                "elbow": d.xpos[self._elbow_body].tolist(),
                "tip": d.site_xpos[self._tip].tolist()}

