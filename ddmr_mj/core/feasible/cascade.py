"""The feasible cascade (governor, bounded outer law about it, filtered correction, bounded inner law) and the registries."""

from __future__ import annotations

import functools
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.baselines import KanayamaComputedTorque
from ddmr_mj.core.contract import ControlStep, Observation
from ddmr_mj.core.feasible.design import BoundedLawSettings
from ddmr_mj.core.feasible.governor import _NO_POSE, _NO_VELOCITY, FeasibleGovernor
from ddmr_mj.core.feasible.laws import (
    BOUNDED_INNER_LAWS,
    BoundedKinematicGFTSMC,
    _inner_law_rows,
    bounded_inner_row,
    bounded_outer_row,
)
from ddmr_mj.core.feasible.limits import _positive
from ddmr_mj.core.feasible.virtual_robot import governor_period
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.outer import OuterCommand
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
        governor: :class:`~ddmr_mj.core.feasible.design.GovernorSettings` (default: the design).
        bounded: :class:`~ddmr_mj.core.feasible.design.BoundedLawSettings`, the bounded laws' gains,
            the correction's filter time T_f (default 20 periods) and tracking time (default 20 T_f).
        scrub_moment: the dry yaw friction M_s [N m] of the robot's tyres, which the inner laws
            compensate (:class:`~ddmr_mj.core.feasible.laws.BoundedWheelSpeedGFTSMC`); 0: none.
    """

    def __init__(self, params, limits, reference, period, *, inner="gftsmc", governor=None, bounded=None, lateral_exponent=1.0, scrub_moment=0.0):  # fmt: skip
        self.params, self.limits, self.period = params, limits, _positive("period", period)
        self.governor = FeasibleGovernor(limits, reference, period, governor)
        bounded = BoundedLawSettings() if bounded is None else bounded
        self.filter_time = 20 * period if bounded.filter_time is None else bounded.filter_time
        # 20 filter times: at 10 (0.2 s) the correction bounds (spare acceleration x t_track) were too
        # small for the disturbance on a line (heading error > 0.01 rad, 80 % of a line grid)
        t_track = 20 * self.filter_time if bounded.tracking_time is None else bounded.tracking_time
        # Correction bounds: what the torque left over by the governor can do in one tracking time.
        spare = (1 - self.governor.settings.share) * limits.motor_torque
        # Where the wheels have a top speed, never more than the wheels can give (the turn rate and
        # speed of a wheel at its top speed): a heading correction of 10 rad/s on a robot that
        # turns at 2 set the heading loop oscillating, its wheels at their top speed. The law's
        # length and lateral gain follow the (capped) speed bound, as they always did.
        dv = min(0.5 * spare / limits.torque_per_acceleration * t_track, limits.max_speed)
        dw = min(0.5 * spare / limits.torque_per_yaw_acceleration * t_track, limits.max_turn_rate)
        length = dv * t_track
        self.outer = BoundedKinematicGFTSMC(
            speed_gain=dv,
            turn_gain=dw,
            length=length,
            lateral_gain=length * (2.0 / t_track) ** 2 / (4 * max(reference.max_speed, 1e-6) ** 2),
            lateral_exponent=self.governor.law.lateral_exponent if lateral_exponent is None else lateral_exponent,
            alpha=bounded.outer_alpha,
            beta=bounded.outer_beta,
            p=bounded.outer_p,
            q=bounded.outer_q,
        )
        self._inverse_kinematics = kernels.matrix_entries(params.inverse_kinematics)
        names = (inner,) if isinstance(inner, str) else tuple(inner)
        gains = dict(alpha=bounded.inner_alpha, beta=bounded.inner_beta, p=bounded.inner_p, q=bounded.inner_q)
        gains["scrub_moment"] = scrub_moment
        corner, no_load = limits.max_wheel_speed, limits.no_load_wheel_speed
        motor_line = math.isfinite(no_load)  # a DC motor's envelope, falling from the corner to no-load
        gains["envelope"] = (corner, no_load, limits.envelope_margin) if motor_line else (math.inf, math.inf, 0.0)
        self.inner_laws = [BOUNDED_INNER_LAWS[name](params, limits.motor_torque, period, **gains) for name in names]
        self.reset()

    def reset(self):
        self.governor.reset()
        self._correction = None

    def __call__(self, obs: Observation) -> ControlStep:
        pose, wheel_speeds, reference_pose = obs.pose, obs.wheel_speeds, obs.reference_pose
        if self.governor.pose is None:
            self._start(pose, wheel_speeds, obs.time)
        governor = self.governor
        ref = governor.reference
        if ref.row >= 0:  # the kernel samples the reference at each robot's clock
            governor_pose, governor_velocity = _NO_POSE, _NO_VELOCITY
        else:
            governor_pose, governor_velocity = ref.pose_velocity(governor.sigma)
        laws, gains = self._inner_rows
        rows = _feasible_rows(
            kernels.rows_of(pose), kernels.rows_of(wheel_speeds), kernels.rows_of(reference_pose), laws, gains,
            self.constants, *governor.row_state(), self._correction, ref.row, governor_pose, governor_velocity,
        )  # fmt: skip
        governor.advance()
        return ControlStep(rows[:, 0:2], OuterCommand(rows[:, 5:7], rows[:, 2:5], rows[:, 7:9]), rows[:, 9:11])

    def _start(self, pose, wheel_speeds, time: float) -> None:
        """Start the governor at the robots' measured motion and ``time`` [s], before the first step."""
        self.governor.start(pose, apply_2x2(self.params.forward_kinematics, wheel_speeds), time)
        self._correction = np.zeros((len(pose), 2))
        self._inner_rows = _inner_law_rows(self.inner_laws, len(pose))

    @functools.cached_property
    def constants(self) -> np.ndarray:
        """Every constant :func:`feasible_row` reads, in one array (a call converts one array much
        faster than a dozen tuples): the reference's terms, the governor's law gains and constants,
        the outer law's gains, K^-1, T_f, the period, M, the Coriolis coefficient, the torque
        limit, the scrub compensation's two terms and the motor's envelope (corner and no-load
        wheel speeds [rad/s], inf without one, and the measurement's margin [rad/s]);
        :func:`_unpacked` reads them back."""
        governor, law = self.governor, self.inner_laws[0]
        inertia, coefficient, scrub, envelope = law.model_terms
        parts = [governor.reference.terms, governor.law.gains]
        parts += [entry if isinstance(entry, tuple) else (entry,) for entry in governor.row_constants]
        parts += [self.outer.gains, self._inverse_kinematics, (self.filter_time, self.period), inertia]
        parts += [(coefficient, law.limit), scrub, envelope]
        flat = np.array([float(value) for part in parts for value in part])
        if len(flat) != _CONSTANTS:
            raise AssertionError(f"the feasible cascade packs {len(flat)} constants, _unpacked reads {_CONSTANTS}")
        return flat


