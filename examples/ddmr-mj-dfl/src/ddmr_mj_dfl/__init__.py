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
its own integrator), kept at least ``min_speed`` and ``speed_share`` |v_d| in magnitude (the law is singular at
:math:`\xi = 0`) and of the sign of the reference's speed (the flat outputs leave the heading free:
with :math:`\xi` free to change sign the robot settles on the path driving backwards), and the body accelerations :math:`(\dot\xi, k_\omega(\omega_c - \omega))` are
turned into wheel torques through the robot's Lagrange model, :math:`\tau = M K^{-1} a + C(w)`,
clipped at the motor limit.

The motors bound what the PD part may ask: far from the reference :math:`k_p e` alone exceeds any
acceleration the robot has, the torque saturates and the linearization no longer holds (with the
plain law the robot circles its target). So the PD part is scaled down to at most
``acceleration_share`` of the linear acceleration the motor limit gives (:math:`\tau_{max}` over
the torque one m/s^2 takes), the standard saturated form of a PD law: near the reference, where
the bound is not reached, the law is Oriolo et al.'s.

The controller opts into ddmr-mj's compiled loops (``ddmr_mj.RowController``): :func:`dfl_step`
is one robot's step, a Numba function of plain numbers, which the harness runs inside its compiled
MuJoCo loops and, for a batch, on each row.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from ddmr_mj import RowController

__all__ = ["Settings", "dfl_step", "make"]


@dataclasses.dataclass(frozen=True)
class Settings:
    """Gains of the DFL controller.

    Attributes:
        position_gain: k_p [1/s^2]; damping_gain: k_d [1/s] (k_d^2 = 4 k_p: critically damped).
            Chosen on ddmr-mj's quick scorecard (its ``docs/controllers.md``): k_p = 1, k_d = 2 left
            a steady error under the card's disturbance (no integral action); 4, 4 less so; 9, 6
            converge on the Pioneer and the TurtleBot from every start of the card.
        turn_gain: k_omega, how fast the turn rate follows its command [1/s].
        min_speed: the least |xi| the law divides by [m/s]; speed_share: and at least this share of |v_d|.
        acceleration_share: the share of the motors' linear acceleration the PD part may ask (0, 1].
    """

    position_gain: float = 9.0
    damping_gain: float = 6.0
    turn_gain: float = 30.0
    min_speed: float = 0.02
    acceleration_share: float = 0.5
    speed_share: float = 0.5

    def __post_init__(self):
        for name in ("position_gain", "damping_gain", "turn_gain", "min_speed", "acceleration_share", "speed_share"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.acceleration_share > 1:
            raise ValueError(f"acceleration_share must be at most 1, got {self.acceleration_share!r}")


def make(robot, period, settings: Settings | None = None):
    """The ddmr-mj factory: a controller for ``robot`` at control period ``period`` [s]."""
    s = Settings() if settings is None else settings
    params = robot.params
    forward = np.array(params.forward_kinematics)  # [v, omega] = K [w_r, w_l]
    torque_per_acceleration = np.array(params.wheel_space_inertia) @ np.array(params.inverse_kinematics)
    motor_torque = float(robot.limits.motor_torque)
    # the linear acceleration [m/s^2] the motor limit gives, turning not at all
    most_acceleration = motor_torque / np.abs(torque_per_acceleration[:, 0]).max()
    gains = [
        s.position_gain, s.damping_gain, s.turn_gain, s.min_speed, s.acceleration_share * most_acceleration,
        *forward.ravel(), *torque_per_acceleration.ravel(), float(params.coriolis_coefficient), motor_torque, s.speed_share,
    ]  # fmt: skip
    return RowController(dfl_step, gains)


@numba.njit(cache=True)
def dfl_step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    """One robot's torque (right, left) [N m]; ``gains`` as :func:`make` packs them; no memory."""
    k_p, k_d, k_omega, min_speed, most_feedback = gains[0], gains[1], gains[2], gains[3], gains[4]
    v = gains[5] * right + gains[6] * left
    omega = gains[7] * right + gains[8] * left
    cos_d, sin_d, cos, sin = math.cos(theta_d), math.sin(theta_d), math.cos(theta), math.sin(theta)
    # the PD part, k_p (p_d - p) + k_d (p_d' - p'), bounded in magnitude
    feedback_x = k_p * (x_d - x) + k_d * (v_d * cos_d - v * cos)
    feedback_y = k_p * (y_d - y) + k_d * (v_d * sin_d - v * sin)
    size = math.hypot(feedback_x, feedback_y)
    if size > most_feedback:
        feedback_x, feedback_y = feedback_x * most_feedback / size, feedback_y * most_feedback / size
    u1 = dv_d * cos_d - v_d * omega_d * sin_d + feedback_x  # u = p_d'' + PD
    u2 = dv_d * sin_d + v_d * omega_d * cos_d + feedback_y
    # xi keeps the reference's direction of travel: the flat outputs do not fix the heading, and a
    # xi free to change sign lets the robot settle on the reference driving backwards (theta_e = pi)
    floor = max(min_speed, gains[15] * abs(v_d))
    xi = max(v, floor) if v_d >= 0 else min(v, -floor)
    acceleration = u1 * cos + u2 * sin
    turn_acceleration = k_omega * ((u2 * cos - u1 * sin) / xi - omega)
    coriolis = gains[13] * (right - left)
    tau_r = gains[9] * acceleration + gains[10] * turn_acceleration + coriolis * left
    tau_l = gains[11] * acceleration + gains[12] * turn_acceleration - coriolis * right
    limit = gains[14]
    return min(max(tau_r, -limit), limit), min(max(tau_l, -limit), limit)
