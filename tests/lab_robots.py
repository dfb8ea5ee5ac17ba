"""Configurations and a run the tests of the robot as built share (not a test module)."""

import functools

import numpy as np
import pytest

from ddmr_mj.core.config import ExperimentConfig
from ddmr_mj.core.metrics import convergence_time
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.studies import circle, feasible

# The TurtleBot3 in its lab loop (50 Hz, 20 ms late, EKF with motion capture, its DC motor) on its
# circle of 0.1 m (0.1 m/s, 1 rad/s), the paper's disturbance scaled by its wheel-space inertia.
TURTLEBOT_LAB = {
    "robot.model": "turtlebot3_burger",
    "robot.wheels": "wheel_right_joint,wheel_left_joint",
    "reference.speed": "0.1",
    "reference.turn_rate": "1",
    "disturbance.scaling": "inertia",
    "realism.level": "lab",
    "inner_laws": "gftsmc",
    "feasible.laws": "gftsmc",
}


class _Captured(Exception):
    pass


def turtlebot_lab_run(monkeypatch, plant: str, **overrides):
    """The feasible GFTSMC on the ``plant`` TurtleBot in its lab loop (:data:`TURTLEBOT_LAB` and
    ``overrides``) from the paper's starts: (the first times after which it stays within 2 cm and
    0.02 rad of its reference on the true pose, the steps at which its command was outside what
    the motor gives at the true wheel speed, the feasible result)."""
    monkeypatch.setattr(circle, "run_feasible", functools.partial(feasible.run_feasible, plants=(plant,)))
    got = {}

    def stop(result, *_):
        got["result"] = result
        raise _Captured

    lab = {**TURTLEBOT_LAB, "start_on_reference": "false", **overrides}
    with pytest.raises(_Captured):
        circle.run_circle(with_overrides(ExperimentConfig(), lab), after_feasible=stop)
    result = got["result"]
    traces = result.run(plant=plant, law="gftsmc").traces
    least, most = result.drive.motor.envelope(traces.wheel_speeds)
    asked = np.clip(traces.torque_command, -result.limits.motor_torque, result.limits.motor_torque)
    outside = np.any((asked > most + 1e-9) | (asked < least - 1e-9), axis=2).sum(axis=0)
    bar = convergence_time(traces.time, traces.error, position_tolerance=0.02, heading_tolerance=0.02)
    return bar, outside, result
