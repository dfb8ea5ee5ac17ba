"""The feasible-trajectory layer: a time-scaled copy of the reference and a virtual robot that tracks it."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.feasible.design import GovernorSettings, governor_gains
from ddmr_mj.core.feasible.limits import _positive
from ddmr_mj.core.feasible.virtual_robot import governor_period, governor_row
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.outer import posture_error
from ddmr_mj.core.references import reference_row

if TYPE_CHECKING:
    from ddmr_mj.core.feasible.limits import TractionLimits
    from ddmr_mj.core.feasible.reference import ReferenceFunction


class FeasibleGovernor:
    r"""Feasible-trajectory layer: a time-scaled copy of the reference and a virtual robot that tracks it.

    *Time scaling.* The governor follows the reference along its own clock sigma with speed factor
    s = dsigma/dt in [s_min, s_max]: the time-scaled reference has velocity s (v_d, omega_d)(sigma)
    and acceleration s^2 (dv_d, domega_d)(sigma) + ds/dt (v_d, omega_d)(sigma). s is slowed while the
    virtual robot is behind it or turned away (factor exp(-E/E_0), E = |x_e| + l (1 - cos theta_e); a
    lateral offset y_e does not slow it, see ``slow_lateral``) and
    otherwise drives the phase lag phi = t - sigma to zero (modulo the period P of a periodic
    reference, in whichever direction s_min <= s <= s_max reaches sooner):
    s* = sat_[s_min, s_max](1 + (phi - nP)/phi_0) exp(-E/E_0) (blended towards s_min),
    ds/dt = sat((s* - s)/T_s, dsdot_max).
    Once phi = 0 and s = 1 the time-scaled reference *is* the paper's reference on its own clock.

    *Virtual robot.* A unicycle with velocity states (v_g, omega_g) [m/s, rad/s], started at the real
    robot's measured pose and velocity, steered by the bounded outer law
    (:class:`BoundedKinematicGFTSMC`) onto the time-scaled reference; omega_c is kept within the
    lateral budget (|v_g omega_c| <= lateral_share a_lat) and the acceleration

        (dv, domega) = d/dt(v_c, omega_c) + ((v_c, omega_c) - (v_g, omega_g))/T_v

    is shortened (direction kept) until the wheel torque M K^-1 (dv, domega) + C(K^-1 (v_g, omega_g))
    fits ``share`` of the motor limit (d/dt of the command: its change along the governor's own
    smooth trajectory over one step). So its pose, velocity and acceleration are realisable by
    construction, and the cascade only has to track it from zero error.

    *Wheels with a top speed* (a DC motor's corner; none for an ideal torque source, where none of
    this acts). The command keeps |v|/v_top + |omega|/omega_top <= catch_up_share (turning
    first), so that no wheel is asked beyond that share of its top speed. And far from a turning
    reference the virtual robot pursues the time-scaled reference's point: beyond one turning
    radius v_n/omega_n of it (and 4 l) the law steers along the line of sight to the point, as a
    target at rest, with speed bound catch_up_share v_top, and the clock runs at the reference's own
    pace (s -> 1: no slow-down, no phase correction, so that the lag the join search chose is kept);
    within a quarter radius (and l) it is the posture law above; blended linearly in between
    (:func:`~ddmr_mj.core.feasible.virtual_robot.far_field_sample`). Without it, far from a small
    circle the posture error is taken in the frame of a point that turns with the clock, and the
    virtual robot ended 0.6 m from a 0.1 m circle after 20 s (the TurtleBot, 2.2 m away).

    Args:
        limits: :class:`TractionLimits`; reference: :class:`ReferenceFunction`; period: control period [s].
        settings: :class:`~ddmr_mj.core.feasible.design.GovernorSettings` (default: the design);
            every gain is derived from them by :func:`~ddmr_mj.core.feasible.design.governor_gains`.
    """

    def __init__(
        self,
        limits: TractionLimits,
        reference: ReferenceFunction,
        period: float,
        settings: GovernorSettings | None = None,
    ):
        self.limits, self.reference = limits, reference
        self.period = _positive("period", period)
        self.settings = GovernorSettings() if settings is None else settings
        self.gains = governor_gains(limits, reference, self.settings)
        self.law = self.gains.law
        # Where the wheels have a top speed (a loop as built), the virtual robot is integrated at most
        # at the join search's step: a loop slower than that (50 Hz on the TurtleBot) steps it that
        # many times a period, so that its heading loop is not a discrete one at the control period
        # (at 20 ms it turned back and forth at 7 Hz, 0.08-1.28 rad/s about 0.70 on the reference).
        # Without a top speed (the ideal loop) it takes one step a period, as it did; a reference
        # without a compiled sampler is sampled once a period, so it takes one step too.
        finer = math.isfinite(limits.max_speed) and reference.row >= 0
        self.substeps = max(1, math.ceil(self.period / self.gains.plan_period - 1e-9)) if finer else 1
        self.reset()

    def reset(self) -> None:
        self.pose = None

    def start(self, pose: np.ndarray, velocity: np.ndarray, time: float = 0.0) -> None:
        """Start the virtual robot at the real robot's pose (B,3) and body velocity (B,2), its own
        clock at ``time`` [s] (the run's start; a controller that acts ahead of its measurements
        starts that far ahead)."""
        batch = len(pose)
        self.pose = np.array(pose, dtype=float, order="C")  # the kernels' one layout (kernels.rows_of)
        self.velocity = np.array(velocity, dtype=float, order="C")
        self._previous_command, self._has_previous = np.zeros((batch, 2)), False
        self.time = float(time)
        ref = self.reference
        # Join the reference where it is nearest (position, plus heading through l(1 - cos)).
        if math.isfinite(ref.period):
            candidates = np.linspace(0.0, ref.period, 721)[:-1]
        else:
            candidates = np.linspace(-6.0 / max(ref.max_speed, 1e-6), 6.0 / max(ref.max_speed, 1e-6), 1201)
        cp, _, _ = ref.samples(candidates)
        cost = np.hypot(cp[None, :, 0] - self.pose[:, None, 0], cp[None, :, 1] - self.pose[:, None, 1])
        cost += self.gains.slow_error * (1 - np.cos(cp[None, :, 2] - self.pose[:, None, 2]))
        self.sigma = candidates[np.argmin(cost, axis=1)]
        # A robot already moving along the reference keeps its pace: the clock starts at the speed
        # factor its measured speed gives (s_min for a robot at rest).
        _, join_velocity, _ = ref.samples(self.sigma)
        pace = np.abs(self.velocity[:, 0]) / np.maximum(np.abs(join_velocity[:, 0]), 1e-9)
        self.factor = np.clip(pace, self.gains.min_speed_factor, 1.0)
        self.factor_rate_now = np.zeros(batch)
        settings = self.settings
        if settings.plan_candidates > 0:
            self.sigma = self._planned_join(settings.plan_candidates, self.gains.plan_period, settings.plan_horizon)

    def _planned_join(self, count, plan_period, horizon):
        """Re-planned approach: the join time sigma_0 whose coarse simulation (period ``plan_period``)
        of this governor reaches the paper's reference soonest; candidates: the nearest point and
        other candidates spread over one period (at most T/3 apart), or for a line over
        [-T/2, d/v_n + v_n/a_g + T] ahead of the nearest point (see the class docstring).

        A robot's plan is a function of its start (pose and velocity) alone, so it is simulated once
        per distinct start: a sweep's batch holds a few starts, each under many disturbances."""
        starts = np.column_stack([self.pose, self.velocity])
        _, first, inverse = np.unique(starts, axis=0, return_index=True, return_inverse=True)
        return self._planned_join_of(first, count, plan_period, horizon)[inverse.reshape(-1)]

    def _planned_join_of(self, robots, count, plan_period, horizon):
        """:meth:`_planned_join` of the robots at indices ``robots``."""
        ref, batch = self.reference, len(robots)
        pose, velocity, sigma, factor = (
            self.pose[robots],
            self.velocity[robots],
            self.sigma[robots],
            self.factor[robots],
        )
        t_scale, v_n = self.gains.time_scale, max(ref.max_speed, 1e-6)
        if math.isfinite(ref.period):
            # one period, candidates at most T/3 apart (at most 48)
            count = int(min(48, max(count, math.ceil(3 * ref.period / t_scale))))
            offsets = np.broadcast_to(np.arange(count) / count * ref.period, (batch, count))
        else:
            # a line: the lag lost while approaching must be worked off, and catching up (s > 1) is
            # slower than falling back (s < 1); so join ahead of the nearest point, by up to the time
            # the approach takes: distance / v_n + the time to reach v_n + T (window [-T/2, that]).
            window = self.settings.plan_window
            if window is not None:
                lo, hi = np.full(batch, window[0]), np.full(batch, window[1])
            else:
                near, _, _ = ref.samples(sigma)
                distance = np.hypot(near[:, 0] - pose[:, 0], near[:, 1] - pose[:, 1])
                a_g = self.settings.share * self.limits.max_acceleration
                lo = np.full(batch, -0.5 * t_scale)
                hi = distance / v_n + v_n / a_g + t_scale
            offsets = lo[:, None] + (hi - lo)[:, None] * np.arange(count)[None, :] / max(count - 1, 1)
        sigma0 = (sigma[:, None] + offsets).ravel()
        steps = int(round(horizon / plan_period))
        pose, velocity = np.repeat(pose, count, axis=0), np.repeat(velocity, count, axis=0)
        if ref.row >= 0:  # the whole coarse simulation in one compiled call
            last_bad = _planned_join_rows(
                pose, velocity, sigma0.copy(), np.repeat(factor, count), count, steps, float(plan_period),
                self.law.gains, self.row_constants, ref.row, ref.terms, self.time,
            )  # fmt: skip
        else:
            last_bad = self._planned_join_through(ref, pose, velocity, sigma0, plan_period, steps)
        best = np.argmin(last_bad.reshape(batch, count), axis=1)
        return sigma0.reshape(batch, count)[np.arange(batch), best]

    def _planned_join_through(self, ref, pose, velocity, sigma0, plan_period, steps) -> np.ndarray:
        """The last time [s] each candidate of :meth:`_planned_join` is off the reference, for a
        reference without a compiled sampler: the same governor, stepped from Python."""
        trial = FeasibleGovernor(self.limits, ref, plan_period, dataclasses.replace(self.settings, plan_candidates=0))
        trial.start(pose, velocity, self.time)
        trial.sigma = sigma0.copy()  # the trial advances its clock in place
        last_bad = np.zeros(len(sigma0))
        for k in range(steps):
            t = self.time + k * plan_period
            pose, _, _ = trial.step()
            paper_pose, _ = ref.pose_velocity(np.full(1, t))
            e = posture_error(pose, np.repeat(paper_pose, len(pose), axis=0))
            bad = (np.hypot(e[:, 0], e[:, 1]) > _ON_REFERENCE) | (np.abs(wrap_angle(e[:, 2])) > _ON_REFERENCE)
            last_bad[bad] = t
        return last_bad

    def step(self, *_):
        """Advance one period; returns (pose (B,3), velocity (B,2), acceleration (B,2)) before the step."""
        ref = self.reference
        if ref.row >= 0:  # the kernel samples the reference at each robot's clock
            reference_pose, reference_velocity = _NO_POSE, _NO_VELOCITY
        else:
            reference_pose, reference_velocity = ref.pose_velocity(self.sigma)
        rows = _governor_rows(
            self.pose,
            self.velocity,
            self.sigma,
            self.factor,
            self._previous_command,
            self._has_previous,
            self.time,
            self.period,
            ref.row,
            ref.terms,
            reference_pose,
            reference_velocity,
            self.law.gains,
            self.row_constants,
        )
        self.advance()
        return rows[:, 0:3], rows[:, 3:5], rows[:, 5:7]

    def advance(self) -> None:
        """The governor's own clock after a step of its kernels (which update its arrays in place)."""
        self._has_previous = True
        self.time += self.period

    def row_state(self) -> tuple:
        """The state :func:`~ddmr_mj.core.feasible.virtual_robot.governor_row` reads and updates, as of
        now: (pose, velocity, clock sigma, speed factor, previous command, whether there is one, time)."""
        return self.pose, self.velocity, self.sigma, self.factor, self._previous_command, self._has_previous, self.time

    @functools.cached_property
    def row_constants(self) -> tuple:
        """The governor's constants in the order
        :func:`~ddmr_mj.core.feasible.virtual_robot.governor_row` reads them (set in __init__, never changed)."""
        limits, ref, settings, gains = self.limits, self.reference, self.settings, self.gains
        return (
            float(settings.lateral_share),
            float(limits.lateral_acceleration),
            float(limits.max_turn_rate),
            float(gains.velocity_time),
            float(settings.share * limits.motor_torque),
            kernels.matrix_entries(limits.params.inverse_kinematics),
            kernels.matrix_entries(limits.params.wheel_space_inertia),
            float(limits.params.coriolis_coefficient),
            float(settings.slow_lateral),
            float(gains.slow_error),
            float(ref.period),
            float(gains.min_speed_factor),
            float(gains.max_speed_factor),
            float(gains.factor_rate),
            float(gains.factor_time),
            tuple(float(value) for value in gains.far_field),
            tuple(float(value) for value in gains.wheel_budget),
            float(self.substeps),
        )


