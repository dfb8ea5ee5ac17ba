"""The virtual robot of the feasible governor, one robot at a time, compiled: a step of it, a control
period of it in substeps, its pursuit far from the reference and its clock's target speed factor.

:class:`~ddmr_mj.core.feasible.governor.FeasibleGovernor` holds the state and the constants these
read (its ``row_constants``); the feasible cascade steps the governor through
:func:`governor_period` inside its own compiled step.
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.feasible.laws import bounded_outer_row
from ddmr_mj.core.feasible.limits import acceleration_scale_row, max_yaw_rate
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.references import reference_row


@kernel
def governor_period(i, state, period, kind, reference_terms, sample, law_gains, terms):
    """One control ``period`` [s] of virtual robot ``i`` (its rows of ``state`` = (pose, velocity,
    sigma, factor, previous command, whether there is one, time [s]) updated in place), in the
    governor's substeps (the last of ``terms``): its (pose, velocity) before the period and its mean
    acceleration over it. The reference at its clock: shipped reference ``kind`` sampled each
    substep, or for -1 the one ``sample`` (x_d, y_d, theta_d, v_d, omega_d) given (one substep)."""
    pose, velocity, sigma, factor, previous_command, has_previous, time = state
    substeps = int(terms[-1]) if kind >= 0 else 1
    h = period / substeps
    speed, turn_rate, x0, y0, theta0 = reference_terms
    x_d, y_d, theta_d, v_d, omega_d = sample
    first = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for j in range(substeps):
        if kind >= 0:
            x_d, y_d, theta_d, v_d, omega_d = reference_row(kind, sigma[i], speed, turn_rate, x0, y0, theta0)
        row = governor_row(i, pose, velocity, sigma, factor, previous_command, has_previous or j > 0, time + j * h, h, x_d, y_d, theta_d, v_d, omega_d, law_gains, terms)  # fmt: skip
        if j == 0:
            first = row
    if substeps == 1:
        return first
    x, y, theta, v, omega, _, _ = first
    return x, y, theta, v, omega, (velocity[i, 0] - v) / period, (velocity[i, 1] - omega) / period


@kernel
def governor_row(i, pose, velocity, sigma, factor, previous_command, has_previous, time, h, x_d, y_d, theta_d, v_d, omega_d, law_gains, terms):  # fmt: skip
    """One step of virtual robot ``i`` (row ``i`` of the arrays, updated in place) about the reference
    sample (x_d, y_d, theta_d, v_d, omega_d) at its clock; returns its (pose, velocity, acceleration)
    before the step."""
    (
        lateral_share, lateral_acceleration, max_turn_rate, velocity_time, torque_budget, kinematics, inertia,
        coefficient, slow_lateral, slow_error, period, s_min, s_max, factor_rate, factor_time, far_field,
        wheel_budget, _,
    ) = terms  # fmt: skip
    s = factor[i]
    theta_d, v_d, omega_d, gains, far_weight = far_field_sample(
        pose[i, 0], pose[i, 1], x_d, y_d, theta_d, s * v_d, s * omega_d, law_gains, far_field, wheel_budget[0]
    )
    v, omega, x_e, y_e, theta_e, _, _ = bounded_outer_row(
        pose[i, 0], pose[i, 1], pose[i, 2], x_d, y_d, theta_d, v_d, omega_d, gains
    )
    # the lateral budget: |v_g omega_c| <= lateral_share a_lat
    limit = lateral_share * max_yaw_rate(velocity[i, 0], lateral_acceleration, max_turn_rate)
    omega = kernels.clip(omega, -limit, limit)
    speed_budget, turn_budget = wheel_budget
    if speed_budget < math.inf:  # the wheels' top speed: |v|/speed_budget + |omega|/turn_budget <= 1, turning first
        omega = kernels.clip(omega, -turn_budget, turn_budget)
        room = speed_budget * (1.0 - abs(omega) / turn_budget)
        v = kernels.clip(v, -room, room)
    rate_v, rate_omega = 0.0, 0.0
    if has_previous:
        rate_v, rate_omega = (v - previous_command[i, 0]) / h, (omega - previous_command[i, 1]) / h
    previous_command[i, 0], previous_command[i, 1] = v, omega
    dv = rate_v + (v - velocity[i, 0]) / velocity_time
    domega = rate_omega + (omega - velocity[i, 1]) / velocity_time
    scale = acceleration_scale_row(velocity[i, 0], velocity[i, 1], dv, domega, torque_budget, kinematics, inertia, coefficient)  # fmt: skip
    dv, domega = dv * scale, domega * scale
    before = (pose[i, 0], pose[i, 1], pose[i, 2], velocity[i, 0], velocity[i, 1], dv, domega)
    # speed factor and governor clock
    size = (math.hypot(x_e, slow_lateral * y_e) + slow_error * (1 - math.cos(theta_e))) * (1.0 - far_weight)
    target = _phase_target(time - sigma[i], size, period, s_min, s_max, factor_rate, factor_time, slow_error)
    target = target + far_weight * (1.0 - target)  # far: at the reference's own pace, the lag kept as joined
    ds = kernels.clip((target - s) / factor_time, -factor_rate, factor_rate)
    factor[i] = s + h * ds
    sigma[i] = sigma[i] + h * (s + 0.5 * h * ds)
    # virtual robot: held acceleration, midpoint pose
    new_v, new_omega = velocity[i, 0] + h * dv, velocity[i, 1] + h * domega
    mid_v, mid_omega = 0.5 * (velocity[i, 0] + new_v), 0.5 * (velocity[i, 1] + new_omega)
    theta_mid = pose[i, 2] + 0.5 * h * mid_omega
    pose[i, 0] = pose[i, 0] + h * (mid_v * math.cos(theta_mid))
    pose[i, 1] = pose[i, 1] + h * (mid_v * math.sin(theta_mid))
    pose[i, 2] = pose[i, 2] + h * mid_omega
    velocity[i, 0], velocity[i, 1] = new_v, new_omega
    return before


@kernel
def far_field_sample(x, y, x_d, y_d, theta_d, v_d, omega_d, law_gains, far_field, speed):
    """The time-scaled reference sample (heading theta_d [rad], v_d [m/s], omega_d [rad/s]) and law
    gains the virtual robot at (x, y) [m] is steered by, and the far-field weight w in [0, 1].

    ``far_field`` = (near, far): within ``near`` [m] of the sample's point (x_d, y_d), the
    sample and the gains themselves (w = 0); beyond ``far`` [m] the point pursued along the line of
    sight at up to ``speed`` [m/s], as a target at rest (w = 1); in between, w linear in the
    distance: the heading turned by w towards the line of sight, the velocity times 1 - w and the
    law's speed bound V moved by w towards ``speed``."""
    near, far = far_field
    distance = math.hypot(x_d - x, y_d - y)
    if not distance > near:
        return theta_d, v_d, omega_d, law_gains, 0.0
    weight = min((distance - near) / (far - near), 1.0)
    sight = math.atan2(y_d - y, x_d - x)
    speed_gain, turn_gain, lateral_gain, length, alpha, beta, exponent, lateral_exponent = law_gains
    gains = (
        speed_gain + weight * (speed - speed_gain), turn_gain, lateral_gain, length, alpha, beta, exponent,
        lateral_exponent,
    )  # fmt: skip
    theta = theta_d + weight * kernels.wrap_angle(sight - theta_d)
    return theta, (1.0 - weight) * v_d, (1.0 - weight) * omega_d, gains, weight


