"""Builds the robot, angle map and task a RunConfig asks for (:func:`build`). Optional
dependencies are imported here, only for the robot that needs them."""

from __future__ import annotations

from typing import Any

import numpy as np

from onearm.config import RunConfig
from onearm.errors import BadInput, require
from onearm.angles import AngleMap
from onearm.robots.base import Robot
from onearm.robots.kinematic import KinematicRobot
from onearm.robots.pi.robot import PiRobot
from onearm.tasks.base import Task
from onearm.tasks.physical import MOTION_STREAK, Crawl, Turn
from onearm.tasks.target import TargetAngles

#: Offset of the robot's own generator (sensor noise) from the run's seed, so that the
#: learner's draws and the robot's never share a stream.
ROBOT_STREAM = 1


def build(config: RunConfig) -> tuple[AngleMap, Robot, Task]:
    """The angle map, robot and task a config asks for (the robot closed if the others
    cannot be made)."""
    robot = make_robot(config)
    try:
        amap = make_angle_map(config, robot)
        return amap, robot, make_task(config, amap)
    except BaseException:
        robot.close()
        raise


def make_robot(config: RunConfig) -> Robot:
    if config.robot == "kinematic":
        return KinematicRobot()
    if config.robot == "sim":
        require("mujoco", "sim")
        from onearm.robots.sim.params import load_robot_config
        from onearm.robots.sim.robot import SimRobot

        params = load_robot_config(config.robot_config, config.variant)
        return SimRobot(rng=np.random.default_rng([config.seed, ROBOT_STREAM]), params=params)
    if config.robot == "pi":
        if config.emulate:
            from onearm.robots.pi.emulated import (
                emulated_pi_robot,  # imports the simulator
            )

            return emulated_pi_robot(seed=config.seed, config=config.robot_config)
        if not config.robot_config:
            raise BadInput("--robot pi needs --robot-config FILE.toml (servo calibration and "
                           "wiring; start from examples/pi.toml), or --emulate")
        return PiRobot.from_config(config.robot_config)
    raise BadInput(f"robot {config.robot!r} is unknown: use kinematic, sim or pi")


def robot_meta(config: RunConfig) -> dict[str, Any]:
    """The keys a run's config.json adds for the robot ``config`` makes: a simulated
    robot's record of it (sim, the emulated Pi: :func:`onearm.robots.sim.params.robot_meta`),
    none for the others."""
    from onearm.robots.sim.params import robot_meta as meta_of

    return meta_of(config.robot, config.robot_config, config.variant, config.emulate)


def check_robot(meta: dict[str, Any], config: RunConfig, what: str, given: bool,
                new: str = "start a new run") -> None:
    """BadInput if a sim or emulated Pi run's config.json (``meta``) records another
    simulated robot than ``config`` makes now (:func:`onearm.robots.sim.params.
    check_recorded`; ``what``, ``given`` and ``new`` as there)."""
    from onearm.robots.sim.params import check_recorded, simulated

    sim = simulated(config.robot, config.robot_config, config.variant, config.emulate)
    if sim is not None:
        check_recorded(meta, *sim, what, given, new, emulated=config.robot == "pi")


def unrecorded_build(meta: dict[str, Any], config: RunConfig, what: str) -> str | None:
    """The warning for a sim or emulated Pi run whose config.json (``meta``) does not
    record its build, which may differ from the one ``config`` makes now; None otherwise."""
    from onearm.robots.sim.params import simulated, unrecorded_warning

    sim = simulated(config.robot, config.robot_config, config.variant, config.emulate)
    if sim is None:
        return None
    return unrecorded_warning(meta, sim[0], what, emulated=config.robot == "pi")


def robot_named(config: RunConfig) -> str:
    """The robot ``config`` makes, as the command line names it."""
    if config.robot == "sim":
        return "--robot sim" + (f" --variant {config.variant}" if config.variant else "")
    return f"--robot {config.robot}" + (" --emulate" if config.emulate else "")


def check_made_on(meta: dict[str, Any], run: RunConfig, config: RunConfig, what: str,
                  who: str, new: str) -> str | None:
    """BadInput unless the run whose config.json holds ``meta`` (its config ``run``) was
    made on the robot ``config`` makes, the one command ``who`` drives: the same robot
    (:func:`robot_named`) and, on a simulated one (sim, the emulated Pi), the one the
    run records (:func:`check_robot`, as ``--resume`` checks it). ``what`` names the run
    and how it is given, ``new`` the fix. For a run that records no simulated robot (made
    before runs did), the warning that it cannot be checked; else None."""
    from onearm.robots.sim.params import DEFAULT_BUILD_CHANGED, RECORD_KEY, simulated

    made, drives = robot_named(run), robot_named(config)
    if made != drives:
        other = f", or {who} with {made}" if run.robot != "sim" or not run.variant else ""
        raise BadInput(f"{what}: made on {made}, and {who} drives {drives}: {new}{other}")
    check_robot(meta, config, what, config.robot == "sim" and config.robot_config is not None,
                new)
    if RECORD_KEY in meta or simulated(config.robot, config.robot_config,
                                       emulate=config.emulate) is None:
        return None
    build = (f"--robot-config {config.robot_config}" if config.robot == "sim"
             and config.robot_config is not None else "the default build")
    return (f"warning: {what}: its config.json does not record the robot it was made on (a "
            f"run from before runs recorded it), so {who} cannot check that it was made on "
            f"{build}, which {who} drives (the default build was the straight one until "
            f"{DEFAULT_BUILD_CHANGED}): if it was not, {new}")


def make_angle_map(config: RunConfig, robot: Robot) -> AngleMap:
    if config.angle_range == "servo" and config.robot != "kinematic":
        lim = np.asarray(robot.limits_deg, dtype=float)
        return AngleMap(tuple(lim[:, 0]), tuple(lim[:, 1]))
    return AngleMap.preset(config.angle_range, robot.n_servos)


def make_task(config: RunConfig, amap: AngleMap) -> Task:
    """The task ``config`` asks for (target angles through ``amap``, crawl or turn)."""
    if config.task == "target":
        return TargetAngles(config.target, config.tolerance, amap)
    if config.robot == "kinematic":
        raise BadInput(f"task {config.task!r} needs a robot that moves: use --robot sim "
                       "(or pi); the kinematic robot only sets angles")
    streak = MOTION_STREAK if config.input_mode == "motion" else 1
    if config.task == "crawl":
        return Crawl(config.required_dx_cm, config.tolerance, config.heading_tolerance_deg,
                     config.gradient, config.probe_step, config.patience, streak)
    return Turn(config.turn_deg, config.tolerance, config.gradient, config.probe_step, streak)
