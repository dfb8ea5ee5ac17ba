r"""Feasible cascades: the paper's GFTSMC cascade with the robot's traction limits designed in. Pure NumPy.

The paper's cascade asks for hundreds of N m; the tyres carry about 1.35 N m per wheel. Clipping
the torque afterwards breaks every assumption of the design (the inner loop no longer imposes its
error dynamics, the outer loop's commands are not followed, the backward difference of a jumping
wheel-speed reference asks for infinite acceleration). Here the limits are part of the design:

1. :class:`TractionLimits` derives, from the robot (:class:`~ddmr_mj.core.params.RobotParams`), its motor
   limit :math:`\bar\tau` and the tyres' grip :math:`\mu N R`, what the robot can realise. With
   :math:`\mathbf M` the wheel-space inertia and :math:`\mathbf K^{-1}` the inverse kinematics,
   a body acceleration :math:`(\dot v, \dot\omega)` needs the wheel torques

   .. math:: \tau_{r,l} = A\,\dot v \pm B\,\dot\omega + C_{r,l}(\omega),\qquad
             A = \frac{M_{11}+M_{12}}{R},\quad B = \frac{(M_{11}-M_{12})L}{R},

   so the acceleration budget is the diamond :math:`A|\dot v| + B|\dot\omega| \le \bar\tau - |C|`
   (``max_acceleration`` :math:`=\bar\tau/A`, ``max_yaw_acceleration`` :math:`=\bar\tau/B`). The
   lateral acceleration :math:`|v\omega|` is carried by the driven wheels only (the castor is
   frictionless), :math:`a_{lat} \le \sum_i \mu N_i / m`, and the friction ellipse leaves
   :math:`a_{lat} \le \mu N\,/m\,\sqrt{1-(\bar\tau/\mu N R)^2}` when a wheel also transmits the full motor torque.

2. :class:`FeasibleGovernor` (the feasible-trajectory layer) is a *virtual robot*: a unicycle
   with velocity states :math:`(v_g,\omega_g)` and acceleration inputs, started at the real robot's
   measured state, steered onto the paper's reference by the bounded outer law (3) and an
   acceleration law whose wheel torque (computed through M and C) is kept inside a fraction
   ``governor_share`` of :math:`\bar\tau` and whose :math:`|v_g\omega_g|` is kept inside the lateral
   budget. Its pose, velocity and acceleration are feasible *by construction*; the cascade tracks
   it, errors are measured against the paper's reference and clock.

3. The bounded outer law (:class:`BoundedKinematicGFTSMC`, a saturated Kanayama law with GFTSMC
   sliding functions): with the posture error (12), :math:`\theta_e` wrapped to :math:`(-\pi,\pi]`,
   :math:`\rho = \sqrt{\ell^2 + x_e^2 + y_e^2}` and the bounded sliding function
   :math:`g(s) = (\alpha s + \beta\,\mathrm{sig}(s)^{q/p})/(\alpha+\beta)` on :math:`|s|\le 1`,

   .. math::
       v = v_d\cos\theta_e + V\,g(x_e/\rho), \qquad
       \omega = \omega_d + k\,v_d\,y_e/\rho + W\,g(\sin\theta_e).

   With :math:`\mathcal V = k(\rho-\ell) + 1-\cos\theta_e`,
   :math:`\dot{\mathcal V} = -k V x_e g(x_e/\rho)/\rho - W\sin\theta_e\,g(\sin\theta_e) \le 0` for any
   sign of :math:`\omega_d`, and :math:`|v| \le |v_d| + V`, :math:`|\omega| \le |\omega_d| + k|v_d| + W`.

4. The inner loop (:class:`BoundedWheelSpeedGFTSMC`, :class:`BoundedWheelSpeedSMC`): with
   :math:`e = \omega_{ref} - \omega` and the exact reference acceleration
   :math:`\dot\omega_{ref}` (below),

   .. math::
       \tau = \underbrace{\mathbf M\dot\omega_{ref} + \mathbf C(\omega)}_{\tau_{ff}}
              + \lambda\,\mathbf M\,u(e),\qquad
       u = \alpha e + \beta\,\mathrm{sig}(e)^{q/p}\ \text{(GFTSMC)},\quad
       u = \eta\,\mathrm{sign}(e)\ \text{(SMC)},

   :math:`\lambda\in[0,1]` the largest factor with :math:`|\tau_i| \le \bar\tau` (the feedback
   vector is shortened, its direction kept). There is no integral state, so nothing winds up.

5. The wheel-speed reference is :math:`\mathbf K^{-1}(v_g + \Delta_v, \omega_g + \Delta_\omega)` where
   :math:`(v_g,\omega_g)` is the governor's velocity, whose derivative is its acceleration input
   (known exactly), and :math:`\Delta` is the tracking correction of law (3) about the governor,
   passed through a first-order filter :math:`\dot\Delta_f = (\Delta - \Delta_f)/T_f` whose derivative is
   known exactly and bounded by :math:`2|\Delta|_{max}/T_f`. No backward difference of a jumping
   signal enters the torque.

Baseline (:class:`KanayamaComputedTorque`): Kanayama et al. (1990),
:math:`v = v_d\cos\theta_e + k_x x_e`, :math:`\omega = \omega_d + v_d(k_y y_e + k_\theta\sin\theta_e)`,
with computed torque :math:`\tau = \mathbf M(\dot\omega_{ref} + k_w e) + \mathbf C` clipped at :math:`\bar\tau`.

See ``docs/feasible-cascade.md`` for the argument and the assumptions.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.analytic import coriolis_torque
from ddmr_mj.core.controllers import OuterCommand, posture_error
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.params import RobotParams, apply_2x2
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.stacked import StackedCascade


@kernel
def bounded_sliding(s: float, alpha: float, beta: float, exponent: float) -> float:
    """g(s) = (alpha s + beta sig(s)^exponent)/(alpha + beta) for s clipped to [-1, 1]; |g| <= 1.

    Odd, increasing, s g(s) > 0 for s != 0: the GFTSMC reaching law, normalised so that its
    bound is known. Near zero the fractional power dominates (finite-time character).
    """
    s = kernels.clip(s, -1.0, 1.0)
    return (alpha * s + beta * kernels.sig(s, exponent)) / (alpha + beta)


def _positive(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise DdmrError(f"{name} must be a positive number, got {value!r}")
    return float(value)


@dataclasses.dataclass(frozen=True)
class TractionLimits:
    """What a robot's motors and tyres can realise (SI units).

    Attributes:
        motor_torque: symmetric actuator limit per wheel [N m].
        grip_torque: mu N R per wheel at the measured static normal force [N m] (the smaller wheel's).
        friction: tyre-floor sliding friction coefficient mu [-].
        gravity: [m/s^2].
        lateral_grip_acceleration: min(mu g, sum_i mu N_i / m) [m/s^2]: what the driven wheels carry
            sideways when they transmit no torque.
        lateral_acceleration: lateral_grip_acceleration * sqrt(1 - (motor/grip)^2) [m/s^2]: what is
            left of the friction ellipse when a wheel also transmits the full motor torque.
        torque_per_acceleration: A = (M11 + M12)/R [N m per m/s^2] (both wheels, forward).
        torque_per_yaw_acceleration: B = (M11 - M12) L/R [N m per rad/s^2] (opposite wheels).
        max_acceleration: motor/A [m/s^2], the bound on |dv/dt| alone.
        max_yaw_acceleration: motor/B [rad/s^2], the bound on |domega/dt| alone; together
            A|dv/dt| + B|domega/dt| + |C| <= motor (the combined budget, :meth:`acceleration_scale`).
        max_wheel_speed: [rad/s]; the models' motors are ideal torque sources (no back-EMF), so
            it is inf unless given; max |v| = R max_wheel_speed and max |omega| = R/L max_wheel_speed
            then, and |v omega| <= lateral_acceleration in any case (:meth:`max_yaw_rate`).
    """

    params: RobotParams
    motor_torque: float
    grip_torque: float
    friction: float
    gravity: float
    lateral_grip_acceleration: float
    lateral_acceleration: float
    torque_per_acceleration: float
    torque_per_yaw_acceleration: float
    max_acceleration: float
    max_yaw_acceleration: float
    max_wheel_speed: float = math.inf

    @classmethod
    def from_robot(
        cls,
        params: RobotParams,
        motor_limit: float,
        grip_torque,
        friction: float,
        gravity: float = 9.81,
        max_wheel_speed: float = math.inf,
    ) -> TractionLimits:
        """Limits of any differential drive from its parameters, motor limit [N m], grip mu N R [N m]
        (scalar or one per wheel), friction mu [-] and gravity [m/s^2]."""
        motor = _positive("motor limit", motor_limit)
        grips = np.atleast_1d(np.asarray(grip_torque, dtype=float))
        if grips.size == 0 or not np.all(grips > 0):
            raise DdmrError(f"grip torque must be positive, got {grip_torque!r}")
        mu, g = _positive("friction", friction), _positive("gravity", gravity)
        radius, half_track = params.wheel_radius, params.half_track
        grip = float(np.min(grips))
        if not motor < grip:
            raise DdmrError(
                f"the motor limit {motor:.3g} N m is not below the tyres' grip mu N R = {grip:.3g} N m: a feasible"
                " cascade needs friction to spare for turning; give a lower --torque-limit, or run none (--feasible '')"
            )
        wheel_normal_total = float(np.sum(grips)) / (mu * radius) if grips.size > 1 else 2 * grip / (mu * radius)
        lateral_grip = min(mu * g, mu * wheel_normal_total / params.total_mass)
        lateral = lateral_grip * math.sqrt(max(0.0, 1.0 - (min(motor, grip) / grip) ** 2))
        m = params.wheel_space_inertia
        a_coef = (m[0, 0] + m[0, 1]) / radius
        b_coef = (m[0, 0] - m[0, 1]) * half_track / radius
        return cls(
            params,
            motor,
            grip,
            mu,
            g,
            lateral_grip,
            lateral,
            a_coef,
            b_coef,
            motor / a_coef,
            motor / b_coef,
            float(max_wheel_speed),
        )

    @property
    def max_speed(self) -> float:
        """max |v| [m/s] from the wheel-speed limit (inf for an ideal torque source)."""
        return self.params.wheel_radius * self.max_wheel_speed

    @property
    def max_turn_rate(self) -> float:
        """max |omega| [rad/s] from the wheel-speed limit (inf for an ideal torque source)."""
        return self.params.wheel_radius / self.params.half_track * self.max_wheel_speed

    def max_yaw_rate(self, speed) -> np.ndarray:
        """max |omega| [rad/s] at forward speed ``speed`` [m/s] within the lateral budget."""
        return np.minimum(self.lateral_acceleration / np.maximum(np.abs(speed), 1e-9), self.max_turn_rate)

    def required_torque(self, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Wheel torques [N m], (..., 2), that realise body acceleration (dv [m/s^2], domega [rad/s^2])
        at body velocity (v [m/s], omega [rad/s]) under the model M dw + C(w) = tau."""
        wheel_acc = apply_2x2(self.params.inverse_kinematics, acceleration)
        wheel_speed = apply_2x2(self.params.inverse_kinematics, velocity)
        return apply_2x2(self.params.wheel_space_inertia, wheel_acc) + coriolis_torque(self.params, wheel_speed)

    def acceleration_scale(self, velocity: np.ndarray, acceleration: np.ndarray, budget: float) -> np.ndarray:
        """Largest factor in [0, 1], (batch,), by which ``acceleration`` may be scaled (direction kept)
        so that every wheel's torque stays within ``budget`` [N m]."""
        coriolis = coriolis_torque(self.params, apply_2x2(self.params.inverse_kinematics, velocity))
        inertial = self.required_torque(np.zeros_like(velocity), acceleration)
        return _largest_step(coriolis, inertial, budget)

    def reference_speed_factor(
        self,
        velocity: np.ndarray,
        acceleration: np.ndarray,
        share: float,
        lateral_share: float | None = None,
        cap: float = 1.0,
    ) -> float:
        """Largest time-scaling factor s <= 1 with which a reference of (T, 2) velocities and
        accelerations fits ``share`` of the motor torque and the lateral budget: the reference run at
        s times its speed has velocities s(v, omega) ... along the same path, i.e. v -> s v,
        omega -> s omega, accelerations -> s^2 (dv, domega), lateral acceleration -> s^2 v omega."""
        factors = [cap]
        inertial = np.max(np.abs(self.required_torque(np.zeros_like(velocity), acceleration)))
        coriolis = np.max(np.abs(coriolis_torque(self.params, apply_2x2(self.params.inverse_kinematics, velocity))))
        need = inertial + coriolis  # both scale with s^2
        if need > 0:
            factors.append(math.sqrt(share * self.motor_torque / need))
        lateral = np.max(np.abs(velocity[:, 0] * velocity[:, 1]))
        if lateral > 0:
            lateral_share = share if lateral_share is None else lateral_share
            factors.append(math.sqrt(lateral_share * self.lateral_acceleration / lateral))
        return float(min(factors))


@kernel
def _largest_step_1(base: float, step: float, budget: float) -> float:
    """Largest lambda >= 0 with |base + lambda step| <= budget for one wheel (inf for no step)."""
    if step > 0:
        upper = (budget - base) / step
    elif step < 0:
        upper = (-budget - base) / step
    else:
        upper = kernels.INF
    return kernels.maximum(upper, 0.0)


@kernel
def largest_step(base_r, base_l, step_r, step_l, budget):
    """Largest lambda in [0, 1] with |base_i + lambda step_i| <= budget for both wheels.

    Where |base_i| already exceeds the budget the step is allowed only if it reduces |base_i|.
    """
    upper = kernels.minimum(_largest_step_1(base_r, step_r, budget), _largest_step_1(base_l, step_l, budget))
    return kernels.minimum(1.0, upper)


@kernel
def _largest_steps(base, step, budget):
    out = np.empty(len(base))
    for i in range(len(base)):
        out[i] = largest_step(base[i, 0], base[i, 1], step[i, 0], step[i, 1], budget)
    return out


def _largest_step(base: np.ndarray, step: np.ndarray, budget: float) -> np.ndarray:
    """:func:`largest_step` of every row, (batch,), of (batch, 2) arrays."""
    return _largest_steps(kernels.rows_of(base), kernels.rows_of(step), float(budget))


@kernel
def acceleration_scale_row(v, omega, dv, domega, budget, kinematics, inertia, coefficient):
    """:meth:`TractionLimits.acceleration_scale` for one robot: the largest factor in [0, 1] of the
    body acceleration (dv, domega) whose wheel torque at body velocity (v, omega) fits ``budget``."""
    k00, k01, k10, k11 = kinematics
    m00, m01, m10, m11 = inertia
    speed_r, speed_l = kernels.apply_2x2(k00, k01, k10, k11, v, omega)
    coriolis_r, coriolis_l = kernels.coriolis(speed_r, speed_l, coefficient, False)
    # required_torque at zero velocity, term for term (C(0) adds signed zeros)
    acc_r, acc_l = kernels.apply_2x2(k00, k01, k10, k11, dv, domega)
    zero_r, zero_l = kernels.apply_2x2(k00, k01, k10, k11, 0.0, 0.0)
    c0_r, c0_l = kernels.coriolis(zero_r, zero_l, coefficient, False)
    inertial_r, inertial_l = kernels.apply_2x2(m00, m01, m10, m11, acc_r, acc_l)
    return largest_step(coriolis_r, coriolis_l, inertial_r + c0_r, inertial_l + c0_l, budget)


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


class ReferenceFunction:
    """The paper's reference as a function of its own time sigma [s], for the governor.

    Args:
        sampler: :func:`ddmr_mj.core.references.sample_reference` (or a function with its signature).
        name, speed [m/s], turn_rate [rad/s], start (x [m], y [m], theta [rad]): as its arguments.
        period: (speed, turn_rate) -> the reference's period [s], ``math.inf`` if it never repeats:
            the reference's own (:attr:`ddmr_mj.core.references.Reference.period`), not guessed
            from its name.
    """

    def __init__(self, sampler, name: str, *, speed: float, turn_rate: float, start, period):
        # sampler: ddmr_mj.core.references.sample_reference or any function with its signature, and
        # period: the reference's own (ddmr_mj.core.references.Reference.period), both passed in so
        # that this module depends on nothing but params/analytic/controllers/errors.
        self._sample, self._period = sampler, period
        self.name, self.speed, self.turn_rate = name, float(speed), float(turn_rate)
        self.start = tuple(start)
        self.period = float(period(self.speed, self.turn_rate))
        if not self.period > 0:
            raise DdmrError(f"the period of reference {name!r} must be positive (inf if it never repeats), got {self.period}")
        probe = self.samples(np.linspace(0.0, self.period if math.isfinite(self.period) else 10.0, 4001))
        self.max_speed = float(np.max(np.abs(probe[1][:, 0])))
        self.max_turn_rate = float(np.max(np.abs(probe[1][:, 1])))

    def samples(self, sigma: np.ndarray):
        """(pose (B,3), velocity (B,2), acceleration (B,2)) at reference times sigma (B,) [s].

        The acceleration is the central difference of the velocity over 0.1 ms.
        """
        sigma = np.asarray(sigma, dtype=float)
        h, n = 1e-4, len(sigma)
        # one call for the three sample sets (a reference is sampled element by element)
        both = self._sample(
            self.name, np.concatenate([sigma, sigma + h, sigma - h]), speed=self.speed, turn_rate=self.turn_rate, start=self.start
        )
        velocity = both.velocity
        return both.pose[:n], velocity[:n], (velocity[n : 2 * n] - velocity[2 * n :]) / (2 * h)

    def pose_velocity(self, sigma: np.ndarray):
        """(pose (B,3), velocity (B,2)) at reference times sigma (B,) [s]: :meth:`samples` without the
        acceleration, in one evaluation instead of three."""
        samples = self._sample(self.name, sigma, speed=self.speed, turn_rate=self.turn_rate, start=self.start)
        return samples.pose, samples.velocity

    def scaled(self, limits: TractionLimits, share: float, lateral_share: float) -> ReferenceFunction:
        """This reference at the largest speed factor <= 1 that fits ``share`` of the limits
        (:meth:`TractionLimits.reference_speed_factor`); the factor is ``self.speed_factor``."""
        t = np.linspace(0.0, self.period if math.isfinite(self.period) else 10.0, 4001)
        _, velocity, acceleration = self.samples(t)
        factor = limits.reference_speed_factor(velocity, acceleration, share, lateral_share)
        out = ReferenceFunction(
            self._sample,
            self.name,
            speed=self.speed * factor,
            turn_rate=self.turn_rate * factor,
            start=self.start,
            period=self._period,
        )
        out.speed_factor = factor
        return out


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

    Args:
        limits: :class:`TractionLimits`; reference: :class:`ReferenceFunction`; period: control period [s].
        share: fraction of the motor torque the governor's motion may need [-].
        lateral_share: fraction of the lateral budget it may use [-].
        catch_up: the largest speed factor s_max allowed by design [-]; the limits lower it to what
            ``catch_up_share`` of the torque and ``catch_up_lateral_share`` of the lateral budget allow.
        min_speed_factor: s_min [-].
        catch_up_share: torque share the time-scaled reference may need at s_max (0.9; the virtual
            robot itself stays within ``share``). With ``share`` it gave s_max = 1 on a reference
            scaled to ``share`` (the figure-eight), so a lag could only be worked off by falling back
            a whole period.
        factor_rate: ds/dt bound [1/s]; default 0.5 share tau / (A v_n + B omega_n).
        plan_candidates, plan_period, plan_horizon: join search: at least this many candidates, at
            most T/3 apart over one period (at most 48); a line: ``plan_candidates`` over
            [-T/2, d/v_n + v_n/a_g + T] ahead of the nearest point (d its distance), or ``plan_window``
            (lo, hi) [s]; coarse step min(10 ms, T/100); horizon [s].
        lateral_exponent: a of the law's lateral term (default e/(2-e), e = 3/5).
        approach_angle: far from a line the law approaches it at this angle at v_d = v_n [rad]
            (sets the lateral gain k = W g(sin angle)/v_n when larger than the critically damped one).
        slow_lateral: weight of y_e in the slow-down measure E (0: only x_e and heading slow s down;
            1, the old measure, dead-locks: s -> s_min makes v_d, hence the lateral approach, small).
    """

    def __init__(
        self,
        limits: TractionLimits,
        reference: ReferenceFunction,
        period: float,
        *,
        share=0.7,
        lateral_share=0.9,
        catch_up_lateral_share=0.95,
        catch_up=1.5,
        min_speed_factor=0.25,
        slow_error=None,
        time_scale=None,
        plan_candidates=12,
        plan_period=None,
        plan_horizon=20.0,
        lateral_exponent=None,
        catch_up_share=0.9,
        factor_rate=None,
        plan_window=None,
        approach_angle=math.pi / 3,
        slow_lateral=0.0,
    ):
        """Derive every gain of the governor from the limits, in one place (so no robot is tuned by hand).

        Longer than the project's usual functions for that reason: each line is one derived gain; the
        keyword arguments exist only to study the design (their defaults are the design).
        """
        self.limits, self.reference = limits, reference
        self.period = _positive("period", period)
        self.share, self.lateral_share = share, lateral_share
        a_g = share * limits.max_acceleration
        alpha_g = share * limits.max_yaw_acceleration
        # One time scale from the yaw budget: the bang-bang time to turn by pi/2 and stop (why: the
        # yaw budget is the scarce one; turning is what the large-error transients need).
        t_scale = 2.0 * math.sqrt((math.pi / 2) / alpha_g) if time_scale is None else time_scale
        v_n = max(reference.max_speed, 1e-6)
        self.time_scale = t_scale
        self.velocity_time = t_scale / 4
        turn = 2.0 / t_scale
        speed = min(a_g * t_scale / 2, v_n)
        length = speed * t_scale / 2
        lateral = length * turn**2 / (4 * v_n**2)  # critically damped lateral mode on a line at v_n
        if approach_angle is not None:
            # far from a line (|y_e| >> l) the heading settles where W g(sin theta_e) = k v_d: the
            # approach angle at v_d = v_n
            e0 = 3 / 5
            sa = math.sin(approach_angle)
            lateral = max(lateral, turn * (sa + sa**e0) / 2 / v_n)
        # Lateral exponent a = e/(2 - e) (e = q/p of the heading term): makes the lateral mode near the
        # reference homogeneous of negative degree (finite-time), instead of the algebraically slow
        # ydot ~ -y^(1/e) that a linear lateral term under a fractional heading term gives on a line.
        e = 3 / 5
        a = e / (2 - e) if lateral_exponent is None else lateral_exponent
        self.law = BoundedKinematicGFTSMC(
            speed_gain=speed, turn_gain=turn, lateral_gain=lateral, length=length, lateral_exponent=a
        )
        t = np.linspace(0.0, reference.period if math.isfinite(reference.period) else 10.0, 2001)
        _, vel, acc = reference.samples(t)
        self.catch_up_share = share if catch_up_share is None else catch_up_share
        self.max_speed_factor = min(
            catch_up, limits.reference_speed_factor(vel, acc, self.catch_up_share, catch_up_lateral_share, cap=catch_up)
        )
        self.min_speed_factor = min_speed_factor
        self.phase_scale = t_scale
        self.factor_time = t_scale / 4
        # ds/dt bound: the ds/dt (v_d, omega_d) term of the time-scaled reference's acceleration may
        # take half of the governor's torque share, A v_n dsdt + B omega_n dsdt <= share tau / 2.
        self.factor_rate = (
            0.5
            * share
            * limits.motor_torque
            / (limits.torque_per_acceleration * v_n + limits.torque_per_yaw_acceleration * reference.max_turn_rate)
            if factor_rate is None
            else factor_rate
        )
        self.slow_error = length if slow_error is None else slow_error
        self.slow_lateral = slow_lateral
        # planning step: coarse, but at most T/100 (the small robots' T is 0.28-0.5 s)
        plan_period = min(0.01, t_scale / 100) if plan_period is None else plan_period
        self.plan = (plan_candidates, plan_period, plan_horizon)
        self._kwargs = dict(
            share=share,
            lateral_share=lateral_share,
            catch_up_lateral_share=catch_up_lateral_share,
            catch_up=catch_up,
            min_speed_factor=min_speed_factor,
            slow_error=slow_error,
            time_scale=time_scale,
            plan_candidates=0,
            lateral_exponent=lateral_exponent,
            catch_up_share=catch_up_share,
            factor_rate=factor_rate,
            approach_angle=approach_angle,
            slow_lateral=slow_lateral,
        )
        self.plan_window = plan_window
        self.reset()

    def reset(self) -> None:
        self.pose = None

    def start(self, pose: np.ndarray, velocity: np.ndarray) -> None:
        """Start the virtual robot at the real robot's pose (B,3) and body velocity (B,2)."""
        batch = len(pose)
        self.pose = np.array(pose, dtype=float)
        self.velocity = np.array(velocity, dtype=float)
        self._previous_command, self._has_previous = np.zeros((batch, 2)), False
        self.time = 0.0
        ref = self.reference
        # Join the reference where it is nearest (position, plus heading through l(1 - cos)).
        if math.isfinite(ref.period):
            candidates = np.linspace(0.0, ref.period, 721)[:-1]
        else:
            candidates = np.linspace(-6.0 / max(ref.max_speed, 1e-6), 6.0 / max(ref.max_speed, 1e-6), 1201)
        cp, _, _ = ref.samples(candidates)
        cost = np.hypot(cp[None, :, 0] - self.pose[:, None, 0], cp[None, :, 1] - self.pose[:, None, 1])
        cost += self.slow_error * (1 - np.cos(cp[None, :, 2] - self.pose[:, None, 2]))
        self.sigma = candidates[np.argmin(cost, axis=1)]
        # A robot already moving along the reference keeps its pace: the clock starts at the speed
        # factor its measured speed gives (s_min for a robot at rest).
        _, join_velocity, _ = ref.samples(self.sigma)
        pace = np.abs(self.velocity[:, 0]) / np.maximum(np.abs(join_velocity[:, 0]), 1e-9)
        self.factor = np.clip(pace, self.min_speed_factor, 1.0)
        self.factor_rate_now = np.zeros(batch)
        count, plan_period, horizon = self.plan
        if count > 0:
            self.sigma = self._planned_join(count, plan_period, horizon)

    def _planned_join(self, count, plan_period, horizon):
        """Re-planned approach: the join time sigma_0 whose coarse simulation (period ``plan_period``)
        of this governor reaches the paper's reference soonest; candidates: the nearest point and
        other candidates spread over one period (at most T/3 apart), or for a line over
        [-T/2, d/v_n + v_n/a_g + T] ahead of the nearest point (see the class docstring)."""
        ref, batch = self.reference, len(self.pose)
        t_scale, v_n = self.time_scale, max(ref.max_speed, 1e-6)
        if math.isfinite(ref.period):
            # one period, candidates at most T/3 apart (at most 48)
            count = int(min(48, max(count, math.ceil(3 * ref.period / t_scale))))
            offsets = np.broadcast_to(np.arange(count) / count * ref.period, (batch, count))
        else:
            # a line: the lag lost while approaching must be worked off, and catching up (s > 1) is
            # slower than falling back (s < 1); so join ahead of the nearest point, by up to the time
            # the approach takes: distance / v_n + the time to reach v_n + T (window [-T/2, that]).
            if self.plan_window is not None:
                lo, hi = np.full(batch, self.plan_window[0]), np.full(batch, self.plan_window[1])
            else:
                near, _, _ = ref.samples(self.sigma)
                distance = np.hypot(near[:, 0] - self.pose[:, 0], near[:, 1] - self.pose[:, 1])
                a_g = self.share * self.limits.max_acceleration
                lo = np.full(batch, -0.5 * t_scale)
                hi = distance / v_n + v_n / a_g + t_scale
            offsets = lo[:, None] + (hi - lo)[:, None] * np.arange(count)[None, :] / max(count - 1, 1)
        sigma0 = (self.sigma[:, None] + offsets).ravel()
        trial = FeasibleGovernor(self.limits, ref, plan_period, **self._kwargs)
        trial.start(np.repeat(self.pose, count, axis=0), np.repeat(self.velocity, count, axis=0))
        trial.sigma = sigma0.copy()  # the trial advances its clock in place
        steps = int(round(horizon / plan_period))
        last_bad = np.zeros(batch * count)
        for k in range(steps):
            t = k * plan_period
            pose, _, _ = trial.step()
            paper_pose, _ = ref.pose_velocity(np.full(1, t))
            e = posture_error(pose, np.repeat(paper_pose, len(pose), axis=0))
            bad = (np.hypot(e[:, 0], e[:, 1]) > 2e-3) | (np.abs(wrap_angle(e[:, 2])) > 2e-3)
            last_bad[bad] = t
        best = np.argmin(last_bad.reshape(batch, count), axis=1)
        return sigma0.reshape(batch, count)[np.arange(batch), best]

    def step(self, *_):
        """Advance one period; returns (pose (B,3), velocity (B,2), acceleration (B,2)) before the step."""
        reference_pose, reference_velocity = self.reference.pose_velocity(self.sigma)
        rows = _governor_rows(
            self.pose,
            self.velocity,
            self.sigma,
            self.factor,
            self._previous_command,
            self._has_previous,
            self.time,
            self.period,
            reference_pose,
            reference_velocity,
            self.law.gains,
            self._terms,
        )
        self._has_previous = True
        self.time += self.period
        return rows[:, 0:3], rows[:, 3:5], rows[:, 5:7]

    @functools.cached_property
    def _terms(self) -> tuple:
        """The governor's constants in the order :func:`_governor_rows` reads them (set in __init__, never changed)."""
        limits, ref = self.limits, self.reference
        return (
            float(self.lateral_share),
            float(limits.lateral_acceleration),
            float(limits.max_turn_rate),
            float(self.velocity_time),
            float(self.share * limits.motor_torque),
            kernels.matrix_entries(limits.params.inverse_kinematics),
            kernels.matrix_entries(limits.params.wheel_space_inertia),
            float(limits.params.coriolis_coefficient),
            float(self.slow_lateral),
            float(self.slow_error),
            float(ref.period),
            float(self.min_speed_factor),
            float(self.max_speed_factor),
            float(self.factor_rate),
            float(self.factor_time),
        )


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


@kernel
def _governor_rows(pose, velocity, sigma, factor, previous_command, has_previous, time, h, reference_pose, reference_velocity, law_gains, terms):  # fmt: skip
    """One step of every virtual robot (:meth:`FeasibleGovernor.step`): updates ``pose``, ``velocity``,
    ``sigma``, ``factor`` and ``previous_command`` in place and returns (pose, velocity, acceleration)
    before the step, (B, 7)."""
    (
        lateral_share, lateral_acceleration, max_turn_rate, velocity_time, torque_budget, kinematics, inertia,
        coefficient, slow_lateral, slow_error, period, s_min, s_max, factor_rate, factor_time,
    ) = terms  # fmt: skip
    out = np.empty((len(pose), 7))
    for i in range(len(pose)):
        s = factor[i]
        v, omega, x_e, y_e, theta_e, _, _ = bounded_outer_row(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2],
            s * reference_velocity[i, 0], s * reference_velocity[i, 1], law_gains,
        )  # fmt: skip
        # the lateral budget: |v_g omega_c| <= lateral_share a_lat (TractionLimits.max_yaw_rate)
        max_yaw_rate = kernels.minimum(lateral_acceleration / kernels.maximum(abs(velocity[i, 0]), 1e-9), max_turn_rate)
        limit = lateral_share * max_yaw_rate
        omega = kernels.clip(omega, -limit, limit)
        rate_v, rate_omega = 0.0, 0.0
        if has_previous:
            rate_v, rate_omega = (v - previous_command[i, 0]) / h, (omega - previous_command[i, 1]) / h
        previous_command[i, 0], previous_command[i, 1] = v, omega
        dv = rate_v + (v - velocity[i, 0]) / velocity_time
        domega = rate_omega + (omega - velocity[i, 1]) / velocity_time
        scale = acceleration_scale_row(velocity[i, 0], velocity[i, 1], dv, domega, torque_budget, kinematics, inertia, coefficient)  # fmt: skip
        dv, domega = dv * scale, domega * scale
        out[i, 0], out[i, 1], out[i, 2] = pose[i, 0], pose[i, 1], pose[i, 2]
        out[i, 3], out[i, 4], out[i, 5], out[i, 6] = velocity[i, 0], velocity[i, 1], dv, domega
        # speed factor and governor clock
        size = math.hypot(x_e, slow_lateral * y_e) + slow_error * (1 - math.cos(theta_e))
        target = _phase_target(time - sigma[i], size, period, s_min, s_max, factor_rate, factor_time, slow_error)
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
    return out


