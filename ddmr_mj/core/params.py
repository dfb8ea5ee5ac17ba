r"""Physical parameters of a differential-drive robot: Table 1 of the paper and what follows from it.

Symbols are the paper's (Sec. 2.2, Table 1):

* :math:`m = m_c + 2 m_w` is the total mass,
* :math:`I = I_c + m_c a^2 + 2 m_w L^2 + 2 I_m` is the yaw inertia about the axle midpoint P
  (the paper's Eq. (9) writes :math:`2 m_w D^2`; D is the wheel's distance from P, which is L),
* :math:`\mathbf M` is the 2x2 wheel-space inertia matrix of Eqs. (10)-(11),
* :math:`c = R^3 m_c a / (4 L^2)` is the Coriolis coefficient of the derived model
  (``docs/derivation.md``); the paper prints twice that, :math:`V = R^3 m_c a / (2 L^2)`.

This module is pure Python/NumPy. Reading the same dataclass from a compiled MJCF robot lives in
:mod:`ddmr_mj.mj.extraction`, on the MuJoCo side (:mod:`ddmr_mj.mj` owns ``MjModel``/``MjData``).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ddmr_mj.core.arrays import apply_2x2  # noqa: F401  (re-exported: the laws import it from here)
from ddmr_mj.core.errors import DdmrError


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Masses, inertias and geometry of a two-wheel differential-drive robot (SI units).

    Attributes:
        chassis_mass: m_c, mass without the driving wheels [kg].
        wheel_mass: m_w, mass of each driving wheel with its actuator [kg].
        chassis_yaw_inertia: I_c, about the vertical axis through the chassis COM [kg m^2].
        wheel_axle_inertia: I_w, of each wheel about its axle [kg m^2].
        wheel_diameter_inertia: I_m, of each wheel about a diameter [kg m^2].
        wheel_radius: R [m].
        half_track: L, half the distance between the wheel centres, above the contact points [m].
        com_offset: a, distance of the chassis COM ahead of P along the heading [m]; negative
            when the COM is behind the axle.
        wheel_armature: rotor inertia reflected to each wheel's axle (MuJoCo joint ``armature``)
            [kg m^2]; it adds to I_w in the dynamics but is not part of the wheel body.
    """

    chassis_mass: float
    wheel_mass: float
    chassis_yaw_inertia: float
    wheel_axle_inertia: float
    wheel_diameter_inertia: float
    wheel_radius: float
    half_track: float
    com_offset: float
    wheel_armature: float = 0.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise DdmrError(f"{field.name} must be a finite number, got {value!r}")
        for name in ("chassis_mass", "wheel_mass"):
            if getattr(self, name) <= 0:
                raise DdmrError(f"{name} must be positive, got {getattr(self, name)} kg")
        for name in ("chassis_yaw_inertia", "wheel_axle_inertia"):
            if getattr(self, name) <= 0:
                raise DdmrError(f"{name} must be positive, got {getattr(self, name)} kg m^2")
        if self.wheel_diameter_inertia < 0:
            raise DdmrError(f"wheel_diameter_inertia must be non-negative, got {self.wheel_diameter_inertia} kg m^2")
        # Principal inertias (I_m, I_w, I_m) of a rigid wheel obey I_m + I_m >= I_w.
        if self.wheel_axle_inertia > 2 * self.wheel_diameter_inertia * (1 + 1e-9):
            raise DdmrError(
                "wheel inertia breaks the triangle inequality: axle inertia "
                f"{self.wheel_axle_inertia} > 2 x diameter inertia {self.wheel_diameter_inertia} kg m^2"
            )
        if self.wheel_armature < 0:
            raise DdmrError(f"wheel_armature must be non-negative, got {self.wheel_armature} kg m^2")
        for name in ("wheel_radius", "half_track"):
            if getattr(self, name) <= 0:
                raise DdmrError(f"{name} must be positive, got {getattr(self, name)} m")

    @property
    def total_mass(self) -> float:
        """m = m_c + 2 m_w [kg] (Eq. (9))."""
        return self.chassis_mass + 2 * self.wheel_mass

    @property
    def wheel_spin_inertia(self) -> float:
        """I_w of Eqs. (10)-(11): the wheel's axle inertia plus its reflected rotor inertia [kg m^2]."""
        return self.wheel_axle_inertia + self.wheel_armature

    @property
    def yaw_inertia(self) -> float:
        """I = I_c + m_c a^2 + 2 m_w L^2 + 2 I_m, about the vertical axis through P [kg m^2] (Eq. (9))."""
        return (
            self.chassis_yaw_inertia
            + self.chassis_mass * self.com_offset**2
            + 2 * self.wheel_mass * self.half_track**2
            + 2 * self.wheel_diameter_inertia
        )

    @functools.cached_property
    def wheel_space_inertia(self) -> np.ndarray:
        """M of Eqs. (10)-(11), shape (2, 2) [kg m^2]: M @ [dw_r, dw_l] + C = [tau_r, tau_l]."""
        radius, half_track = self.wheel_radius, self.half_track
        m, inertia = self.total_mass, self.yaw_inertia
        scale = radius**2 / (4 * half_track**2)
        diagonal = self.wheel_spin_inertia + scale * (m * half_track**2 + inertia)
        off_diagonal = scale * (m * half_track**2 - inertia)
        return _read_only(np.array([[diagonal, off_diagonal], [off_diagonal, diagonal]]))

    @property
    def coriolis_coefficient(self) -> float:
        """c = R^3 m_c a / (4 L^2) [kg m^2] of the derived model (docs/derivation.md)."""
        return self.wheel_radius**3 * self.chassis_mass * self.com_offset / (4 * self.half_track**2)

    @property
    def paper_coriolis_coefficient(self) -> float:
        """V = (R/L)(R^2 m_c a / (2L)) [kg m^2] as printed in Eqs. (10), (11) and (33); equals 2c."""
        return (self.wheel_radius / self.half_track) * (
            self.wheel_radius**2 * self.chassis_mass * self.com_offset / (2 * self.half_track)
        )

    @functools.cached_property
    def forward_kinematics(self) -> np.ndarray:
        """Eq. (4): [v, omega] = K @ [w_r, w_l]; shape (2, 2), v [m/s], omega [rad/s], w [rad/s]."""
        radius, half_track = self.wheel_radius, self.half_track
        return _read_only(np.array([[radius / 2, radius / 2], [radius / (2 * half_track), -radius / (2 * half_track)]]))

    @functools.cached_property
    def inverse_kinematics(self) -> np.ndarray:
        """Inverse of Eq. (4): [w_r, w_l] = K^-1 @ [v, omega]; shape (2, 2)."""
        radius, half_track = self.wheel_radius, self.half_track
        return _read_only(np.array([[1 / radius, half_track / radius], [1 / radius, -half_track / radius]]))

    @functools.cached_property
    def inverse_wheel_space_inertia(self) -> np.ndarray:
        """M^-1, shape (2, 2) [1/(kg m^2)]."""
        return _read_only(np.linalg.inv(self.wheel_space_inertia))


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def paper_table1() -> RobotParams:
    """The robot of Table 1 of the paper."""
    return RobotParams(
        chassis_mass=6.0,
        wheel_mass=0.5,
        chassis_yaw_inertia=3.0,
        wheel_axle_inertia=0.01875,
        wheel_diameter_inertia=0.5,
        wheel_radius=0.05,
        half_track=0.5,
        com_offset=0.1,
    )
