r"""The paper's cascade (Sec. 3): outer kinematic GFTSMC, inner wheel-speed GFTSMC or SMC. Pure NumPy.

Every controller works on a batch: arrays have a leading batch dimension (a single run is a batch
of one), so hundreds of runs share one implementation.

Outer loop, Eqs. (12)-(24) (:class:`PaperKinematicGFTSMC`): with the posture error (12) in the
robot frame,

.. math::
    \omega = \omega_d + \alpha\theta_e + \beta\,\mathrm{sig}(\theta_e)^{q/p}, \qquad
    v = v_d + \omega_d(x_e + y_e) + \alpha z + \beta\,\mathrm{sig}(z)^{q/p}, \quad z = x_e - y_e,

which imposes :math:`\dot\theta_e = -\alpha\theta_e - \beta\,\mathrm{sig}(\theta_e)^{q/p}` exactly and
:math:`\dot z = -\alpha z - \beta\,\mathrm{sig}(z)^{q/p}` once :math:`\theta_e = 0` (where the error
model (16)-(17) becomes exact). :math:`\mathrm{sig}(x)^r = \mathrm{sign}(x)|x|^r`.

Inner loop (:class:`WheelSpeedGFTSMC`, Eqs. (29)-(34); :class:`WheelSpeedSMC`, Eqs. (36)-(40)):
with the wheel-speed error :math:`e = \omega_d - \omega`, the torque
:math:`\tau = \mathbf M\,\dot\omega_{cmd} + \mathbf C(\omega)` inverts the Lagrange model (10)-(11) for

.. math::
    \dot\omega_{cmd} = \dot\omega_d + \alpha e + \beta\,\mathrm{sig}(e)^{q/p} \ \text{(GFTSMC)}, \qquad
    \dot\omega_{cmd} = \dot\omega_d + \eta\,\mathrm{sign}(e) \ \text{(SMC)}.

This is (34) and (40) solved for the torques: there :math:`u_1 = m_1\tau_r - m_2\tau_l`,
:math:`u_2 = m_2\tau_r - m_1\tau_l`. Each place where the paper is inconsistent is marked
"paper-notes" below and in ``docs/paper-notes.md``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.analytic import CORIOLIS_MODELS
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.params import RobotParams, apply_2x2
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.schema import setting


def sig(x: np.ndarray, exponent: float) -> np.ndarray:
    """sign(x) |x|^exponent: the real fractional power of a signed number."""
    return np.sign(x) * np.abs(x) ** exponent


def _check_positive(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise DdmrError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def _check_exponent(prefix: str, p: int, q: int) -> float:
    """The terminal exponent q/p for positive odd integers p > q (Eq. (29))."""
    for name, value in (("p", p), ("q", q)):
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0 or value % 2 == 0:
            raise DdmrError(f"{prefix}{name} must be a positive odd integer, got {value!r}")
    if p <= q:
        raise DdmrError(f"{prefix}p must exceed {prefix}q for finite-time convergence, got p={p}, q={q}")
    return q / p


@dataclasses.dataclass(frozen=True)
class OuterLawConfig:
    """Gains of the outer kinematic laws, Eqs. (13)-(24) (Sec. 4: alpha = 10, beta = 1, q = 3, p = 5)."""

    alpha: float = setting(10.0, "outer alpha, Eqs. (13), (19) [1/s]")
    beta: float = setting(1.0, "outer beta, Eqs. (13), (19)")
    p: int = setting(5, "outer p (odd, > q); the exponent is q/p")
    q: int = setting(3, "outer q (odd)")
    lateral_gain: float = setting(6.0, "k_y of the corrected outer law [1/m^2] (ours)")

    def __post_init__(self):
        _check_positive("outer alpha", self.alpha)
        _check_positive("outer beta", self.beta)
        _check_exponent("outer ", self.p, self.q)
        _check_positive("lateral gain", self.lateral_gain)

    @property
    def exponent(self) -> float:
        """q/p [-]."""
        return self.q / self.p


@dataclasses.dataclass(frozen=True)
class InnerLawConfig:
    """Gains of the inner wheel-speed laws, Eqs. (29)-(40), and the model they invert.

    The paper gives beta = 2, q = 3, p = 5 for the GFTSMC and eta = 50 000 for the SMC; the
    GFTSMC's alpha is ours (paper-notes 16).
    """

    alpha: float = setting(50.0, "inner GFTSMC alpha [1/s] (not given in the paper)")
    beta: float = setting(2.0, "inner GFTSMC beta, Eq. (31)")
    p: int = setting(5, "inner p (odd, > q)")
    q: int = setting(3, "inner q (odd)")
    eta: float = setting(50_000.0, "SMC eta, Eqs. (39)-(40) [rad/s^2]")
    coriolis: str = setting("derived", "Coriolis term the inner laws invert: derived, eq10 or eq33")

    def __post_init__(self):
        _check_positive("inner alpha", self.alpha)
        _check_positive("inner beta", self.beta)
        _check_exponent("inner ", self.p, self.q)
        _check_positive("smc eta", self.eta)
        CORIOLIS_MODELS.check(self.coriolis)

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


def finite_reaching_time(initial: float, *, alpha: float, beta: float, p: int, q: int) -> float:
    """Eq. (35), corrected: time for x' = -alpha x - beta sig(x)^(q/p) to reach 0 from x(0) [s].

    t_s = p / (alpha (p - q)) ln((alpha |x0|^((p - q)/p) + beta) / beta). The paper prints the
    exponent as (p - q) p (paper-notes).
    """
    return p / (alpha * (p - q)) * math.log((alpha * abs(initial) ** ((p - q) / p) + beta) / beta)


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
        config: as :class:`PaperKinematicGFTSMC`, plus ``lateral_gain`` k_y [1/m^2]; alpha^2 / (4 v_d^2)
            makes the linear part of the straight-line lateral mode critically damped
            (docs/corrected-outer-law.md).
    """

    name = "corrected"
    row_kernel = staticmethod(corrected_outer_row)
    _rows = staticmethod(_corrected_outer_rows)

    def __init__(self, config: OuterLawConfig = OuterLawConfig()):
        super().__init__(config)
        self.lateral_gain = config.lateral_gain
        self.gains += (float(self.lateral_gain),)