@kernel
def _phase_target(lag, size, period, s_min, s_max, factor_rate, factor_time, slow_error):
    """The governor's target speed factor s* for phase lag ``lag`` = t - sigma [s] and error size E."""
    target = 0.0
    if math.isfinite(period):
        # The nearest multiple of the period reachable by falling back (s < 1) or catching up
        # (s > 1), whichever is sooner; re-evaluated every step, with a tolerance so that a
        # small overshoot is corrected rather than answered by another lap.
        tolerance = 0.05 * period
        back = np.ceil((lag - tolerance) / period) * period
        forward = back - period
        t_back = kernels.maximum(back - lag, 0.0) / (1 - s_min)
        t_forward = (lag - forward) / max(s_max - 1, 1e-9)
        target = back if t_back <= t_forward else forward
    # Braking curve of the lag: its rate 1 - s may change by at most dsdot_max, so the rate that
    # still stops at the target is sqrt(2 dsdot_max |D|); half of it (margin), linear near 0.
    distance = target - lag
    rate = kernels.sign(distance) * kernels.minimum(math.sqrt(factor_rate * abs(distance)), abs(distance) / factor_time)
    phase = kernels.clip(1.0 - rate, s_min, s_max)
    return s_min + (phase - s_min) * math.exp(-size / slow_error)
