r"""The inner (wheel-speed) laws, Eqs. (29)-(40): wheel-speed error to wheel torque. Pure NumPy.

Both invert the Lagrange model (10)-(11), tau = M dw_cmd + C(w), for the wheel acceleration their
sliding surface asks for: :class:`WheelSpeedGFTSMC` (Eqs. (29)-(34)), :class:`WheelSpeedSMC`
(Eqs. (36)-(40)).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.analytic import CORIOLIS_MODELS
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.params import RobotParams
from ddmr_mj.core.schema import setting
from ddmr_mj.core.sliding import check_exponent, check_positive, sig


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
        check_positive("inner alpha", self.alpha)
        check_positive("inner beta", self.beta)
        check_exponent("inner ", self.p, self.q)
        check_positive("smc eta", self.eta)
        CORIOLIS_MODELS.check(self.coriolis)

    @property
    def exponent(self) -> float:
        """q/p [-]."""
        return self.q / self.p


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


class ModelInversion:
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


class WheelSpeedGFTSMC(ModelInversion):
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


class WheelSpeedSMC(ModelInversion):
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


#: The inner (wheel-speed) laws the package ships, in their order on the command line: a law
#: defined above and named here is in :data:`~ddmr_mj.core.controllers.INNER_LAWS`, ``--inner``,
#: its help and the sweeps (its gains: fields of :class:`InnerLawConfig`).
BUILT_IN_INNER_LAWS = (WheelSpeedGFTSMC, WheelSpeedSMC)