_CONSTANTS = 64  # the length of FeasibleCascade.constants


@kernel
def _unpacked(c):
    """The tuples :func:`feasible_row` takes, from :attr:`FeasibleCascade.constants` (in its order)."""
    reference_terms = (c[0], c[1], c[2], c[3], c[4])
    governor_gains = (c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12])
    governor_terms = (
        c[13], c[14], c[15], c[16], c[17], (c[18], c[19], c[20], c[21]), (c[22], c[23], c[24], c[25]),
        c[26], c[27], c[28], c[29], c[30], c[31], c[32], c[33], (c[34], c[35]), (c[36], c[37]), c[38],
    )  # fmt: skip
    outer_gains = (c[39], c[40], c[41], c[42], c[43], c[44], c[45], c[46])
    inverse_kinematics, inertia = (c[47], c[48], c[49], c[50]), (c[53], c[54], c[55], c[56])
    return reference_terms, governor_gains, governor_terms, outer_gains, inverse_kinematics, c[51], c[52], inertia, c[57], c[58], (c[59], c[60]), (c[61], c[62], c[63])  # fmt: skip


@kernel
def _feasible_rows(pose, speeds, reference_pose, laws, inner_gains, constants, g_pose, g_velocity, sigma, factor, previous_command, has_previous, time, correction, kind, governor_pose, governor_velocity):  # fmt: skip
    """One step of the feasible cascade for every robot (:func:`feasible_row` on each row), (B, 11)."""
    terms = _unpacked(constants)
    state = (g_pose, g_velocity, sigma, factor, previous_command, has_previous, time)
    out = np.empty((len(pose), 11))
    for i in range(len(pose)):
        row = feasible_row(
            i, pose[i, 0], pose[i, 1], pose[i, 2], speeds[i, 0], speeds[i, 1],
            reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2],
            state, correction, kind, governor_pose, governor_velocity, terms,
            laws[i], inner_gains[i, 0], inner_gains[i, 1], inner_gains[i, 2], inner_gains[i, 3],
        )  # fmt: skip
        for j in range(11):
            out[i, j] = row[j]
    return out


