"""The robot a closed-loop study drives: its physics settings, its torque limits and its loop as built.

The circle experiment and every study built on its configuration load the robot here, so that the
robot of each torque setting and the loop of ``--realism`` mean the same thing in every report.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.config import ExperimentConfig
from ddmr_mj.core.digital import check_timing
from ddmr_mj.mj.analysis import grip_torque
from ddmr_mj.mj.as_built import loop_as_built, settings_for_drive
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.mj.settings import ModelSettings


def robot_settings(config) -> ModelSettings:
    """The physics overrides the configuration's robot section asks for (timestep, tyre shape)."""
    return ModelSettings(timestep=config.robot.timestep, wheel_shape=config.robot.wheel_shape)


def torque_limits(config: ExperimentConfig, robot: RobotModel, grip: np.ndarray | None = None) -> dict[str, float]:
    """The wheel-torque limit of each setting [N m]: none, and the motor's (configured, or a share of mu N R).

    ``grip``: mu N R of each wheel [N m] where the caller has it already (default: read off the robot).
    """
    motor = config.torque_limit.motor
    if motor is None:
        motor = config.torque_limit.grip_fraction * float(np.min(grip_torque(robot) if grip is None else grip))
    return {"unlimited": float("inf"), "motor": motor}


def check_loop(config: ExperimentConfig, timestep: float, drive=None):
    """The loop ``config.realism`` asks for (a :class:`~ddmr_mj.core.digital.DigitalDrive`, or none for
    the ideal one), checked against the physics step ``timestep`` [s] and the runs' lengths: one-line
    errors before any run."""
    if drive is None:
        drive, _ = loop_as_built(config.realism, resolve_model(config.robot.model), config.seed)
    if drive is not None:
        check_timing(drive, timestep, min(config.duration, config.feasible.duration))
    return drive


def robots_of(config: ExperimentConfig, drive) -> tuple[RobotModel, dict[str, float], dict[str, RobotModel]]:
    """The robot as configured, its torque limit of each setting [N m], and the robot of each setting
    (one robot for all where a DC motor drives the wheels: the motor is its own limit, and the
    ``motor`` setting's limit is what the controller may command)."""
    settings = settings_for_drive(robot_settings(config), drive)
    robot = load_robot(config.robot.model, wheels=config.robot.wheels, settings=settings)
    limits = torque_limits(config, robot)
    if drive is not None and drive.motor is not None:
        limits["motor"] = drive.motor.operating_corner(limits["motor"])[0]
        return robot, limits, dict.fromkeys(limits, robot)
    robots = {
        name: load_robot(
            config.robot.model, wheels=config.robot.wheels, settings=dataclasses.replace(settings, torque_limit=limit)
        )
        for name, limit in limits.items()
    }
    return robot, limits, robots
