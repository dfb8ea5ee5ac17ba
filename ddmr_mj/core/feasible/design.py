"""The governor's design: its settings, and every gain derived from them and the robot's limits.

:class:`GovernorSettings` holds what a study may change (its defaults are the design);
:func:`governor_gains` derives the rest in one place, so that no robot is tuned by hand.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible.laws import BoundedKinematicGFTSMC
from ddmr_mj.core.schema import setting

if TYPE_CHECKING:
    from ddmr_mj.core.feasible.limits import TractionLimits
    from ddmr_mj.core.feasible.reference import ReferenceFunction

_HEADING_EXPONENT = 3 / 5  # e = q/p of the bounded law's heading term
# The governor's far field, in turning radii of the reference: the virtual robot pursues the point of
# its time-scaled reference beyond FAR of it and follows the posture law within NEAR, blended in
# between (``_far_field``). Chosen on the TurtleBot's virtual robot from the paper's starts at 50 Hz,
# by the first time after which it holds 2 cm and 0.02 rad (one step a period; docs/feasible-cascade.md):
# (NEAR, FAR) from (0.1, 0.5) to (0.5, 1.5): 15.9-18.0 s; (1, 2), (1, 3), (2, 4): not both starts in 20 s.
_FAR_FIELD = (0.25, 1.0)


@dataclasses.dataclass(frozen=True)
class GovernorSettings:
    """The settings of :class:`~ddmr_mj.core.feasible.governor.FeasibleGovernor` (None: derived).

    Attributes:
        share: fraction of the motor torque the governor's motion may need [-].
        lateral_share: fraction of the lateral budget it may use [-].
        catch_up_lateral_share: fraction of the lateral budget the time-scaled reference may need
            at s_max [-].
        catch_up: the largest speed factor s_max allowed by design [-]; the limits lower it to what
            ``catch_up_share`` of the torque and ``catch_up_lateral_share`` of the lateral budget allow.
        min_speed_factor: s_min [-].
        slow_error: E_0 of the slow-down factor exp(-E/E_0) [m]; default the law's length l.
        time_scale: T [s]; default the bang-bang time to turn by pi/2 and stop on the yaw budget.
        plan_candidates, plan_period, plan_horizon: join search: at least this many candidates, at
            most T/3 apart over one period (at most 48); a line: ``plan_candidates`` over
            [-T/2, d/v_n + v_n/a_g + T] ahead of the nearest point (d its distance), or ``plan_window``
            (lo, hi) [s]; coarse step [s], default min(10 ms, T/100), which with a top speed also
            bounds the governor's own step (its substeps); horizon [s]. No candidates: join at the
            nearest point.
        lateral_exponent: a of the law's lateral term [-] (default e/(2-e), e = 3/5).
        catch_up_share: torque share the time-scaled reference may need at s_max (0.9; the virtual
            robot itself stays within ``share``). With ``share`` it gave s_max = 1 on a reference
            scaled to ``share`` (the figure-eight), so a lag could only be worked off by falling back
            a whole period. Where the wheels have a top speed, also the share of it the approach
            may take (:func:`_approach_cap`) and the virtual robot's wheels may need.
        factor_rate: ds/dt bound [1/s]; default 0.5 share tau / (A v_n + B omega_n).
        approach_angle: far from a line the law approaches it at this angle at v_d = v_n [rad]
            (sets the lateral gain k = W g(sin angle)/v_n when larger than the critically damped
            one); None: the critically damped gain.
        slow_lateral: weight of y_e in the slow-down measure E (0: only x_e and heading slow s down;
            1, the old measure, dead-locks: s -> s_min makes v_d, hence the lateral approach, small).
    """

    share: float = setting(0.7, "fraction of the motor torque the governor's motion may need [-]")
    lateral_share: float = setting(0.9, "fraction of the lateral budget the governor may use [-]")
    catch_up_lateral_share: float = setting(0.95, "lateral budget share the time-scaled reference may need at s_max")
    catch_up: float = setting(1.5, "largest speed factor s_max by design [-] (the limits may lower it)")
    min_speed_factor: float = setting(0.25, "smallest speed factor s_min [-]")
    slow_error: float | None = setting(None, "E_0 of the slow-down exp(-E/E_0) [m]; none: the law's length")
    time_scale: float | None = setting(None, "T [s]; none: the bang-bang time to turn by pi/2 on the yaw budget")
    plan_candidates: int = setting(12, "join candidates (at least; 0: join at the nearest point)")
    plan_period: float | None = setting(
        None,
        "coarse step of the join search [s], and with a top speed the governor's own at most; none: min(10 ms, T/100)",
    )
    plan_horizon: float = setting(20.0, "horizon of the join search [s]")
    plan_window: tuple[float, float] | None = setting(None, "LO,HI [s]: a line's join window; none: derived")
    lateral_exponent: float | None = setting(None, "a of the lateral term [-]; none: e/(2-e), e = 3/5")
    catch_up_share: float = setting(0.9, "torque share the time-scaled reference may need at s_max [-]")
    factor_rate: float | None = setting(None, "ds/dt bound [1/s]; none: 0.5 share tau / (A v_n + B omega_n)")
    approach_angle: float | None = setting(math.pi / 3, "angle of approach to a line far from it [rad]")
    slow_lateral: float = setting(0.0, "weight of y_e in the slow-down measure E [-]")

    def __post_init__(self):
        for name in ("share", "lateral_share", "catch_up_lateral_share", "catch_up_share"):
            if not 0 < getattr(self, name) <= 1:
                raise DdmrError(f"governor {name.replace('_', ' ')} must be in (0, 1], got {getattr(self, name)}")
        if not 0 < self.min_speed_factor <= 1 <= self.catch_up:
            raise DdmrError(
                f"governor speed factors need 0 < min speed factor <= 1 <= catch up, got {self.min_speed_factor} "
                f"and {self.catch_up}"
            )
        for name in ("slow_error", "time_scale", "plan_period", "plan_horizon", "lateral_exponent", "factor_rate"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise DdmrError(f"governor {name.replace('_', ' ')} must be positive, got {value}")
        if self.plan_candidates < 0:
            raise DdmrError(f"governor plan candidates must be 0 or more, got {self.plan_candidates}")
        if self.plan_window is not None and not self.plan_window[0] < self.plan_window[1]:
            raise DdmrError(f"governor plan window must be LO,HI with LO < HI, got {self.plan_window}")
        if self.slow_lateral < 0:
            raise DdmrError(f"governor slow lateral must be 0 or more, got {self.slow_lateral}")


@dataclasses.dataclass(frozen=True)
class BoundedLawSettings:
    """The gains of the feasible cascade's bounded laws about the governor (None: derived).

    The outer law's bounds V, W and k come from the torque the governor leaves over one tracking
    time (:class:`~ddmr_mj.core.feasible.cascade.FeasibleCascade`); these shape it and the inner laws.

    Attributes:
        outer_alpha, outer_beta, outer_p, outer_q: the shape of the bounded GFTSMC function g of the
            outer law (:class:`~ddmr_mj.core.feasible.laws.BoundedKinematicGFTSMC`) [-].
        inner_alpha: [1/s] of the bounded inner GFTSMC; None: 1/(20 period) (50/s at 1 ms, the paper's).
        inner_beta, inner_p, inner_q: its fractional term [(rad/s)^(1-q/p)/s] and exponent q/p.
        filter_time: T_f of the outer correction's filter [s]; None: 20 periods.
        tracking_time: time scale of the outer correction [s]; None: 20 filter times.

    The defaults of filter_time, tracking_time and inner_alpha are made for a controller at the
    physics step; a loop of its own takes them from :meth:`for_loop`.
    """

    outer_alpha: float = setting(1.0, "alpha of the bounded outer law's sliding function g [-]")
    outer_beta: float = setting(1.0, "beta of the bounded outer law's sliding function g [-]")
    outer_p: int = setting(5, "p of g (odd, > q)")
    outer_q: int = setting(3, "q of g (odd); the exponent is q/p")
    inner_alpha: float | None = setting(
        None, "alpha of the bounded inner GFTSMC [1/s]; none: 1/(20 period), or a loop as built's own"
    )
    inner_beta: float = setting(2.0, "beta of the bounded inner GFTSMC")
    inner_p: int = setting(5, "p of the bounded inner GFTSMC (odd, > q)")
    inner_q: int = setting(3, "q of the bounded inner GFTSMC (odd)")
    filter_time: float | None = setting(
        None, "T_f of the outer correction's filter [s]; none: 20 periods, or a loop as built's own"
    )
    tracking_time: float | None = setting(None, "time scale of the outer correction [s]; none: 20 filter times")

    def __post_init__(self):
        for name in ("outer_alpha", "outer_beta", "inner_alpha", "inner_beta", "filter_time", "tracking_time"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise DdmrError(f"bounded {name.replace('_', ' ')} must be a positive number, got {value}")
        for side in ("outer", "inner"):
            p, q = getattr(self, f"{side}_p"), getattr(self, f"{side}_q")
            if not (p > q > 0 and p % 2 and q % 2):
                raise DdmrError(f"bounded {side} p, q must be positive odd integers with p > q, got p={p}, q={q}")

    def for_loop(self, timestep: float, period: float, delay: float) -> BoundedLawSettings:
        """These settings for a controller that runs every ``period`` [s], ``delay`` [s] late, on a
        plant whose physics step is ``timestep`` [s]; what is set stays as set.

        The defaults are made for a controller at the physics step, and they scale with its period:
        run every 20 ms, the correction's filter would take 0.4 s and its tracking time 8 s (its
        bounds, the torque to spare over that time, 20 times those at 1 ms: a heading loop of
        gain ~100/s behind a 0.4 s filter, which a loop 40 ms late sets oscillating), and the inner
        gain would be 2.5/s. For a loop of its own the plant's time scales set them instead:
        T_f = max(20 timestep, 2 period) (the physics step's, and long enough for the correction's
        update at the control period to stay monotone), the tracking time 20 T_f as before, and the
        inner alpha = min(1/(20 timestep), 1/(2 lag)) with lag = period + delay (half a period of
        hold, half a period of the encoders' count difference, and the delay): alpha lag <= 1/2,
        about a third of the delayed loop's stability limit pi/2. At the physics step without a delay these
        are the defaults themselves."""
        for name, value in (("physics step", timestep), ("control period", period)):
            if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                raise DdmrError(f"the bounded laws' {name} must be a positive number of seconds, got {value!r}")
        if period < timestep:
            raise DdmrError(f"the control period {period:g} s is shorter than the physics step {timestep:g} s")
        if not (isinstance(delay, (int, float)) and 0 <= delay < math.inf):
            raise DdmrError(f"the bounded laws' delay must be a finite number of seconds >= 0, got {delay!r}")
        filter_time = max(20 * timestep, 2 * period) if self.filter_time is None else self.filter_time
        alpha = min(1.0 / (20 * timestep), 1.0 / (2 * (period + delay)))
        return dataclasses.replace(
            self,
            filter_time=filter_time,
            tracking_time=20 * filter_time if self.tracking_time is None else self.tracking_time,
            inner_alpha=alpha if self.inner_alpha is None else self.inner_alpha,
        )


@dataclasses.dataclass(frozen=True)
class GovernorGains:
    """What :func:`governor_gains` derives: the governor's constants.

    Attributes:
        law: the bounded outer law that steers the virtual robot.
        time_scale: T [s]; velocity_time: T_v [s]; factor_time: T_s [s]; phase_scale: phi_0 [s].
        min_speed_factor, max_speed_factor: s_min, s_max [-]; factor_rate: ds/dt bound [1/s].
        slow_error: E_0 [m]; plan_period: the join search's coarse step [s].
        far_field: (near, far) [m] of the pursuit far from the reference (:func:`_far_field`).
        wheel_budget: (speed [m/s], turn rate [rad/s]) of a wheel at ``catch_up_share`` of its top
            speed: the virtual robot keeps |v|/speed + |omega|/turn rate <= 1 (inf: no top speed).
    """

    law: BoundedKinematicGFTSMC
    time_scale: float
    velocity_time: float
    factor_time: float
    phase_scale: float
    min_speed_factor: float
    max_speed_factor: float
    factor_rate: float
    slow_error: float
    plan_period: float
    far_field: tuple[float, float]
    wheel_budget: tuple[float, float]


def governor_gains(limits: TractionLimits, reference: ReferenceFunction, settings: GovernorSettings) -> GovernorGains:
    """Every gain of the governor from the robot's limits, the reference and ``settings``."""
    a_g = settings.share * limits.max_acceleration
    alpha_g = settings.share * limits.max_yaw_acceleration
    # One time scale from the yaw budget: the bang-bang time to turn by pi/2 and stop (why: the
    # yaw budget is the scarce one; turning is what the large-error transients need).
    t_scale = 2.0 * math.sqrt((math.pi / 2) / alpha_g) if settings.time_scale is None else settings.time_scale
    v_n = max(reference.max_speed, 1e-6)
    law = _bounded_law(t_scale, a_g, v_n, _approach_cap(limits, v_n, settings), settings)
    t = np.linspace(0.0, reference.period if math.isfinite(reference.period) else 10.0, 2001)
    _, velocity, acceleration = reference.samples(t)
    catch_up = settings.catch_up
    reachable = limits.reference_speed_factor(
        velocity, acceleration, settings.catch_up_share, settings.catch_up_lateral_share, cap=catch_up
    )
    factor_rate = settings.factor_rate
    if factor_rate is None:
        # ds/dt bound: the ds/dt (v_d, omega_d) term of the time-scaled reference's acceleration may
        # take half of the governor's torque share, A v_n dsdt + B omega_n dsdt <= share tau / 2.
        torque_per_rate = (
            limits.torque_per_acceleration * v_n + limits.torque_per_yaw_acceleration * reference.max_turn_rate
        )
        factor_rate = 0.5 * settings.share * limits.motor_torque / torque_per_rate
    return GovernorGains(
        law=law,
        time_scale=t_scale,
        velocity_time=t_scale / 4,
        factor_time=t_scale / 4,
        phase_scale=t_scale,
        min_speed_factor=settings.min_speed_factor,
        max_speed_factor=min(catch_up, reachable),
        factor_rate=factor_rate,
        slow_error=law.length if settings.slow_error is None else settings.slow_error,
        # planning step: coarse, but at most T/100 (the small robots' T is 0.28-0.5 s)
        plan_period=min(0.01, t_scale / 100) if settings.plan_period is None else settings.plan_period,
        far_field=_far_field(limits, reference, law.length),
        # the wheels' top speed, as chassis speed and turn rate at catch_up_share of it (inf: none)
        wheel_budget=(settings.catch_up_share * limits.max_speed, settings.catch_up_share * limits.max_turn_rate),
    )


def _far_field(limits: TractionLimits, reference: ReferenceFunction, length: float) -> tuple[float, float]:
    """(near [m], far [m]) of the governor's far field: :data:`_FAR_FIELD` times the reference's
    turning radius v_n/omega_n, but no nearer than the posture law's length ``length`` [m] and 4 of
    it: within a few lengths the law is not saturated and steers onto a circle of its own size
    (the paper's robot: l = 1.15 m on a 1 m circle; pursuing a point 1 m away, its start with a
    2.1 rad heading error ended 1.1 m off where the posture law converges in 11.6 s).

    Off (near = far = inf) for a reference that does not turn (a line: the posture law's approach
    angle is made for it) and without a top speed (an ideal torque source has no speed to pursue
    at; the ideal loop's governor is the posture law everywhere, as it was)."""
    if not reference.max_turn_rate > 0 or not math.isfinite(limits.max_speed):
        return math.inf, math.inf
    radius = max(reference.max_speed, 1e-6) / reference.max_turn_rate
    return max(_FAR_FIELD[0] * radius, length), max(_FAR_FIELD[1] * radius, 4 * length)


def _approach_cap(limits: TractionLimits, v_n: float, settings: GovernorSettings) -> float:
    """The largest longitudinal correction V [m/s] of the virtual robot's law.

    Far from the reference the speed factor sits at s_min and the virtual robot approaches at up to
    s_min v_n + V. Where the wheels have a top speed (a DC motor's corner, up to which it gives the
    full torque limit) that approach may take ``catch_up_share`` of it, as the time-scaled reference
    may at s_max; V is never below v_n. Without one (an ideal torque source) the design knows no
    speed to be realisable but the reference's own, v_n. The cap is on the chassis's speed, not
    on the wheels': a turn at the law's W on top of it may ask the outer wheel for more than its
    top speed, as it may at v_n.
    """
    if not math.isfinite(limits.max_speed):
        return v_n
    return max(v_n, settings.catch_up_share * limits.max_speed - settings.min_speed_factor * v_n)


def _bounded_law(
    t_scale: float, a_g: float, v_n: float, cap: float, settings: GovernorSettings
) -> BoundedKinematicGFTSMC:
    """The virtual robot's law: turn rate 2/T, speed a_g T/2 (at most ``cap``, :func:`_approach_cap`),
    critically damped on a line."""
    turn = 2.0 / t_scale
    speed = min(a_g * t_scale / 2, cap)
    length = speed * t_scale / 2
    lateral = length * turn**2 / (4 * v_n**2)  # critically damped lateral mode on a line at v_n
    if settings.approach_angle is not None:
        # far from a line (|y_e| >> l) the heading settles where W g(sin theta_e) = k v_d: the
        # approach angle at v_d = v_n
        e0 = _HEADING_EXPONENT
        sa = math.sin(settings.approach_angle)
        lateral = max(lateral, turn * (sa + sa**e0) / 2 / v_n)
    # Lateral exponent a = e/(2 - e) (e = q/p of the heading term): makes the lateral mode near the
    # reference homogeneous of negative degree (finite-time), instead of the algebraically slow
    # ydot ~ -y^(1/e) that a linear lateral term under a fractional heading term gives on a line.
    e = _HEADING_EXPONENT
    a = e / (2 - e) if settings.lateral_exponent is None else settings.lateral_exponent
    return BoundedKinematicGFTSMC(
        speed_gain=speed, turn_gain=turn, lateral_gain=lateral, length=length, lateral_exponent=a
    )