@kernel
def feasible_step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
    """:func:`feasible_row` of one robot with a compiled reference, as a controller of the
    compiled single-robot loop (:class:`~ddmr_mj.core.single.FeasibleController`): ``arguments``
    (constants, the governor's arrays, ``clock`` (whether there is a previous command, the
    governor's time [s], its period [s]; advanced here as the governor's own ``advance``), the
    correction, the reference kind, the robot's row, the inner law and its four gains). ``v_d``,
    ``omega_d``: unused (the governor makes the motion the outer law tracks)."""
    constants, g_pose, g_velocity, sigma, factor, previous_command, clock, correction, kind, row, law, alpha, beta, exponent, eta = arguments  # fmt: skip
    state = (g_pose, g_velocity, sigma, factor, previous_command, clock[0] > 0, clock[1])
    out = feasible_row(
        row, x, y, theta, right, left, x_d, y_d, theta_d, state, correction, kind, _NO_POSE, _NO_VELOCITY,
        _unpacked(constants), law, alpha, beta, exponent, eta,
    )  # fmt: skip
    clock[0] = 1.0
    clock[1] = clock[1] + clock[2]
    return out


@kernel
def feasible_row(i, x, y, theta, right, left, x_d, y_d, theta_d, governor_state, correction, kind, governor_pose, governor_velocity, terms, law, alpha, beta, exponent, eta):  # fmt: skip
    """One step of the feasible cascade for robot ``i`` (row ``i`` of the governor's and the correction's
    state, updated in place): the governor, the bounded outer law about it with its filtered
    correction, the bounded inner law. Returns (tau_r, tau_l [N m], x_e, y_e [m], theta_e [rad,
    wrapped], v [m/s], omega [rad/s], surface_1, surface_2, wheel-speed reference right, left
    [rad/s]), the order of a compiled controller (:mod:`ddmr_mj.core.single`). ``terms``: :func:`_unpacked`;
    the governor's reference: shipped reference ``kind``, or for -1 the samples ``governor_pose``,
    ``governor_velocity`` at its clock."""
    g_pose, g_velocity, sigma, factor, previous_command, has_previous, time = governor_state
    (
        reference_terms, governor_gains, governor_terms, outer_gains, inverse_kinematics, filter_time, period,
        inertia, coefficient, limit, scrub, envelope,
    ) = terms  # fmt: skip
    sample = (0.0, 0.0, 0.0, 0.0, 0.0)
    if kind < 0:
        sample = (governor_pose[i, 0], governor_pose[i, 1], governor_pose[i, 2], governor_velocity[i, 0], governor_velocity[i, 1])  # fmt: skip
    g_x, g_y, g_theta, g_v, g_omega, g_dv, g_domega = governor_period(
        i, governor_state, period, kind, reference_terms, sample, governor_gains, governor_terms
    )
    # the bounded outer law's correction about the governor's motion, filtered (correction updated in
    # place): its derivative is known exactly and bounded by 2 max|correction| / T_f
    v, omega, _, _, _, surface_1, surface_2 = bounded_outer_row(
        x, y, theta, g_x, g_y, g_theta, g_v, g_omega, outer_gains
    )
    rate_v = (v - g_v - correction[i, 0]) / filter_time
    rate_omega = (omega - g_omega - correction[i, 1]) / filter_time
    velocity_v, velocity_omega = g_v + correction[i, 0], g_omega + correction[i, 1]
    acceleration_v, acceleration_omega = g_dv + rate_v, g_domega + rate_omega
    correction[i, 0] = correction[i, 0] + period * rate_v
    correction[i, 1] = correction[i, 1] + period * rate_omega
    # the wheel-speed reference, its exact derivative, and the error against the paper's reference
    k00, k01, k10, k11 = inverse_kinematics
    reference_r, reference_l = kernels.apply_2x2(k00, k01, k10, k11, velocity_v, velocity_omega)
    acceleration_r, acceleration_l = kernels.apply_2x2(k00, k01, k10, k11, acceleration_v, acceleration_omega)
    x_e, y_e, theta_e = kernels.posture_error(x, y, theta, x_d, y_d, theta_d)
    tau_r, tau_l = bounded_inner_row(
        right, left, reference_r, reference_l, acceleration_r, acceleration_l, inertia, coefficient, scrub, envelope,
        limit, law, alpha, beta, exponent, eta,
    )  # fmt: skip
    return (
        tau_r, tau_l, x_e, y_e, kernels.wrap_angle(theta_e), velocity_v, velocity_omega, surface_1, surface_2,
        reference_r, reference_l,
    )  # fmt: skip