@kernel
def bounded_inner_row(right, left, reference_r, reference_l, acceleration_r, acceleration_l, inertia, coefficient, limit, law, alpha, beta, exponent, eta):  # fmt: skip
    """:class:`BoundedWheelSpeedGFTSMC` (``law`` 0) or :class:`BoundedWheelSpeedSMC` (``law`` 1) for one robot."""
    m00, m01, m10, m11 = inertia
    error_r, error_l = reference_r - right, reference_l - left
    inertial_r, inertial_l = kernels.apply_2x2(m00, m01, m10, m11, acceleration_r, acceleration_l)
    coriolis_r, coriolis_l = kernels.coriolis(right, left, coefficient, False)
    ff_r = kernels.clip(inertial_r + coriolis_r, -limit, limit)
    ff_l = kernels.clip(inertial_l + coriolis_l, -limit, limit)
    if law == 0:
        u_r = alpha * error_r + beta * kernels.sig(error_r, exponent)
        u_l = alpha * error_l + beta * kernels.sig(error_l, exponent)
    else:
        u_r, u_l = eta * kernels.sign(error_r), eta * kernels.sign(error_l)
    fb_r, fb_l = kernels.apply_2x2(m00, m01, m10, m11, u_r, u_l)
    lam = largest_step(ff_r, ff_l, fb_r, fb_l, limit)
    return kernels.clip(ff_r + lam * fb_r, -limit, limit), kernels.clip(ff_l + lam * fb_l, -limit, limit)


