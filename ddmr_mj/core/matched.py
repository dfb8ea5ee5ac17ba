r"""The Lagrange model integrated as MuJoCo integrates it: the analytic plant's ``integrator="mujoco"``.

MuJoCo does not integrate Eqs. (10)-(11). It integrates the chassis and the wheels as free bodies
in maximal coordinates, :math:`q = (x_O, y_O, \theta, \varphi_r, \varphi_l)` in the plane (O the
base body's frame origin, its free joint's position), and holds the wheels to rolling by contact
constraints, with its ``implicitfast`` scheme at the model's timestep h (semi-implicit Euler, the
joint damping implicit):

1. at the step's start configuration :math:`q_k` it solves for the velocity
   :math:`\dot q_{k+1}` that satisfies the constraints *at* :math:`q_k` (in the rigid limit, the
   Gauss principle: the :math:`(M + hD)`-nearest to the unconstrained
   :math:`(M + hD)^{-1}(M\dot q_k + h(Q - c))`);
2. then moves :math:`q_{k+1} = q_k + h\dot q_{k+1}`: the free joint's position along the body
   origin's *new* world velocity, the yaw by :math:`h\dot\theta_{k+1}` (a quaternion rotated by
   that angle, exact for a yaw).

So :math:`\dot q_k`, the velocity a step starts with, meets the constraints of the configuration
before it, :math:`q_{k-1}`: each step the chassis moves along the heading at the step's start (a
chord lagging the arc by :math:`h\dot\theta/2`), the velocity it starts the next step with rolls at
that heading, and the constraint at the new heading then turns it, taking the kinetic energy of
its lateral part (:math:`\tfrac12 m v^2 (h\dot\theta)^2` a step). Both are
first order in h; the RK4 analytic plant has neither. This module is that scheme on the paper's
mechanics (``docs/derivation.md``, "What MuJoCo's integrator does to these equations"): chassis
of mass :math:`m_c` and yaw inertia :math:`I_c` with its COM a ahead of P, wheels of mass
:math:`m_w`, spin inertia :math:`I_w` (with the armature) and diameter inertia :math:`I_m` at
:math:`P \pm L n`, P at ``offset`` (forward, left) [m] from O. With the constraints eliminated
(:math:`\dot q = S(\psi)\,\boldsymbol\omega`, S spanning the rolling velocities of the heading
:math:`\psi` they hold at) a step is

.. math:: (S^\top M S + hD)\,\boldsymbol\omega_{k+1} = S(\theta_k)^\top\big(M(\theta_k)\,S(\theta_{k-1})\,
          \boldsymbol\omega_k + h(Q - c(\theta_k, \dot\theta_k))\big),

:math:`S^\top M S` being Eqs. (10)-(11)'s M, and as h -> 0 it is their equations, the derived
Coriolis term included (its :math:`m_c a v\dot\theta` part from
:math:`S(\theta_k)^\top M S(\theta_{k-1}) \ne S^\top M S`, its :math:`m_c a\dot\theta^2` part from :math:`S^\top c`).
Contacts in MuJoCo are soft (``solref``/``solimp``) and friction creeps below its limit; this
plant is their rigid limit, so that what is left between it and MuJoCo is contact physics.
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core.kernels import kernel


def matched_terms(params, offset: tuple[float, float] = (0.0, 0.0)) -> tuple[float, ...]:
    """The numbers :func:`matched_rows` reads for ``params`` (a :class:`~ddmr_mj.core.params.RobotParams`)
    with P at ``offset`` (forward, left) [m] from the base body's origin."""
    p_x, p_y = (float(v) for v in offset)
    m, m_c, m_w, a = params.total_mass, params.chassis_mass, params.wheel_mass, params.com_offset
    # the yaw inertia about O, and the body's first moment about O in its frame (s = m p + m_c a e_x)
    squared = p_x * p_x + p_y * p_y
    yaw = (
        params.chassis_yaw_inertia
        + m_c * (squared + 2 * a * p_x + a * a)
        + 2 * params.wheel_diameter_inertia
        + 2 * m_w * (squared + params.half_track**2)
    )
    first_x, first_y = m * p_x + m_c * a, m * p_y
    return (m, yaw, first_x, first_y, params.wheel_spin_inertia, p_x, p_y)


