"""Baselines the cascades are compared with: Kanayama et al. (1990) plus computed torque. Compiled row kernels."""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.contract import ControlStep, Observation
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.outer import OuterCommand


class KanayamaComputedTorque:
    """Baseline: Kanayama et al. (1990) + computed torque, clipped at the motor limit.

    v = v_d cos(theta_e) + k_x x_e, omega = omega_d + v_d (k_y y_e + k_theta sin theta_e);
    tau = clip(M (dw_ref + k_w e) + C(w)), dw_ref the backward difference of the wheel reference.
    Gains from the same yaw time scale T as the governor: k_theta v_n = 2/T, k_y v_n^2 = (1/T)^2,
    k_x = 1/T, k_w = 1/(20 period).
    """

    def __init__(self, params, limits, reference, period):
        self.params, self.limits, self.period = params, limits, period
        t_scale = 2.0 * math.sqrt((math.pi / 2) / limits.max_yaw_acceleration)
        v_n = max(reference.max_speed, 1e-6)
        self.k_x, self.k_theta, self.k_y = 1 / t_scale, 2 / (t_scale * v_n), 1 / (t_scale * v_n) ** 2
        self.k_w = 1.0 / (20 * period)
        self.gains = (float(self.k_x), float(self.k_theta), float(self.k_y), float(self.k_w), float(period))
        self._model_terms = (
            kernels.matrix_entries(params.inverse_kinematics),
            kernels.matrix_entries(params.wheel_space_inertia),
            float(params.coriolis_coefficient),
            float(limits.motor_torque),
        )
        self.reset()

    def reset(self):
        self._previous, self._has_previous = None, False

    def __call__(self, obs: Observation) -> ControlStep:
        if self._previous is None:
            self._previous = np.zeros((len(obs.pose), 2))
        rows = _kanayama_rows(
            kernels.rows_of(obs.pose),
            kernels.rows_of(obs.wheel_speeds),
            kernels.rows_of(obs.reference_pose),
            kernels.rows_of(obs.reference_velocity),
            self._previous,
            self._has_previous,
            self.gains,
            *self._model_terms,
        )
        self._has_previous = True
        return ControlStep(rows[:, 0:2], OuterCommand(rows[:, 2:4], rows[:, 6:9], rows[:, 9:11]), rows[:, 4:6])


@kernel
def _kanayama_rows(pose, speeds, reference_pose, reference_velocity, previous, has_previous, gains, inverse_kinematics, inertia, coefficient, limit):  # fmt: skip
    """:class:`KanayamaComputedTorque` for every robot (``previous`` wheel reference updated in place).
    Returns (B, 11): torque (2), velocity (2), wheel reference (2), error (3), surface (2)."""
    k_x, k_theta, k_y, k_w, period = gains
    k00, k01, k10, k11 = inverse_kinematics
    m00, m01, m10, m11 = inertia
    out = np.empty((len(pose), 11))
    for i in range(len(pose)):
        x_e, y_e, theta_e = kernels.posture_error(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2]
        )
        theta_e = kernels.wrap_angle(theta_e)
        v_d, omega_d = reference_velocity[i, 0], reference_velocity[i, 1]
        v = v_d * math.cos(theta_e) + k_x * x_e
        omega = omega_d + v_d * (k_y * y_e + k_theta * math.sin(theta_e))
        reference_r, reference_l = kernels.apply_2x2(k00, k01, k10, k11, v, omega)
        acceleration_r, acceleration_l = 0.0, 0.0
        if has_previous:
            acceleration_r = (reference_r - previous[i, 0]) / period
            acceleration_l = (reference_l - previous[i, 1]) / period
        previous[i, 0], previous[i, 1] = reference_r, reference_l
        command_r = acceleration_r + k_w * (reference_r - speeds[i, 0])
        command_l = acceleration_l + k_w * (reference_l - speeds[i, 1])
        inertial_r, inertial_l = kernels.apply_2x2(m00, m01, m10, m11, command_r, command_l)
        coriolis_r, coriolis_l = kernels.coriolis(speeds[i, 0], speeds[i, 1], coefficient, False)
        out[i, 0] = kernels.clip(inertial_r + coriolis_r, -limit, limit)
        out[i, 1] = kernels.clip(inertial_l + coriolis_l, -limit, limit)
        out[i, 2], out[i, 3], out[i, 4], out[i, 5] = v, omega, reference_r, reference_l
        out[i, 6], out[i, 7], out[i, 8], out[i, 9], out[i, 10] = x_e, y_e, theta_e, theta_e, x_e
    return out
