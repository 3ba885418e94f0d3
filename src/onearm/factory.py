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
    """The keys a run's config.json adds for the robot ``config`` makes: a sim run's
    record of it (:func:`onearm.robots.sim.params.robot_meta`), none for the others."""
    from onearm.robots.sim.params import robot_meta as meta_of

    return meta_of(config.robot, config.robot_config, config.variant)


def check_robot(meta: dict[str, Any], config: RunConfig, what: str, given: bool) -> None:
    """BadInput if a sim run's config.json (``meta``) records another robot than
    ``config`` makes now (:func:`onearm.robots.sim.params.check_recorded`)."""
    if config.robot == "sim":
        from onearm.robots.sim.params import check_recorded

        check_recorded(meta, config.robot_config, config.variant, what, given)


def unrecorded_build(meta: dict[str, Any], config: RunConfig, what: str) -> str | None:
    """The warning for a sim run whose config.json (``meta``) does not record its build,
    which may differ from the one ``config`` makes now; None otherwise."""
    if config.robot != "sim":
        return None
    from onearm.robots.sim.params import unrecorded_warning

    return unrecorded_warning(meta, config.robot_config, what)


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
