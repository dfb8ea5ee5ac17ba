r"""The outer (kinematic) laws, Eqs. (12)-(24): posture error to body velocity (v, omega). Pure NumPy.

:class:`PaperKinematicGFTSMC` is the paper's law, :class:`CorrectedKinematicGFTSMC` ours
(``docs/corrected-outer-law.md``); see :mod:`ddmr_mj.core.controllers` for the cascade they feed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.schema import setting
from ddmr_mj.core.sliding import check_exponent, check_positive


@dataclasses.dataclass(frozen=True)
class CorrectedLawSettings:
    """What only the corrected outer law (:class:`CorrectedKinematicGFTSMC`) adds to the shared gains."""

    lateral_gain: float = setting(6.0, "k_y of the corrected outer law [1/m^2] (ours)")

    def __post_init__(self):
        check_positive("lateral gain", self.lateral_gain)


@dataclasses.dataclass(frozen=True)
class OuterLawConfig:
    """Gains of the outer kinematic laws, Eqs. (13)-(24) (Sec. 4: alpha = 10, beta = 1, q = 3, p = 5),
    which both laws share, and in its own section what one law alone uses."""

    alpha: float = setting(10.0, "outer alpha, Eqs. (13), (19) [1/s]")
    beta: float = setting(1.0, "outer beta, Eqs. (13), (19)")
    p: int = setting(5, "outer p (odd, > q); the exponent is q/p")
    q: int = setting(3, "outer q (odd)")
    corrected: CorrectedLawSettings = CorrectedLawSettings()

    def __post_init__(self):
        check_positive("outer alpha", self.alpha)
        check_positive("outer beta", self.beta)
        check_exponent("outer ", self.p, self.q)

    @property
    def exponent(self) -> float:
        """q/p [-]."""
        return self.q / self.p


def posture_error(pose: np.ndarray, reference_pose: np.ndarray) -> np.ndarray:
    """Eq. (12): (x_e, y_e, theta_e), the reference pose seen from the robot; shapes (batch, 3)."""
    return _posture_error_rows(kernels.rows_of(pose), kernels.rows_of(reference_pose))


@kernel
def _posture_error_rows(pose, reference_pose):
    out = np.empty((len(pose), 3))
    for i in range(len(pose)):
        out[i, 0], out[i, 1], out[i, 2] = kernels.posture_error(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2]
        )
    return out


@dataclasses.dataclass(frozen=True)
class OuterCommand:
    velocity: np.ndarray  # (batch, 2): v [m/s], omega [rad/s]
    error: np.ndarray  # (batch, 3): x_e [m], y_e [m], theta_e [rad], Eq. (12)
    surface: np.ndarray  # (batch, 2): the sliding variables theta_e [rad] and z or its analogue [m]

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> OuterCommand:
        """From the (batch, 7) rows of an outer law's batch kernel: v, omega, x_e, y_e, theta_e, s_1, s_2."""
        return cls(rows[:, 0:2], rows[:, 2:5], rows[:, 5:7])


# Outer laws: a row kernel (one robot's pose, reference pose and reference velocity, then the law's
# gains, in floats) returns (v, omega, x_e, y_e, theta_e, surface_1, surface_2); the batch kernel runs
# it on every row.


@kernel
def paper_outer_row(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, alpha, beta, exponent):
    """Eqs. (12)-(24) for one robot."""
    x_e, y_e, theta_e = kernels.posture_error(x, y, theta, x_d, y_d, theta_d)
    z = x_e - y_e  # Eq. (18)
    omega = omega_d + alpha * theta_e + beta * kernels.sig(theta_e, exponent)  # Eq. (15)
    v = y_e * omega_d + v_d + x_e * omega_d + alpha * z + beta * kernels.sig(z, exponent)  # Eq. (24)
    return v, omega, x_e, y_e, theta_e, theta_e, z


@kernel
def _paper_outer_rows(pose, reference_pose, reference_velocity, alpha, beta, exponent):
    out = np.empty((len(pose), 7))
    for i in range(len(pose)):
        row = paper_outer_row(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2],
            reference_velocity[i, 0], reference_velocity[i, 1], alpha, beta, exponent,
        )  # fmt: skip
        for j in range(7):
            out[i, j] = row[j]
    return out