# Inner laws: a row kernel (one robot's wheel speeds, wheel-speed references and their
# accelerations, then the model's M and C and the law's gains) returns (tau_r, tau_l).


@kernel
def _model_inversion(right, left, acceleration_r, acceleration_l, m00, m01, m10, m11, coefficient, eq33):
    """tau = M dw_cmd + C(w) for one robot [N m]."""
    inertial_r, inertial_l = kernels.apply_2x2(m00, m01, m10, m11, acceleration_r, acceleration_l)
    coriolis_r, coriolis_l = kernels.coriolis(right, left, coefficient, eq33)
    return inertial_r + coriolis_r, inertial_l + coriolis_l


@kernel
def gftsmc_inner_row(right, left, reference_r, reference_l, acceleration_r, acceleration_l, m00, m01, m10, m11, coefficient, eq33, alpha, beta, exponent):  # fmt: skip
    """Eqs. (29)-(34) for one robot: dw_cmd = dw_ref - e', e' = -alpha e - beta sig(e)^(q/p)."""
    error_r, error_l = reference_r - right, reference_l - left
    rate_r = -alpha * error_r - beta * kernels.sig(error_r, exponent)
    rate_l = -alpha * error_l - beta * kernels.sig(error_l, exponent)
    return _model_inversion(right, left, acceleration_r - rate_r, acceleration_l - rate_l, m00, m01, m10, m11, coefficient, eq33)  # fmt: skip


