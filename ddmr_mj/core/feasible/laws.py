"""The bounded outer law and the bounded inner laws of the feasible cascade: compiled row kernels and their classes."""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible.limits import _positive, largest_step
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.outer import OuterCommand
from ddmr_mj.core.params import RobotParams
from ddmr_mj.core.registry import Registry

# [rad/s] the commanded yaw rate over which the inner laws' scrub compensation ramps in (about a tenth
# of the slowest turn a shipped run asks for: the paper's circle slowed to the TurtleBot's motor, 0.12 rad/s)
SCRUB_YAW_RATE = 0.01


@kernel
def bounded_sliding(s: float, alpha: float, beta: float, exponent: float) -> float:
    """g(s) = (alpha s + beta sig(s)^exponent)/(alpha + beta) for s clipped to [-1, 1]; |g| <= 1.

    Odd, increasing, s g(s) > 0 for s != 0: the GFTSMC reaching law, normalised so that its
    bound is known. Near zero the fractional power dominates (finite-time character).
    """
    s = kernels.clip(s, -1.0, 1.0)
    return (alpha * s + beta * kernels.sig(s, exponent)) / (alpha + beta)


class BoundedKinematicGFTSMC:
    r"""Bounded outer law (saturated Kanayama structure with GFTSMC sliding functions).

    v = v_d cos(theta_e) + V g(x_e/rho), omega = omega_d + k v_d y_e/rho + W g(sin theta_e),
    rho = sqrt(l^2 + x_e^2 + y_e^2), g the bounded GFTSMC function (:func:`bounded_sliding`).

    Args:
        speed_gain: V [m/s], bound of the longitudinal correction.
        turn_gain: W [rad/s], bound of the heading correction.
        lateral_gain: k [1/m]; the lateral correction is bounded by k |v_d|.
        length: l [m]: below it the law is linear in (x_e, y_e), above it saturated.
        alpha, beta, p, q: shape of g (q/p < 1 gives the fractional power).
    """

    def __init__(
        self, *, speed_gain, turn_gain, lateral_gain, length, alpha=1.0, beta=1.0, p=5, q=3, lateral_exponent=1.0
    ):
        self.speed_gain = _positive("speed gain", speed_gain)
        self.turn_gain = _positive("turn gain", turn_gain)
        self.lateral_gain = _positive("lateral gain", lateral_gain)
        self.length = _positive("length", length)
        self.alpha, self.beta = _positive("alpha", alpha), _positive("beta", beta)
        if not (isinstance(p, int) and isinstance(q, int) and p > q > 0 and p % 2 and q % 2):
            raise DdmrError(f"p, q must be positive odd integers with p > q, got p={p}, q={q}")
        self.exponent = q / p
        if not 0 < lateral_exponent <= 1:
            raise DdmrError(f"lateral exponent must be in (0, 1], got {lateral_exponent!r}")
        self.lateral_exponent = float(lateral_exponent)
        self.gains = (
            self.speed_gain,
            self.turn_gain,
            self.lateral_gain,
            self.length,
            self.alpha,
            self.beta,
            float(self.exponent),
            self.lateral_exponent,
        )

    def bounds(self, reference_speed: float, reference_turn_rate: float) -> tuple[float, float]:
        """(max |v| [m/s], max |omega| [rad/s]) the law can command."""
        return (
            abs(reference_speed) + self.speed_gain,
            abs(reference_turn_rate) + self.lateral_gain * abs(reference_speed) + self.turn_gain,
        )

    def __call__(self, pose, reference_pose, reference_velocity) -> OuterCommand:
        rows = _bounded_outer_rows(
            kernels.rows_of(pose), kernels.rows_of(reference_pose), kernels.rows_of(reference_velocity), self.gains
        )
        return OuterCommand.from_rows(rows)


