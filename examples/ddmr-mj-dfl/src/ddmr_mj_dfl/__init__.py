r"""Dynamic feedback linearization of the unicycle, with computed torque: a ddmr-mj controller plugin.

G. Oriolo, A. De Luca and M. Vendittelli, "WMR control via dynamic feedback linearization:
design, implementation, and experimental validation", IEEE Transactions on Control Systems
Technology 10(6), 835-852, 2002 (Sec. III-B). The flat outputs (x, y) of the unicycle, with the
linear speed :math:`\xi = v` as the compensator's state, obey

.. math:: \ddot x = \dot\xi\cos\theta - \xi\omega\sin\theta,\qquad \ddot y = \dot\xi\sin\theta + \xi\omega\cos\theta,

so the choice :math:`\dot\xi = u_1\cos\theta + u_2\sin\theta`, :math:`\omega = (u_2\cos\theta - u_1\sin\theta)/\xi`
gives :math:`(\ddot x, \ddot y) = (u_1, u_2)`, and the PD-plus-feedforward law
:math:`u = \ddot p_d + k_p (p_d - p) + k_d (\dot p_d - \dot p)` makes the position error decay as
:math:`\ddot e + k_d\dot e + k_p e = 0`. Here :math:`\xi` is the measured speed (the robot carries
its own integrator), kept at least ``min_speed`` in magnitude (the law is singular at
:math:`\xi = 0`), and the body accelerations :math:`(\dot\xi, k_\omega(\omega_c - \omega))` are
turned into wheel torques through the robot's Lagrange model, :math:`\tau = M K^{-1} a + C(w)`,
clipped at the motor limit.

Nothing here imports ddmr-mj: the contract is plain NumPy arrays (``obs.pose`` (B, 3),
``obs.wheel_speeds`` (B, 2), ``obs.reference_pose``, ``obs.reference_velocity``,
``obs.reference_acceleration``) and ``robot.params`` / ``robot.limits``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["DynamicFeedbackLinearization", "Settings", "make"]


@dataclasses.dataclass(frozen=True)
class Settings:
    """Gains of :class:`DynamicFeedbackLinearization`.

    Attributes:
        position_gain: k_p [1/s^2]; damping_gain: k_d [1/s] (k_d^2 = 4 k_p: critically damped).
            On the shipped robot under its 1.01 N m motor limit, k_p = 4, k_d = 4 saturate the
            motors into a limit cycle on a 0.5 m/s circle; k_p = 1, k_d = 2 converge.
        turn_gain: k_omega, how fast the turn rate follows its command [1/s].
        min_speed: the least |xi| the law divides by [m/s].
    """

    position_gain: float = 1.0
    damping_gain: float = 2.0
    turn_gain: float = 10.0
    min_speed: float = 0.2

    def __post_init__(self):
        for name in ("position_gain", "damping_gain", "turn_gain", "min_speed"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def make(robot, period, settings: Settings | None = None):
    """The ddmr-mj factory: a controller for ``robot`` at control period ``period`` [s]."""
    return DynamicFeedbackLinearization(robot, period, Settings() if settings is None else settings)


class DynamicFeedbackLinearization:
    """Dynamic feedback linearization (outer) and computed torque (inner) for a batch of robots."""

    def __init__(self, robot, period: float, settings: Settings):
        params = robot.params
        self.settings, self.period = settings, float(period)
        self.forward = np.array(params.forward_kinematics)  # [v, omega] = K [w_r, w_l]
        self.torque_per_acceleration = np.array(params.wheel_space_inertia) @ np.array(params.inverse_kinematics)
        self.coriolis = float(params.coriolis_coefficient)
        self.motor_torque = float(robot.limits.motor_torque)

    def reset(self) -> None:
        """No state between steps: the compensator's state is the measured speed."""

    def __call__(self, obs):
        s = self.settings
        x, y, theta = obs.pose.T
        v, omega = (obs.wheel_speeds @ self.forward.T).T
        x_d, y_d, theta_d = obs.reference_pose.T
        v_d, omega_d = obs.reference_velocity.T
        dv_d = obs.reference_acceleration[:, 0]
        cos_d, sin_d, cos, sin = np.cos(theta_d), np.sin(theta_d), np.cos(theta), np.sin(theta)
        # u = p_d'' + k_p (p_d - p) + k_d (p_d' - p')
        u1 = (
            dv_d * cos_d
            - v_d * omega_d * sin_d
            + s.position_gain * (x_d - x)
            + s.damping_gain * (v_d * cos_d - v * cos)
        )
        u2 = (
            dv_d * sin_d
            + v_d * omega_d * cos_d
            + s.position_gain * (y_d - y)
            + s.damping_gain * (v_d * sin_d - v * sin)
        )
        xi = np.where(v >= 0, np.maximum(v, s.min_speed), np.minimum(v, -s.min_speed))
        acceleration = u1 * cos + u2 * sin
        turn_rate = (u2 * cos - u1 * sin) / xi
        body_acceleration = np.column_stack([acceleration, s.turn_gain * (turn_rate - omega)])
        right, left = obs.wheel_speeds.T
        coriolis = self.coriolis * (right - left)[:, None] * np.column_stack([left, -right])
        torque = body_acceleration @ self.torque_per_acceleration.T + coriolis
        return np.clip(torque, -self.motor_torque, self.motor_torque)