@kernel
def smc_inner_row(right, left, reference_r, reference_l, acceleration_r, acceleration_l, m00, m01, m10, m11, coefficient, eq33, eta):  # fmt: skip
    """Eqs. (36)-(40) for one robot: dw_cmd = dw_ref + eta sign(e)."""
    error_r, error_l = reference_r - right, reference_l - left
    command_r = acceleration_r + eta * kernels.sign(error_r)
    command_l = acceleration_l + eta * kernels.sign(error_l)
    return _model_inversion(right, left, command_r, command_l, m00, m01, m10, m11, coefficient, eq33)


@kernel
def _gftsmc_inner_rows(speeds, references, accelerations, m00, m01, m10, m11, coefficient, eq33, alpha, beta, exponent):  # fmt: skip
    out = np.empty((len(speeds), 2))
    for i in range(len(speeds)):
        out[i, 0], out[i, 1] = gftsmc_inner_row(
            speeds[i, 0], speeds[i, 1], references[i, 0], references[i, 1], accelerations[i, 0], accelerations[i, 1],
            m00, m01, m10, m11, coefficient, eq33, alpha, beta, exponent,
        )  # fmt: skip
    return out


@kernel
def _smc_inner_rows(speeds, references, accelerations, m00, m01, m10, m11, coefficient, eq33, eta):
    out = np.empty((len(speeds), 2))
    for i in range(len(speeds)):
        out[i, 0], out[i, 1] = smc_inner_row(
            speeds[i, 0], speeds[i, 1], references[i, 0], references[i, 1], accelerations[i, 0], accelerations[i, 1],
            m00, m01, m10, m11, coefficient, eq33, eta,
        )  # fmt: skip
    return out


class _ModelInversion:
    """tau = M dw_cmd + C(w): the Lagrange model (10)-(11) solved for the torque.

    ``row_kernel(right, left, reference_r, reference_l, acceleration_r, acceleration_l, *gains)``
    is the law for one robot in floats; ``gains`` holds M, C's coefficient and the law's own gains.
    """

    def __init__(self, params: RobotParams, config: InnerLawConfig):
        self.params = params
        self.config = config
        self.coriolis = config.coriolis
        coefficient = params.coriolis_coefficient if self.coriolis == "derived" else params.paper_coriolis_coefficient
        self.model_terms = kernels.matrix_entries(params.wheel_space_inertia) + (
            float(coefficient),
            self.coriolis == "eq33",
        )

    def __call__(self, wheel_speeds, reference_speeds, reference_accelerations) -> np.ndarray:
        """Wheel torques [N m], (batch, 2), from speeds, reference speeds [rad/s] and accelerations [rad/s^2]."""
        rows = kernels.rows_of
        return self._rows(rows(wheel_speeds), rows(reference_speeds), rows(reference_accelerations), *self.gains)


class WheelSpeedGFTSMC(_ModelInversion):
    """Inner wheel-speed GFTSMC, Eqs. (29)-(34), read consistently.

    Imposes e' = -alpha e - beta sig(e)^(q/p) on each wheel's speed error e = w_d - w, which
    reaches zero in the time of Eq. (35). Its sliding variable (Eq. (31)) is
    s = e' + alpha e + beta sig(e)^(q/p), zero under the nominal model.

    Args:
        params: the robot, for M and C.
        config: alpha [1/s] (not given in the paper, paper-notes 16), beta
            [(rad/s)^(1-q/p)/s], p, q (paper-notes 13) and the Coriolis term the law inverts.
    """

    name = "gftsmc"
    row_kernel = staticmethod(gftsmc_inner_row)
    _rows = staticmethod(_gftsmc_inner_rows)

    def __init__(self, params: RobotParams, config: InnerLawConfig = InnerLawConfig()):
        super().__init__(params, config)
        self.alpha, self.beta, self.exponent = config.alpha, config.beta, config.exponent
        self.gains = self.model_terms + (float(self.alpha), float(self.beta), float(self.exponent))

    def error_rate(self, error: np.ndarray) -> np.ndarray:
        """The error dynamics the law imposes, e' [rad/s^2]."""
        return -self.alpha * error - self.beta * sig(error, self.exponent)

    def surface(self, error: np.ndarray, error_rate: np.ndarray) -> np.ndarray:
        """s of Eq. (31) from measured e and e' [rad/s^2]."""
        return error_rate - self.error_rate(error)