@kernel
def lateral_shape(x_e, y_e, rho, a):
    """(y_e/r) (r/rho)^a, r = |(x_e, y_e)|, of :class:`BoundedKinematicGFTSMC`: y_e/rho for a = 1;
    ~ sig(y_e/l)^a near zero; |.| <= 1; 0 at r = 0."""
    if a == 1.0:
        return y_e / rho
    r = math.hypot(x_e, y_e)
    if not r > 0:
        return 0.0
    return y_e * r ** (a - 1) / rho**a


@kernel
def bounded_outer_row(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, gains):
    """:class:`BoundedKinematicGFTSMC` for one robot: (v, omega, x_e, y_e, theta_e wrapped, theta_e, x_e)."""
    speed_gain, turn_gain, lateral_gain, length, alpha, beta, exponent, lateral_exponent = gains
    x_e, y_e, theta_e = kernels.posture_error(x, y, theta, x_d, y_d, theta_d)
    theta_e = kernels.wrap_angle(theta_e)
    rho = math.sqrt(length**2 + x_e**2 + y_e**2)
    sin_e = math.sin(theta_e)
    v = v_d * math.cos(theta_e) + speed_gain * bounded_sliding(x_e / rho, alpha, beta, exponent)
    omega = (
        omega_d
        + lateral_gain * v_d * lateral_shape(x_e, y_e, rho, lateral_exponent)
        + turn_gain * bounded_sliding(sin_e, alpha, beta, exponent)
    )
    return v, omega, x_e, y_e, theta_e, theta_e, x_e


@kernel
def _bounded_outer_rows(pose, reference_pose, reference_velocity, gains):
    out = np.empty((len(pose), 7))
    for i in range(len(pose)):
        row = bounded_outer_row(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2],
            reference_velocity[i, 0], reference_velocity[i, 1], gains,
        )  # fmt: skip
        for j in range(7):
            out[i, j] = row[j]
    return out


@kernel
def bounded_inner_row(right, left, reference_r, reference_l, acceleration_r, acceleration_l, inertia, coefficient, scrub, envelope, limit, law, alpha, beta, exponent, eta):  # fmt: skip
    """:class:`BoundedWheelSpeedGFTSMC` (``law`` 0) or :class:`BoundedWheelSpeedSMC` (``law`` 1) for one robot."""
    m00, m01, m10, m11 = inertia
    error_r, error_l = reference_r - right, reference_l - left
    inertial_r, inertial_l = kernels.apply_2x2(m00, m01, m10, m11, acceleration_r, acceleration_l)
    coriolis_r, coriolis_l = kernels.coriolis(right, left, coefficient, False)
    scrub_torque, scrub_speed = scrub
    if scrub_torque != 0.0:  # the tyres' scrub, against the turn the reference asks for
        turn = kernels.clip((reference_r - reference_l) / scrub_speed, -1.0, 1.0)
        inertial_r, inertial_l = inertial_r + scrub_torque * turn, inertial_l - scrub_torque * turn
    ff_r = kernels.clip(inertial_r + coriolis_r, -limit, limit)
    ff_l = kernels.clip(inertial_l + coriolis_l, -limit, limit)
    if law == 0:
        u_r = alpha * error_r + beta * kernels.sig(error_r, exponent)
        u_l = alpha * error_l + beta * kernels.sig(error_l, exponent)
    else:
        u_r, u_l = eta * kernels.sign(error_r), eta * kernels.sign(error_l)
    fb_r, fb_l = kernels.apply_2x2(m00, m01, m10, m11, u_r, u_l)
    lam = largest_step(ff_r, ff_l, fb_r, fb_l, limit)
    tau_r, tau_l = kernels.clip(ff_r + lam * fb_r, -limit, limit), kernels.clip(ff_l + lam * fb_l, -limit, limit)
    corner, no_load, margin = envelope
    if corner < math.inf:  # the motor's envelope at the measured speed and at the reference
        tau_r = _within_envelope(tau_r, right, reference_r, limit, corner, no_load, margin)
        tau_l = _within_envelope(tau_l, left, reference_l, limit, corner, no_load, margin)
    return tau_r, tau_l