@kernel
def _bounded_inner_rows(speeds, references, accelerations, inertia, coefficient, limit, laws, gains):
    """Each row's bounded inner law ``laws[i]`` (0 GFTSMC, 1 SMC) with its ``gains[i]`` (alpha, beta, exponent, eta)."""
    out = np.empty((len(speeds), 2))
    for i in range(len(speeds)):
        alpha, beta, exponent, eta = gains[i, 0], gains[i, 1], gains[i, 2], gains[i, 3]
        out[i, 0], out[i, 1] = bounded_inner_row(
            speeds[i, 0], speeds[i, 1], references[i, 0], references[i, 1], accelerations[i, 0], accelerations[i, 1],
            inertia, coefficient, limit, laws[i], alpha, beta, exponent, eta,
        )  # fmt: skip
    return out


class BoundedWheelSpeedGFTSMC:
    """Inner wheel-speed GFTSMC within the torque limit by design.

    tau = tau_ff + lambda M u(e), tau_ff = M dw_ref + C(w), u = alpha e + beta sig(e)^(q/p) [rad/s^2],
    lambda in [0, 1] the largest with |tau_i| <= limit (the feedback vector is shortened, its
    direction kept; tau_ff is itself clipped if it ever exceeds the limit). No integral state.

    Args:
        params: the robot; limit: motor torque limit [N m]; period: control period [s].
        alpha: [1/s], default 1/(20 period) (50/s at 1 ms: the paper's inner alpha);
        beta: [(rad/s)^(1-q/p)/s]; p, q: odd integers, p > q.
    """

    name = "gftsmc"
    law_index = 0  # bounded_inner_row's switch

    def __init__(self, params: RobotParams, limit: float, period: float, *, alpha=None, beta=2.0, p=5, q=3):
        self.params, self.limit = params, _positive("torque limit", limit)
        self.alpha = 1.0 / (20 * period) if alpha is None else _positive("alpha", alpha)
        self.beta, self.exponent = _positive("beta", beta), q / p
        self.eta = self.limit / np.max(np.abs(params.wheel_space_inertia).sum(axis=1))
        self.gains = (float(self.alpha), float(self.beta), float(self.exponent), float(self.eta))
        self.model_terms = (kernels.matrix_entries(params.wheel_space_inertia), float(params.coriolis_coefficient))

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


