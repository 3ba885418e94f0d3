"""Builds the robot, angle map and task a RunConfig asks for. Optional dependencies are
imported here, only for the robot that needs them."""

from __future__ import annotations

import numpy as np

from .angles import AngleMap
from .config import RunConfig
from .errors import BadInput
from .robots.base import Robot
from .tasks import TargetAngles, Task


def make_robot(config: RunConfig) -> Robot:
    if config.robot == "kinematic":
        from .robots.kinematic import KinematicRobot

        return KinematicRobot()
    raise BadInput(f"robot {config.robot!r} is not available in this version: use "
                   "--robot kinematic")


def make_angle_map(config: RunConfig, robot: Robot) -> AngleMap:
    return AngleMap.preset(config.angle_range, robot.n_servos)


def make_task(config: RunConfig, amap: AngleMap, robot: Robot) -> Task:
    if config.task == "target":
        return TargetAngles(config.target, config.tolerance, amap)
    raise BadInput(f"task {config.task!r} is not available in this version: use --task target")