@kernel
def _rolling_velocity(right, left, heading, kinematics, p_x, p_y):
    """(v_Ox, v_Oy, theta_dot) [m/s, rad/s]: the base origin's world velocity and the yaw rate of wheel
    speeds (right, left) [rad/s] rolling at ``heading`` [rad]."""
    k00, k01, k10, k11 = kinematics
    speed, turn = k00 * right + k01 * left, k10 * right + k11 * left
    cos, sin = math.cos(heading), math.sin(heading)
    forward, lateral = speed + p_y * turn, -p_x * turn  # O's velocity along the heading and to its left
    return forward * cos - lateral * sin, forward * sin + lateral * cos, turn


@kernel
def matched_rows(states, headings, torque, h, kinematics, terms, damping_r, damping_l):
    """One step of every robot (``states`` (batch, 5): x, y of P [m], theta [rad], wheel speeds
    [rad/s]; ``headings`` (batch,): the heading [rad] at which their velocity rolls) under wheel
    torque (batch, 2) [N m] held over the step: (new states, new headings). Damping NaN: none."""
    m, yaw, first_x, first_y, spin, p_x, p_y = terms
    out, rolled = np.empty_like(states), np.empty(len(states))
    d_r = 0.0 if damping_r != damping_r else damping_r
    d_l = 0.0 if damping_l != damping_l else damping_l
    for i in range(len(states)):
        x, y, theta, right, left = states[i, 0], states[i, 1], states[i, 2], states[i, 3], states[i, 4]
        v_x, v_y, turn = _rolling_velocity(right, left, headings[i], kinematics, p_x, p_y)
        cos, sin = math.cos(theta), math.sin(theta)
        s_x, s_y = first_x * cos - first_y * sin, first_x * sin + first_y * cos  # R(theta) s
        js_x, js_y = -s_y, s_x  # R(theta) J s: the coupling of the yaw rate and O's velocity
        # y = M(theta) qdot + h (Q - c): c = -turn^2 R s on O's coordinates, Q the wheel torques
        y_x = m * v_x + turn * js_x + h * turn * turn * s_x
        y_y = m * v_y + turn * js_y + h * turn * turn * s_y
        y_theta = js_x * v_x + js_y * v_y + yaw * turn
        y_r, y_l = spin * right + h * torque[i, 0], spin * left + h * torque[i, 1]
        # S(theta)^T y and S^T M S, column by column (column j: one unit of wheel j's speed)
        columns = (
            _rolling_velocity(1.0, 0.0, theta, kinematics, p_x, p_y),
            _rolling_velocity(0.0, 1.0, theta, kinematics, p_x, p_y),
        )
        b = np.empty(2)
        g = np.empty((2, 2))
        for j in range(2):
            u_x, u_y, u_theta = columns[j]
            b[j] = u_x * y_x + u_y * y_y + u_theta * y_theta + (y_r if j == 0 else y_l)
            for jj in range(2):
                w_x, w_y, w_theta = columns[jj]
                mass = m * (u_x * w_x + u_y * w_y) + u_theta * (js_x * w_x + js_y * w_y)
                mass += w_theta * (js_x * u_x + js_y * u_y) + yaw * u_theta * w_theta
                g[j, jj] = mass + (spin if j == jj else 0.0)
        g[0, 0] += h * d_r
        g[1, 1] += h * d_l
        det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
        new_r = (g[1, 1] * b[0] - g[0, 1] * b[1]) / det
        new_l = (g[0, 0] * b[1] - g[1, 0] * b[0]) / det
        v_x, v_y, turn = _rolling_velocity(new_r, new_l, theta, kinematics, p_x, p_y)
        origin_x = x - (p_x * cos - p_y * sin) + h * v_x  # O, moved along its new velocity
        origin_y = y - (p_x * sin + p_y * cos) + h * v_y
        new_theta = theta + h * turn
        cos, sin = math.cos(new_theta), math.sin(new_theta)
        out[i, 0], out[i, 1] = origin_x + p_x * cos - p_y * sin, origin_y + p_x * sin + p_y * cos
        out[i, 2], out[i, 3], out[i, 4] = new_theta, new_r, new_l
        rolled[i] = theta
    return out, rolled