@kernel
def _within_envelope(torque, speed, reference, limit, corner, no_load, margin):
    """``torque`` [N m] within what the motor gives at the measured ``speed`` and at the ``reference``
    [rad/s] (taken no faster than the no-load speed, which no wheel passes by its motor), each up to
    ``margin`` [rad/s] faster (slower, for the least torque): the true speed, which the measurement
    lags, lies between them, within the measurement's resolution (``margin``) of the one and,
    overshooting, of the other. A reference within the margin of no-load therefore brakes: a wheel
    is not driven where a speed within the margin of it leaves the motor nothing to give."""
    toward = kernels.clip(reference, -no_load, no_load)
    least = max(_least(speed - margin, limit, corner, no_load), _least(toward - margin, limit, corner, no_load))
    most = min(_most(speed + margin, limit, corner, no_load), _most(toward + margin, limit, corner, no_load))
    return kernels.clip(torque, least, max(least, most))


@kernel
def _most(speed, limit, corner, no_load):
    """The most wheel torque [N m] a DC motor gives at wheel ``speed`` [rad/s] as planned: ``limit`` up
    to the ``corner`` speed, then falling along the motor's line to 0 at its ``no_load`` speed."""
    return kernels.clip(limit * (no_load - speed) / (no_load - corner), -limit, limit)


@kernel
def _least(speed, limit, corner, no_load):
    """The least (most negative) wheel torque [N m] of :func:`_most`, the same line mirrored."""
    return kernels.clip(-limit * (no_load + speed) / (no_load - corner), -limit, limit)


@kernel
def _bounded_inner_rows(speeds, references, accelerations, inertia, coefficient, scrub, envelope, limit, laws, gains):
    """Each row's bounded inner law ``laws[i]`` (0 GFTSMC, 1 SMC) with its ``gains[i]`` (alpha, beta, exponent, eta)."""
    out = np.empty((len(speeds), 2))
    for i in range(len(speeds)):
        alpha, beta, exponent, eta = gains[i, 0], gains[i, 1], gains[i, 2], gains[i, 3]
        out[i, 0], out[i, 1] = bounded_inner_row(
            speeds[i, 0], speeds[i, 1], references[i, 0], references[i, 1], accelerations[i, 0], accelerations[i, 1],
            inertia, coefficient, scrub, envelope, limit, laws[i], alpha, beta, exponent, eta,
        )  # fmt: skip
    return out