def _bounded_cascade(inner: str):
    """The factory of the feasible cascade with the bounded inner law ``inner``."""

    def make(params, limits, reference, period, governor=None, bounded=None, scrub_moment=0.0):
        return FeasibleCascade(
            params, limits, reference, period, inner=inner, governor=governor, bounded=bounded,
            scrub_moment=scrub_moment,
        )  # fmt: skip

    return make


def _kanayama(params, limits, reference, period, governor=None, bounded=None, scrub_moment=0.0):
    """The baseline: no governor (its gains come from the yaw time scale of the limits alone) and no
    scrub compensation (its computed torque is the rigid model's)."""
    return KanayamaComputedTorque(params, limits, reference, period)


# The feasible cascades by name, as the configuration chooses them (ddmr_mj.core.config.FeasibleConfig).
FEASIBLE_LAWS = Registry(
    "feasible cascade", {"gftsmc": _bounded_cascade("gftsmc"), "smc": _bounded_cascade("smc"), "kanayama": _kanayama}
)


def stacked_feasible(
    laws, params, limits, reference, period, rows: int, governor=None, bounded=None, scrub_moment=0.0
) -> tuple[StackedCascade, list[str]]:
    """The feasible cascades ``laws`` as one batch of ``rows`` robots each: (the cascade, the law of each
    block of ``rows`` in order). The bounded inner laws come first and share one governor (their
    cascades differ only after it; ``governor``: its :class:`GovernorSettings`; ``bounded``: the bounded
    laws' :class:`BoundedLawSettings`; ``scrub_moment``: the tyres' scrub [N m] they compensate), the
    others follow, one cascade each."""
    shared = [law for law in laws if law in BOUNDED_INNER_LAWS]
    others = [law for law in laws if law not in BOUNDED_INNER_LAWS]
    cascades = [
        FEASIBLE_LAWS[law](params, limits, reference, period, governor, bounded, scrub_moment) for law in others
    ]
    sizes = [rows] * len(others)
    if shared:
        shared_cascade = FeasibleCascade(
            params,
            limits,
            reference,
            period,
            inner=tuple(shared),
            governor=governor,
            bounded=bounded,
            scrub_moment=scrub_moment,
        )
        cascades.insert(0, shared_cascade)
        sizes.insert(0, rows * len(shared))
    return StackedCascade(cascades, sizes), shared + others
