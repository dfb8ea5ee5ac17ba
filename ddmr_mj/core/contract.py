"""The controller contract: what every controller, built-in or yours, is given and returns. Pure NumPy.

A controller is made by a factory ``make(robot, period)`` (``robot`` a :class:`ControlledRobot`,
``period`` the control period [s]) and then, for a batch of B robots, called once per period::

    controller.reset()                    # before each run
    torque = controller(obs)              # obs: an Observation; torque (B, 2) [N m], right, left

The closed loop (:func:`ddmr_mj.core.closed_loop.simulate`) clips the torque at the robot's motor
limit and applies it for one period. A controller may return a :class:`ControlStep` instead of the
bare torque, to have its inner signals (body-velocity command, wheel-speed reference) recorded in
the traces beside the torque; the built-in cascades do.

The three levels, each a :class:`typing.Protocol`:

* :class:`OuterLaw`: the kinematic law, pose error to body velocity (v, omega);
* :class:`InnerLaw`: the wheel-speed law, wheel-speed reference to wheel torque;
* :class:`Controller`: a whole controller, observation to torque (the cascade of an outer and an
  inner law is one: :class:`ddmr_mj.core.controllers.Cascade`).

Signs and units everywhere: pose (x [m], y [m], theta [rad]); body velocity (v [m/s], omega
[rad/s]); wheel speeds and torques (right, left) in [rad/s] and [N m], positive driving the robot
forward.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.outer import OuterCommand, posture_error

if TYPE_CHECKING:
    from ddmr_mj.core.params import RobotParams


@dataclasses.dataclass(frozen=True)
class Observation:
    """What a controller sees at one control step, for a batch of B robots.

    Attributes:
        time: the time of this step [s] (0 at the start of the run).
        pose: (B, 3) measured x [m], y [m], theta [rad].
        wheel_speeds: (B, 2) measured right, left wheel speeds [rad/s].
        reference_pose: (B, 3) x_d [m], y_d [m], theta_d [rad] of the reference at ``time``.
        reference_velocity: (B, 2) v_d [m/s], omega_d [rad/s].
        reference_acceleration: (B, 2) dv_d/dt [m/s^2], domega_d/dt [rad/s^2].
        period: the control period [s].
    """

    time: float
    pose: np.ndarray
    wheel_speeds: np.ndarray
    reference_pose: np.ndarray
    reference_velocity: np.ndarray
    reference_acceleration: np.ndarray
    period: float

    def rows(self, rows: slice) -> Observation:
        """The observation of the robots ``rows`` only."""
        return dataclasses.replace(
            self,
            pose=self.pose[rows],
            wheel_speeds=self.wheel_speeds[rows],
            reference_pose=self.reference_pose[rows],
            reference_velocity=self.reference_velocity[rows],
            reference_acceleration=self.reference_acceleration[rows],
        )


@dataclasses.dataclass(frozen=True)
class ControlStep:
    """A controller's output with its inner signals, for the traces.

    Attributes:
        torque: (B, 2) wheel torques [N m], right, left.
        command: the outer law's :class:`~ddmr_mj.core.outer.OuterCommand` (body-velocity command,
            posture error, sliding variables); None: the loop records the posture error (12) and NaN.
        wheel_reference: (B, 2) wheel-speed reference [rad/s]; None: NaN.
    """

    torque: np.ndarray
    command: OuterCommand | None = None
    wheel_reference: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class RobotLimits:
    """What the robot can do, per wheel.

    Attributes:
        motor_torque: the motor limit [N m] (the loop clips at it).
        grip_torque: the tyre's grip at rest, mu N R [N m]: above it a wheel slips.
    """

    motor_torque: float
    grip_torque: float


@dataclasses.dataclass(frozen=True)
class ControlledRobot:
    """What a controller factory is told about the robot it drives.

    Attributes:
        name: the robot's name (its MJCF model's).
        params: :class:`~ddmr_mj.core.params.RobotParams`: masses, inertias, radius R and half
            track L as read from the MJCF, and the Lagrange model's M, C and kinematics.
        limits: :class:`RobotLimits`.
    """

    name: str
    params: RobotParams
    limits: RobotLimits


@runtime_checkable
class Controller(Protocol):
    """A whole controller: ``reset()`` before each run, then ``controller(obs)`` once per period,
    returning the (B, 2) wheel torques [N m] or a :class:`ControlStep`."""

    def reset(self) -> None: ...

    def __call__(self, obs: Observation) -> np.ndarray | ControlStep: ...


class ControllerFactory(Protocol):
    """``make(robot, period)``: a :class:`Controller` for ``robot`` at control period ``period`` [s]."""

    def __call__(self, robot: ControlledRobot, period: float) -> Controller: ...


class OuterLaw(Protocol):
    """A kinematic law: poses (B, 3), reference poses (B, 3) and reference velocities (v_d, omega_d)
    (B, 2) to an :class:`~ddmr_mj.core.outer.OuterCommand` (its ``velocity``: (v, omega), (B, 2))."""

    def __call__(
        self, pose: np.ndarray, reference_pose: np.ndarray, reference_velocity: np.ndarray
    ) -> OuterCommand: ...


class InnerLaw(Protocol):
    """A wheel-speed law: wheel speeds, their references (B, 2) [rad/s] and the references' rates
    (B, 2) [rad/s^2] to wheel torques (B, 2) [N m]."""

    def __call__(
        self, wheel_speeds: np.ndarray, reference_speeds: np.ndarray, reference_accelerations: np.ndarray
    ) -> np.ndarray: ...


def control_step(output, obs: Observation, who: str = "the controller") -> ControlStep:
    """``output`` of a controller called on ``obs`` as a :class:`ControlStep`, its shape checked.

    A torque that is not finite is the plant's to record (a divergence, with its reason).

    Raises:
        DdmrError: one line naming ``who`` where the torque is not a (B, 2) array of numbers.
    """
    step = output if isinstance(output, ControlStep) else ControlStep(output)
    batch = len(obs.pose)
    try:
        torque = np.asarray(step.torque, dtype=float)
    except (TypeError, ValueError) as error:
        raise DdmrError(f"{who} returned {type(step.torque).__name__}, not a torque array: {error}") from None
    if torque.shape != (batch, 2):
        raise DdmrError(f"{who} returned a torque of shape {torque.shape}; it must be ({batch}, 2): right, left [N m]")
    command = step.command
    if command is None:
        nan = np.full((batch, 2), np.nan)
        command = OuterCommand(nan, posture_error(obs.pose, obs.reference_pose), nan)
    wheel_reference = step.wheel_reference
    if wheel_reference is None:
        wheel_reference = np.full((batch, 2), np.nan)
    return ControlStep(torque, command, wheel_reference)