class BoundedWheelSpeedGFTSMC:
    """Inner wheel-speed GFTSMC within the torque limit by design.

    tau = tau_ff + lambda M u(e), tau_ff = M dw_ref + C(w) + S, u = alpha e + beta sig(e)^(q/p) [rad/s^2],
    lambda in [0, 1] the largest with |tau_i| <= limit (the feedback vector is shortened, its
    direction kept; tau_ff is itself clipped if it ever exceeds the limit). No integral state.

    S is the tyres' scrub (the dry yaw friction M_s of wide tyres, :mod:`ddmr_mj.core.scrub`):
    +-M_s R / (2 L) on the right and left wheel, in the sense of the turn the wheel-speed reference
    asks for, ramped in over +-``SCRUB_YAW_RATE`` of it so that it does not switch on a straight
    line. Without it the feedback alone must hold M_s: on the TurtleBot's 18 mm tyres that is a
    wheel-speed error of M_s R / (2 L alpha (M_11 - M_12)) = 3.4 rad/s on each wheel (7 between
    them) at alpha = 12.5/s, and the robot does not turn on a circle of 0.12 rad/s. None for
    point-contact tyres (M_s = 0).

    Args:
        params: the robot; limit: motor torque limit [N m]; period: control period [s].
        alpha: [1/s], default 1/(20 period) (50/s at 1 ms: the paper's inner alpha);
        beta: [(rad/s)^(1-q/p)/s]; p, q: odd integers, p > q.
        scrub_moment: M_s [N m] of the robot's tyres (0: none).
        envelope: (corner, no-load) wheel speeds [rad/s] of a DC motor and the measurement's margin
            [rad/s] (:attr:`~ddmr_mj.core.feasible.limits.TractionLimits.envelope_margin`; 0 if
            left out): above the corner the torque stays within the motor's line from ``limit``
            there to 0 at no-load, at the measured speed and at the reference, each moved by the
            margin (:func:`_within_envelope`); (inf, inf): a torque source.
    """

    name = "gftsmc"
    law_index = 0  # bounded_inner_row's switch

    def __init__(self, params: RobotParams, limit: float, period: float, *, alpha=None, beta=2.0, p=5, q=3, scrub_moment=0.0, envelope=(math.inf, math.inf)):  # fmt: skip
        self.params, self.limit = params, _positive("torque limit", limit)
        self.alpha = 1.0 / (20 * period) if alpha is None else _positive("alpha", alpha)
        self.beta, self.exponent = _positive("beta", beta), q / p
        self.eta = self.limit / np.max(np.abs(params.wheel_space_inertia).sum(axis=1))
        self.gains = (float(self.alpha), float(self.beta), float(self.exponent), float(self.eta))
        if not (isinstance(scrub_moment, (int, float)) and math.isfinite(scrub_moment) and scrub_moment >= 0):
            raise DdmrError(f"scrub moment must be a finite number of N m >= 0, got {scrub_moment!r}")
        radius, half_track = params.wheel_radius, params.half_track
        # (the torque on each wheel [N m], the wheel-speed difference [rad/s] of SCRUB_YAW_RATE)
        scrub = (scrub_moment * radius / (2 * half_track), 2 * half_track * SCRUB_YAW_RATE / radius)
        self.model_terms = (
            kernels.matrix_entries(params.wheel_space_inertia), float(params.coriolis_coefficient), scrub,
            (float(envelope[0]), float(envelope[1]), float(envelope[2]) if len(envelope) > 2 else 0.0),
        )  # fmt: skip

    def __call__(self, wheel_speeds, reference_speeds, reference_accelerations):
        return bounded_inner_torque([self], wheel_speeds, reference_speeds, reference_accelerations)


class BoundedWheelSpeedSMC(BoundedWheelSpeedGFTSMC):
    """Inner conventional SMC within the limit: u = eta sign(e), with eta M the torque left after
    tau_ff (eta = the budget's acceleration, so the switching term is saturated by design)."""

    name = "smc"
    law_index = 1


def bounded_inner_torque(laws, wheel_speeds, reference_speeds, reference_accelerations) -> np.ndarray:
    """Wheel torques [N m], (batch, 2), of bounded inner ``laws`` of one robot and limit, each on
    its equal block of the rows, in one compiled call."""
    law = laws[0]
    return _bounded_inner_rows(
        kernels.rows_of(wheel_speeds),
        kernels.rows_of(reference_speeds),
        kernels.rows_of(reference_accelerations),
        *law.model_terms,
        law.limit,
        *_inner_law_rows(laws, len(wheel_speeds)),
    )


def _inner_law_rows(laws, batch: int) -> tuple[np.ndarray, np.ndarray]:
    """(law index (batch,), gains (batch, 4)) of bounded inner ``laws``, each on its equal block of rows."""
    rows = batch // len(laws)
    if rows * len(laws) != batch:
        raise DdmrError(f"{len(laws)} inner laws need equal blocks of rows, got {batch} rows")
    indices = np.repeat(np.array([law.law_index for law in laws], dtype=np.int64), rows)
    return indices, np.repeat(np.array([law.gains for law in laws]), rows, axis=0)


# The bounded inner laws of FeasibleCascade by name.
BOUNDED_INNER_LAWS = Registry("bounded inner law", {"gftsmc": BoundedWheelSpeedGFTSMC, "smc": BoundedWheelSpeedSMC})
