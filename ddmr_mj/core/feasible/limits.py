"""What a robot's motors and tyres can realise (:class:`TractionLimits`), and the largest step within a torque budget. Pure NumPy and compiled row kernels."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.analytic import coriolis_torque
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.params import RobotParams, apply_2x2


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
            then, and |v omega| <= lateral_acceleration in any case (:meth:`max_yaw_rate`). With a DC
            motor: its operating corner, up to which it gives ``motor_torque``.
        no_load_wheel_speed: [rad/s] a DC motor's no-load speed at the wheel, where its torque
            (falling linearly from ``motor_torque`` at the corner) is 0; inf for a torque source.
        wheel_speed_margin: [rad/s] how far the true wheel speed may lie above or below the
            controller's measurement of it: one encoder count per control period, the resolution
            of a speed taken as the count difference over the period (0 where it reads the truth).
            The bounded inner laws keep their torque within the motor's envelope that much
            faster and slower, at most :attr:`envelope_margin`.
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
    no_load_wheel_speed: float = math.inf
    wheel_speed_margin: float = 0.0

    @classmethod
    def from_robot(
        cls,
        params: RobotParams,
        motor_limit: float,
        grip_torque,
        friction: float,
        gravity: float = 9.81,
        max_wheel_speed: float = math.inf,
        no_load_wheel_speed: float = math.inf,
        wheel_speed_margin: float = 0.0,
    ) -> TractionLimits:
        """Limits of any differential drive from its parameters, motor limit [N m], grip mu N R [N m]
        (scalar or one per wheel), friction mu [-] and gravity [m/s^2]."""
        motor = _positive("motor limit", motor_limit)
        if math.isfinite(no_load_wheel_speed) and not no_load_wheel_speed > max_wheel_speed:
            raise DdmrError(
                f"the no-load wheel speed {no_load_wheel_speed:g} rad/s must be above the top speed"
                f" {max_wheel_speed:g} rad/s it falls from"
            )
        if isinstance(wheel_speed_margin, bool) or not (
            isinstance(wheel_speed_margin, (int, float)) and 0 <= wheel_speed_margin < math.inf
        ):
            raise DdmrError(f"the wheel-speed margin must be a finite number of rad/s >= 0, got {wheel_speed_margin!r}")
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
            float(no_load_wheel_speed),
            float(wheel_speed_margin),
        )

    @property
    def envelope_margin(self) -> float:
        """The margin [rad/s] the bounded inner laws take on the measured speed and the reference:
        the measurement's resolution (:attr:`wheel_speed_margin`), at most half the envelope's
        fall from the corner to no-load, so that at the planned top speed the law keeps at least
        half its limit. A coarser measurement (the TurtleBot at 256 counts and 50 Hz: 1.23 rad/s against a fall of
        0.50) would leave its wheels short of the speeds the governor plans; there the margin no
        longer covers the whole resolution (0 for a torque source)."""
        if math.isinf(self.no_load_wheel_speed):
            return 0.0
        return min(self.wheel_speed_margin, 0.5 * (self.no_load_wheel_speed - self.max_wheel_speed))

    @property
    def max_speed(self) -> float:
        """max |v| [m/s] from the wheel-speed limit (inf for an ideal torque source)."""
        return self.params.wheel_radius * self.max_wheel_speed

    @property
    def max_turn_rate(self) -> float:
        """max |omega| [rad/s] from the wheel-speed limit (inf for an ideal torque source)."""
        return self.params.wheel_radius / self.params.half_track * self.max_wheel_speed

    def max_yaw_rate(self, speed) -> np.ndarray:
        """max |omega| [rad/s] at forward speed ``speed`` [m/s] within the lateral budget (:func:`max_yaw_rate`)."""
        speeds = np.asarray(speed, dtype=float)
        rates = _max_yaw_rates(speeds.ravel(), float(self.lateral_acceleration), float(self.max_turn_rate))
        return rates.reshape(speeds.shape)

    def required_torque(self, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Wheel torques [N m], (..., 2), that realise body acceleration (dv [m/s^2], domega [rad/s^2])
        at body velocity (v [m/s], omega [rad/s]) under the model M dw + C(w) = tau."""
        wheel_acc = apply_2x2(self.params.inverse_kinematics, acceleration)
        wheel_speed = apply_2x2(self.params.inverse_kinematics, velocity)
        return apply_2x2(self.params.wheel_space_inertia, wheel_acc) + coriolis_torque(self.params, wheel_speed)

    def acceleration_scale(self, velocity: np.ndarray, acceleration: np.ndarray, budget: float) -> np.ndarray:
        """Largest factor in [0, 1], (batch,), by which ``acceleration`` may be scaled (direction kept)
        so that every wheel's torque stays within ``budget`` [N m] (:func:`acceleration_scale_row`)."""
        return _acceleration_scales(
            kernels.rows_of(velocity),
            kernels.rows_of(acceleration),
            float(budget),
            kernels.matrix_entries(self.params.inverse_kinematics),
            kernels.matrix_entries(self.params.wheel_space_inertia),
            float(self.params.coriolis_coefficient),
        )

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
        omega -> s omega, accelerations -> s^2 (dv, domega), lateral acceleration -> s^2 v omega; and
        where the wheels have a top speed (a DC motor's corner), ``share`` of it."""
        factors = [cap]
        inertial = np.max(np.abs(self.required_torque(np.zeros_like(velocity), acceleration)))
        coriolis = np.max(np.abs(coriolis_torque(self.params, apply_2x2(self.params.inverse_kinematics, velocity))))
        need = inertial + coriolis  # both scale with s^2
        if need > 0:
            factors.append(math.sqrt(share * self.motor_torque / need))
        if math.isfinite(self.max_wheel_speed):  # a motor whose torque falls with speed: its corner speed
            wheel_speed = np.max(np.abs(apply_2x2(self.params.inverse_kinematics, velocity)))
            if wheel_speed > 0:
                factors.append(share * self.max_wheel_speed / wheel_speed)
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
def max_yaw_rate(speed, lateral_acceleration, max_turn_rate):
    """max |omega| [rad/s] at forward speed ``speed`` [m/s] within the lateral acceleration
    [m/s^2] and the turn-rate limit [rad/s] (:meth:`TractionLimits.max_yaw_rate`)."""
    return kernels.minimum(lateral_acceleration / kernels.maximum(abs(speed), 1e-9), max_turn_rate)


@kernel
def _max_yaw_rates(speeds, lateral_acceleration, max_turn_rate):
    out = np.empty(len(speeds))
    for i in range(len(speeds)):
        out[i] = max_yaw_rate(speeds[i], lateral_acceleration, max_turn_rate)
    return out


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


@kernel
def _acceleration_scales(velocity, acceleration, budget, kinematics, inertia, coefficient):
    out = np.empty(len(velocity))
    for i in range(len(velocity)):
        out[i] = acceleration_scale_row(
            velocity[i, 0],
            velocity[i, 1],
            acceleration[i, 0],
            acceleration[i, 1],
            budget,
            kinematics,
            inertia,
            coefficient,
        )
    return out
