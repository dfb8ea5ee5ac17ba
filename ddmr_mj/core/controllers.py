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

import numpy as np

from ddmr_mj.core.contract import ControlStep, Observation
from ddmr_mj.core.inner import (
    BUILT_IN_INNER_LAWS,
    InnerLawConfig,
    ModelInversion,
    WheelSpeedGFTSMC,
    WheelSpeedSMC,
    gftsmc_inner_row,
    smc_inner_row,
)
from ddmr_mj.core.outer import (
    BUILT_IN_OUTER_LAWS,
    CorrectedKinematicGFTSMC,
    OuterCommand,
    OuterLawConfig,
    PaperKinematicGFTSMC,
    corrected_outer_row,
    paper_outer_row,
    posture_error,
)
from ddmr_mj.core.params import RobotParams, apply_2x2
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.sliding import check_positive, finite_reaching_time, sig

__all__ = [
    "INNER_LAWS",
    "OUTER_LAWS",
    "Cascade",
    "CorrectedKinematicGFTSMC",
    "InnerLawConfig",
    "OuterCommand",
    "OuterLawConfig",
    "PaperKinematicGFTSMC",
    "WheelSpeedGFTSMC",
    "WheelSpeedSMC",
    "corrected_outer_row",
    "finite_reaching_time",
    "gftsmc_inner_row",
    "paper_outer_row",
    "posture_error",
    "sig",
    "smc_inner_row",
]


#: The outer (kinematic) laws by name: "paper" (Eqs. (12)-(24)) and "corrected" (docs/corrected-outer-law.md).
OUTER_LAWS: Registry[type[PaperKinematicGFTSMC]] = Registry(
    "outer law", {law.name: law for law in BUILT_IN_OUTER_LAWS}, open_to="CLASS"
)
#: The inner (wheel-speed) laws by name: "gftsmc" (Eqs. (29)-(34)) and "smc" (Eqs. (36)-(40)).
INNER_LAWS: Registry[type[ModelInversion]] = Registry(
    "inner law", {law.name: law for law in BUILT_IN_INNER_LAWS}, open_to="CLASS"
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
        self.period = check_positive("control period", period)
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

    def __call__(self, obs: Observation) -> ControlStep:
        """The torque (batch, 2) [N m] with the outer command and the wheel-speed reference (batch, 2) [rad/s]."""
        command = self.outer(obs.pose, obs.reference_pose, obs.reference_velocity)
        reference_speeds = apply_2x2(self.params.inverse_kinematics, command.velocity)
        if self._previous_reference is None:
            reference_accelerations = np.zeros_like(reference_speeds)
        else:
            reference_accelerations = (reference_speeds - self._previous_reference) / self.period
        self._previous_reference = reference_speeds
        torque = self.inner(obs.wheel_speeds, reference_speeds, reference_accelerations)
        return ControlStep(torque, command, reference_speeds)