class WheelSpeedSMC(_ModelInversion):
    """Inner conventional SMC, Eqs. (36)-(40): e' = -eta sign(e), sliding variable s = e (Eq. (37)).

    Args:
        params: the robot.
        config: eta [rad/s^2] and the Coriolis term the law inverts.
    """

    name = "smc"
    row_kernel = staticmethod(smc_inner_row)
    _rows = staticmethod(_smc_inner_rows)

    def __init__(self, params: RobotParams, config: InnerLawConfig = InnerLawConfig()):
        super().__init__(params, config)
        self.eta = config.eta
        self.gains = self.model_terms + (float(self.eta),)

    def surface(self, error: np.ndarray, error_rate: np.ndarray) -> np.ndarray:
        return error


#: The outer (kinematic) laws by name: "paper" (Eqs. (12)-(24)) and "corrected" (docs/corrected-outer-law.md).
OUTER_LAWS: Registry[type[PaperKinematicGFTSMC]] = Registry(
    "outer law", {law.name: law for law in (PaperKinematicGFTSMC, CorrectedKinematicGFTSMC)}
)
#: The inner (wheel-speed) laws by name: "gftsmc" (Eqs. (29)-(34)) and "smc" (Eqs. (36)-(40)).
INNER_LAWS: Registry[type[_ModelInversion]] = Registry(
    "inner law", {law.name: law for law in (WheelSpeedGFTSMC, WheelSpeedSMC)}
)


class Cascade:
    """Outer law -> wheel-speed references (Eq. (4)) -> inner law -> wheel torques, for a batch.

    The inner law needs d(w_d)/dt, which the paper does not say how to obtain (paper-notes 18): we
    take the backward difference of the wheel-speed reference over the control period, zero on
    the first step. Call :meth:`reset` before each run.

    Args:
        params: the robot (kinematics for Eq. (4)).
        outer: a kinematic law (paper or corrected).
        inner: a wheel-speed law (GFTSMC or SMC).
        period: control period [s], the plant timestep.
    """

    def __init__(self, params: RobotParams, outer, inner, *, period: float):
        self.params = params
        self.outer = outer
        self.inner = inner
        self.period = _check_positive("control period", period)
        self._previous_reference = None

    @classmethod
    def from_names(
        cls,
        params: RobotParams,
        *,
        outer: str = "paper",
        inner: str = "gftsmc",
        period: float,
        outer_config: OuterLawConfig = OuterLawConfig(),
        inner_config: InnerLawConfig = InnerLawConfig(),
    ) -> Cascade:
        """The cascade of the named laws (:data:`OUTER_LAWS`, :data:`INNER_LAWS`) with their gains."""
        return cls(params, OUTER_LAWS[outer](outer_config), INNER_LAWS[inner](params, inner_config), period=period)

    def reset(self) -> None:
        self._previous_reference = None

    def __call__(self, pose, wheel_speeds, reference_pose, reference_velocity):
        """Returns (torque (batch, 2) [N m], outer command, wheel-speed reference (batch, 2) [rad/s])."""
        command = self.outer(pose, reference_pose, reference_velocity)
        reference_speeds = apply_2x2(self.params.inverse_kinematics, command.velocity)
        if self._previous_reference is None:
            reference_accelerations = np.zeros_like(reference_speeds)
        else:
            reference_accelerations = (reference_speeds - self._previous_reference) / self.period
        self._previous_reference = reference_speeds
        torque = self.inner(wheel_speeds, reference_speeds, reference_accelerations)
        return torque, command, reference_speeds