_ON_REFERENCE = 2e-3  # [m] and [rad]: a planned approach is on the paper's reference within these
_NO_POSE, _NO_VELOCITY = np.empty((0, 3)), np.empty((0, 2))  # the samples a compiled reference does not need


@kernel
def _governor_rows(pose, velocity, sigma, factor, previous_command, has_previous, time, h, kind, reference_terms, reference_pose, reference_velocity, law_gains, terms):  # fmt: skip
    """One period ``h`` [s] of every virtual robot (:meth:`FeasibleGovernor.step`): updates ``pose``,
    ``velocity``, ``sigma``, ``factor`` and ``previous_command`` in place and returns (pose,
    velocity, acceleration) before the period, (B, 7) (:func:`governor_period`). The reference at
    each robot's clock: shipped reference ``kind`` (:func:`~ddmr_mj.core.references.reference_row`
    with ``reference_terms``), or for ``kind`` -1 the samples ``reference_pose`` (B, 3) and
    ``reference_velocity`` (B, 2)."""
    out = np.empty((len(pose), 7))
    for i in range(len(pose)):
        x_d, y_d, theta_d, v_d, omega_d = 0.0, 0.0, 0.0, 0.0, 0.0
        if kind < 0:
            x_d, y_d, theta_d = reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2]
            v_d, omega_d = reference_velocity[i, 0], reference_velocity[i, 1]
        state = (pose, velocity, sigma, factor, previous_command, has_previous, time)
        row = governor_period(i, state, h, kind, reference_terms, (x_d, y_d, theta_d, v_d, omega_d), law_gains, terms)  # fmt: skip
        for j in range(7):
            out[i, j] = row[j]
    return out