def _inner_law_rows(laws, batch: int) -> tuple[np.ndarray, np.ndarray]:
    """(law index (batch,), gains (batch, 4)) of bounded inner ``laws``, each on its equal block of rows."""
    rows = batch // len(laws)
    if rows * len(laws) != batch:
        raise DdmrError(f"{len(laws)} inner laws need equal blocks of rows, got {batch} rows")
    indices = np.repeat(np.array([law.law_index for law in laws], dtype=np.int64), rows)
    return indices, np.repeat(np.array([law.gains for law in laws]), rows, axis=0)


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

    def __call__(self, pose, wheel_speeds, reference_pose, reference_velocity):
        if self._previous is None:
            self._previous = np.zeros((len(pose), 2))
        rows = _kanayama_rows(
            kernels.rows_of(pose),
            kernels.rows_of(wheel_speeds),
            kernels.rows_of(reference_pose),
            kernels.rows_of(reference_velocity),
            self._previous,
            self._has_previous,
            self.gains,
            *self._model_terms,
        )
        self._has_previous = True
        return rows[:, 0:2], OuterCommand(rows[:, 2:4], rows[:, 6:9], rows[:, 9:11]), rows[:, 4:6]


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


# The bounded inner laws of FeasibleCascade by name.
BOUNDED_INNER_LAWS = Registry("bounded inner law", {"gftsmc": BoundedWheelSpeedGFTSMC, "smc": BoundedWheelSpeedSMC})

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
