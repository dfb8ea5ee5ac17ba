r"""A brushed DC motor on each wheel, quasi-static, as MuJoCo's ``dcmotor`` actuator models it. Pure NumPy.

With armature resistance :math:`R` [ohm], motor constant :math:`K` [N m/A = V s/rad] (torque and
back-EMF constant alike, SI), gear ratio :math:`g` and the current's dynamics neglected
(quasi-static, MuJoCo's ``dcmotor`` without ``inductance``), a voltage :math:`V` on a wheel turning
at :math:`\omega` gives the wheel joint the torque

.. math:: \tau = g\,\mathrm{clip}\!\left(\frac{K}{R}\,(V - K g\,\omega),\ \pm\tau_{sat}\right)
          = \frac{gK}{R}\,V - \frac{g^2K^2}{R}\,\omega \quad (\text{unsaturated}),

a torque source :math:`(gK/R)V` and a viscous back-EMF damping :math:`b_m = g^2K^2/R` on the wheel
(the analytic plant adds it to the joint's damping and integrates it implicitly, as MuJoCo's
``implicitfast`` does while the motor is within its saturation; saturated, and under MuJoCo's
``Euler`` integrator, MuJoCo takes the motor's force explicitly, which the matched plant does not
follow: a few hundredths of a percent of path in the validation's Euler row). The supply bounds :math:`|V| \le V_{max}` (the actuator's ``ctrlrange``), and
:math:`\tau_{sat}` (MuJoCo's ``saturation``, at the motor shaft) a current limit
:math:`I_{max} = \tau_{sat}/K`. A datasheet gives a motor as its nominal voltage, stall torque and
no-load speed (MuJoCo's ``nominal``): :math:`K = V/\omega_0`, :math:`R = K V/\tau_{stall}`.

A torque command becomes a voltage with back-EMF compensation, :math:`V = R\tau/(gK) + Kg\omega`,
within the supply: the torque the motor can give at a speed is the envelope
:math:`[\tau(-V_{max}, \omega), \tau(V_{max}, \omega)]`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.errors import DdmrError


@dataclasses.dataclass(frozen=True)
class DCMotor:
    """One wheel's DC motor and gearbox (both wheels take the same).

    Attributes:
        resistance: armature resistance R [ohm].
        motor_constant: K [N m/A], at the motor shaft.
        gear: ratio g of motor to wheel speed [-].
        supply_voltage: V_max [V], the most the driver applies either way.
        torque_saturation: the most torque at the motor shaft [N m] (a current limit K I_max);
            ``inf``: none.
    """

    resistance: float
    motor_constant: float
    gear: float = 1.0
    supply_voltage: float = math.inf
    torque_saturation: float = math.inf

    def __post_init__(self):
        for name in ("resistance", "motor_constant", "gear", "supply_voltage", "torque_saturation"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) or value <= 0:
                raise DdmrError(f"motor {name} must be a positive number, got {value!r}")
        for name in ("resistance", "motor_constant", "gear"):
            if math.isinf(getattr(self, name)):
                raise DdmrError(f"motor {name} must be finite, got {getattr(self, name)!r}")

    @classmethod
    def from_nominal(
        cls, voltage: float, stall_torque: float, no_load_speed: float, *, gear: float = 1.0, **limits
    ) -> DCMotor:
        """The motor whose datasheet gives ``stall_torque`` [N m] and ``no_load_speed`` [rad/s] at
        ``voltage`` [V], both at the motor shaft (``gear`` 1: at the wheel)."""
        for name, value in (("voltage", voltage), ("stall torque", stall_torque), ("no-load speed", no_load_speed)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
                raise DdmrError(f"motor nominal {name} must be a positive finite number, got {value!r}")
        constant = voltage / no_load_speed
        return cls(resistance=constant * voltage / stall_torque, motor_constant=constant, gear=gear, **limits)

    @property
    def torque_gain(self) -> float:
        """g K / R [N m/V]: wheel torque per volt at rest."""
        return self.gear * self.motor_constant / self.resistance

    @property
    def back_emf_damping(self) -> float:
        """b_m = g^2 K^2 / R [N m s/rad]: the back-EMF's viscous damping on the wheel."""
        return (self.gear * self.motor_constant) ** 2 / self.resistance

    @property
    def stall_torque(self) -> float:
        """Wheel torque at rest on the full supply [N m] (within the saturation)."""
        return min(self.torque_gain * self.supply_voltage, self.gear * self.torque_saturation)

    @property
    def no_load_speed(self) -> float:
        """Wheel speed at which the full supply gives no torque [rad/s]."""
        return self.supply_voltage / (self.gear * self.motor_constant)

    def wheel_torque(self, voltage, wheel_speed) -> np.ndarray:
        """Wheel joint torque [N m] from ``voltage`` [V] (clipped to the supply) at ``wheel_speed`` [rad/s]."""
        volts = np.clip(np.asarray(voltage, dtype=float), -self.supply_voltage, self.supply_voltage)
        shaft = (
            self.motor_constant / self.resistance * (volts - self.motor_constant * self.gear * np.asarray(wheel_speed))
        )
        return self.gear * np.clip(shaft, -self.torque_saturation, self.torque_saturation)

    def voltage_for(self, torque, wheel_speed) -> np.ndarray:
        """The voltage [V] that gives ``torque`` [N m] at ``wheel_speed`` [rad/s] (back-EMF compensated), within the supply."""
        volts = np.asarray(torque, dtype=float) / self.torque_gain + self.motor_constant * self.gear * np.asarray(
            wheel_speed
        )
        return np.clip(volts, -self.supply_voltage, self.supply_voltage)

    def envelope(self, wheel_speed) -> tuple[np.ndarray, np.ndarray]:
        """(least, most) wheel torque [N m] the motor can give at ``wheel_speed`` [rad/s]."""
        return self.wheel_torque(-self.supply_voltage, wheel_speed), self.wheel_torque(self.supply_voltage, wheel_speed)

    def operating_corner(self, torque_limit: float = math.inf) -> tuple[float, float]:
        """(torque [N m], wheel speed [rad/s]) of the constant limit a controller may plan with: the
        corner on the torque-speed envelope where the torque is ``torque_limit`` or half the stall
        torque, whichever is less (the largest rectangle under the envelope is at half); the motor
        gives that torque at every speed up to that speed, either way."""
        torque = min(float(torque_limit), 0.5 * self.stall_torque)
        unsaturated = self.torque_gain * self.supply_voltage  # the envelope's line, below any saturation
        return torque, self.no_load_speed * (1.0 - torque / unsaturated)

    def describe(self) -> str:
        saturation = (
            "" if math.isinf(self.torque_saturation) else f", {self.torque_saturation:g} N m at the shaft at most"
        )
        return (
            f"DC motor: R {self.resistance:.4g} ohm, K {self.motor_constant:.4g} N m/A, gear {self.gear:g}, supply"
            f" {self.supply_voltage:g} V{saturation}: stall {self.stall_torque:.4g} N m and no-load"
            f" {self.no_load_speed:.4g} rad/s at the wheel, back-EMF damping {self.back_emf_damping:.4g} N m s/rad"
        )
