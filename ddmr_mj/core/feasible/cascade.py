"""The feasible cascade (governor, bounded outer law about it, filtered correction, bounded inner law) and the registries."""

from __future__ import annotations

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.baselines import KanayamaComputedTorque
from ddmr_mj.core.controllers import OuterCommand
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible.governor import FeasibleGovernor
from ddmr_mj.core.feasible.laws import (
    BOUNDED_INNER_LAWS,
    BoundedKinematicGFTSMC,
    _bounded_inner_rows,
    _inner_law_rows,
    bounded_outer_row,
)
from ddmr_mj.core.feasible.limits import _positive
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.stacked import StackedCascade


class FeasibleCascade:
    """Governor -> bounded outer GFTSMC about the governor -> filtered correction -> bounded inner law.

    Same call interface as :class:`ddmr_mj.core.controllers.Cascade`.

    Args:
        params, limits: the robot and its :class:`TractionLimits`.
        reference: :class:`ReferenceFunction` of the paper's reference (the one passed to simulate).
        period: control period [s].
        inner: "gftsmc" or "smc", or several of them: one per equal block of the batch's rows. The
            laws then share one governor, whose motion depends on nothing but the start.
        governor: keyword arguments of :class:`FeasibleGovernor`.
        tracking_time: time scale of the outer correction about the governor [s] (default 20 x the
            filter time); filter_time: T_f [s] (default 20 periods).
    """

    def __init__(
        self,
        params,
        limits,
        reference,
        period,
        *,
        inner="gftsmc",
        governor=None,
        tracking_time=None,
        filter_time=None,
        lateral_exponent=1.0,
    ):
        self.params, self.limits, self.period = params, limits, _positive("period", period)
        self.governor = FeasibleGovernor(limits, reference, period, **(governor or {}))
        self.filter_time = 20 * period if filter_time is None else filter_time
        # 20 filter times: at 10 (0.2 s) the correction bounds (spare acceleration x t_track) were too
        # small for the disturbance on a line (heading error > 0.01 rad, 80 % of a line grid)
        t_track = 20 * self.filter_time if tracking_time is None else tracking_time
        # Correction bounds: what the torque left over by the governor can do in one tracking time.
        spare = (1 - self.governor.share) * limits.motor_torque
        dv = 0.5 * spare / limits.torque_per_acceleration * t_track
        dw = 0.5 * spare / limits.torque_per_yaw_acceleration * t_track
        length = dv * t_track
        self.outer = BoundedKinematicGFTSMC(
            speed_gain=dv,
            turn_gain=dw,
            length=length,
            lateral_gain=length * (2.0 / t_track) ** 2 / (4 * max(reference.max_speed, 1e-6) ** 2),
            lateral_exponent=self.governor.law.lateral_exponent if lateral_exponent is None else lateral_exponent,
        )
        self._inverse_kinematics = kernels.matrix_entries(params.inverse_kinematics)
        names = (inner,) if isinstance(inner, str) else tuple(inner)
        self.inner_laws = [BOUNDED_INNER_LAWS[name](params, limits.motor_torque, period) for name in names]
        self.reset()

    def reset(self):
        self.governor.reset()
        self._correction = None

    def __call__(self, pose, wheel_speeds, reference_pose, reference_velocity):
        if self.governor.pose is None:
            self.governor.start(pose, apply_2x2(self.params.forward_kinematics, wheel_speeds))
            self._correction = np.zeros((len(pose), 2))
            self._inner_rows = _inner_law_rows(self.inner_laws, len(pose))
        g_pose, g_vel, g_acc = self.governor.step()
        rows = _track_rows(
            kernels.rows_of(pose),
            g_pose,
            g_vel,
            g_acc,
            self._correction,
            kernels.rows_of(reference_pose),
            self.outer.gains,
            self._inverse_kinematics,
            float(self.filter_time),
            float(self.period),
        )
        velocity, wheel_reference, wheel_acceleration = rows[:, 0:2], rows[:, 2:4], rows[:, 4:6]
        law = self.inner_laws[0]
        torque = _bounded_inner_rows(
            kernels.rows_of(wheel_speeds), wheel_reference, wheel_acceleration, *law.model_terms, law.limit, *self._inner_rows
        )  # bounded_inner_torque, with the rows' laws worked out once
        return torque, OuterCommand(velocity, rows[:, 6:9], rows[:, 9:11]), wheel_reference