@kernel
def corrected_outer_row(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, alpha, beta, exponent, lateral_gain):
    """The corrected outer law (docs/corrected-outer-law.md) for one robot."""
    x_e, y_e, theta_e = kernels.posture_error(x, y, theta, x_d, y_d, theta_d)
    sin_e = math.sin(theta_e)
    v = v_d * math.cos(theta_e) + alpha * x_e + beta * kernels.sig(x_e, exponent)
    omega = omega_d + lateral_gain * v_d * y_e + alpha * sin_e + beta * kernels.sig(sin_e, exponent)
    return v, omega, x_e, y_e, theta_e, theta_e, x_e


@kernel
def _corrected_outer_rows(pose, reference_pose, reference_velocity, alpha, beta, exponent, lateral_gain):
    out = np.empty((len(pose), 7))
    for i in range(len(pose)):
        row = corrected_outer_row(
            pose[i, 0], pose[i, 1], pose[i, 2], reference_pose[i, 0], reference_pose[i, 1], reference_pose[i, 2],
            reference_velocity[i, 0], reference_velocity[i, 1], alpha, beta, exponent, lateral_gain,
        )  # fmt: skip
        for j in range(7):
            out[i, j] = row[j]
    return out


class PaperKinematicGFTSMC:
    """The paper's outer kinematic GFTSMC, Eqs. (12)-(24), with the exponent q/p < 1.

    Args:
        config: alpha, beta [1/s and units^(1-q/p)/s] and p, q of Eqs. (13) and (19)
            (paper-notes 8: (19)-(24) print the exponent p/q).

    ``row_kernel(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, *gains)`` is the law for one robot in
    floats; a single-robot loop calls it directly (:mod:`ddmr_mj.core.single`).
    """

    name = "paper"
    row_kernel = staticmethod(paper_outer_row)
    _rows = staticmethod(_paper_outer_rows)

    def __init__(self, config: OuterLawConfig = OuterLawConfig()):
        self.config = config
        self.alpha, self.beta, self.exponent = config.alpha, config.beta, config.exponent
        self.gains = (float(self.alpha), float(self.beta), float(self.exponent))

    def __call__(self, pose: np.ndarray, reference_pose: np.ndarray, reference_velocity: np.ndarray) -> OuterCommand:
        """(v, omega) for poses (batch, 3), reference poses (batch, 3), reference (v_d, omega_d) (batch, 2)."""
        rows = self._rows(
            kernels.rows_of(pose), kernels.rows_of(reference_pose), kernels.rows_of(reference_velocity), *self.gains
        )
        return OuterCommand.from_rows(rows)


class CorrectedKinematicGFTSMC(PaperKinematicGFTSMC):
    r"""Outer law that also tracks clockwise circles, lines and figure-eights (``docs/corrected-outer-law.md``).

    .. math::
        v = v_d\cos\theta_e + \alpha x_e + \beta\,\mathrm{sig}(x_e)^{q/p},\qquad
        \omega = \omega_d + k_y v_d y_e + \alpha\sin\theta_e + \beta\,\mathrm{sig}(\sin\theta_e)^{q/p}

    With :math:`V = (x_e^2 + y_e^2)/2 + (1-\cos\theta_e)/k_y`,
    :math:`\dot V = -\alpha x_e^2 - \beta|x_e|^{1+q/p} - (\alpha\sin^2\theta_e + \beta|\sin\theta_e|^{1+q/p})/k_y \le 0`
    for any sign of :math:`\omega_d`; :math:`y_e \to 0` follows while :math:`v_d \ne 0`.

    Args:
        config: as :class:`PaperKinematicGFTSMC`, plus ``corrected.lateral_gain`` k_y [1/m^2]; alpha^2 / (4 v_d^2)
            makes the linear part of the straight-line lateral mode critically damped
            (docs/corrected-outer-law.md).
    """

    name = "corrected"
    row_kernel = staticmethod(corrected_outer_row)
    _rows = staticmethod(_corrected_outer_rows)

    def __init__(self, config: OuterLawConfig = OuterLawConfig()):
        super().__init__(config)
        self.lateral_gain = config.corrected.lateral_gain
        self.gains += (float(self.lateral_gain),)


#: The outer (kinematic) laws the package ships, in their order on the command line: a law defined
#: above and named here is in :data:`~ddmr_mj.core.controllers.OUTER_LAWS`, ``--outer`` and its help
#: (its gains: fields of :class:`OuterLawConfig`).
BUILT_IN_OUTER_LAWS = (PaperKinematicGFTSMC, CorrectedKinematicGFTSMC)