@kernel
def _planned_join_rows(pose, velocity, sigma, factor, count, steps, h, law_gains, terms, kind, reference_terms, origin):  # fmt: skip
    """:meth:`FeasibleGovernor._planned_join`'s coarse simulation: each candidate row (its pose, velocity,
    clock ``sigma`` and speed factor, all updated in place; ``count`` consecutive rows a robot)
    governed for up to ``steps`` steps of ``h`` [s] from the time ``origin`` [s] along shipped
    reference ``kind``. Returns, per row, the last time [s] it is off the paper's reference, or for
    a candidate that cannot be chosen any more (off it at a time no earlier than the last of a
    candidate before it: the choice is the first of the smallest), that time, where its simulation
    stops."""
    speed, turn_rate, x0, y0, theta0 = reference_terms
    last_bad = np.zeros(len(pose))
    previous_command = np.zeros((len(pose), 2))
    for i in range(len(pose)):  # the candidates are independent: each runs its horizon in turn
        first = i - i % count
        best = math.inf if i == first else last_bad[first:i].min()
        time = origin
        for k in range(steps):
            t = origin + k * h
            x_d, y_d, theta_d, v_d, omega_d = reference_row(kind, sigma[i], speed, turn_rate, x0, y0, theta0)
            x, y, theta, _, _, _, _ = governor_row(i, pose, velocity, sigma, factor, previous_command, k > 0, time, h, x_d, y_d, theta_d, v_d, omega_d, law_gains, terms)  # fmt: skip
            paper_x, paper_y, paper_theta, _, _ = reference_row(kind, t, speed, turn_rate, x0, y0, theta0)
            x_e, y_e, theta_e = kernels.posture_error(x, y, theta, paper_x, paper_y, paper_theta)
            if math.hypot(x_e, y_e) > _ON_REFERENCE or abs(kernels.wrap_angle(theta_e)) > _ON_REFERENCE:
                last_bad[i] = t
                if t >= best:
                    break
            time += h
    return last_bad