@kernel
def _track_rows(pose, g_pose, g_vel, g_acc, correction, reference_pose, outer_gains, inverse_kinematics, filter_time, period):  # fmt: skip
    """The cascade about the governor, for every robot: the bounded outer law's correction about the
    governor's motion, filtered (``correction`` updated in place), the wheel-speed reference and its
    exact derivative, and the error against the paper's reference. Returns (B, 11): velocity (2),
    wheel reference (2), wheel acceleration (2), error (3, heading wrapped), surface (2)."""
    k00, k01, k10, k11 = inverse_kinematics
    out = np.empty((len(pose), 11))
    for i in range(len(pose)):
        v, omega, _, _, _, surface_1, surface_2 = bounded_outer_row(
            pose[i, 0], pose[i, 1], pose[i, 2], g_pose[i, 0], g_pose[i, 1], g_pose[i, 2], g_vel[i, 0], g_vel[i, 1],
            outer_gains,
        )  # fmt: skip
        # First-order filter: its derivative is known exactly and bounded by 2 max|correction| / T_f.
        rate_v = (v - g_vel[i, 0] - correction[i, 0]) / filter_time
        rate_omega = (omega - g_vel[i, 1] - correction[i, 1]) / filter_time
        velocity_v, velocity_omega = g_vel[i, 0] + correction[i, 0], g_vel[i, 1] + correction[i, 1]
        acceleration_v, acceleration_omega = g_acc[i, 0] + rate_v, g_acc[i, 1] + rate_omega
        correction[i, 0] = correction[i, 0] + period * rate_v
        correction[i, 1] = correction[i, 1] + period * rate_omega
        out[i, 0], out[i, 1] = velocity_v, velocity_omega
        out[i, 2], out[i, 3] = kernels.apply_2x2(k00, k01, k10, k11, velocity_v, velocity_omega)
        out[i, 4], out[i, 5] = kernels.apply_2x2(k00, k01, k10, k11, acceleration_v, acceleration_omega)
        x_e, y_e, theta_e = kernels.posture_error(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2]
        )
        out[i, 6], out[i, 7], out[i, 8] = x_e, y_e, kernels.wrap_angle(theta_e)
        out[i, 9], out[i, 10] = surface_1, surface_2
    return out


# The feasible cascades by name, as the configuration chooses them (ddmr_mj.core.config.FeasibleConfig).
FEASIBLE_LAWS = Registry(
    "feasible cascade",
    {
        "gftsmc": lambda params, limits, reference, period: FeasibleCascade(
            params, limits, reference, period, inner="gftsmc"
        ),
        "smc": lambda params, limits, reference, period: FeasibleCascade(
            params, limits, reference, period, inner="smc"
        ),
        "kanayama": KanayamaComputedTorque,
    },
)


def stacked_feasible(laws, params, limits, reference, period, rows: int) -> tuple[StackedCascade, list[str]]:
    """The feasible cascades ``laws`` as one batch of ``rows`` robots each: (the cascade, the law of each
    block of ``rows`` in order). The bounded inner laws come first and share one governor (their
    cascades differ only after it), the others follow, one cascade each."""
    shared = [law for law in laws if law in BOUNDED_INNER_LAWS]
    others = [law for law in laws if law not in BOUNDED_INNER_LAWS]
    cascades = [FEASIBLE_LAWS[law](params, limits, reference, period) for law in others]
    sizes = [rows] * len(others)
    if shared:
        cascades.insert(0, FeasibleCascade(params, limits, reference, period, inner=tuple(shared)))
        sizes.insert(0, rows * len(shared))
    return StackedCascade(cascades, sizes), shared + others
