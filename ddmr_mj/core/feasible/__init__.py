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

Its modules: :mod:`.limits` (1, what the robot can realise), :mod:`.governor` (2),
:mod:`.laws` (3 and 4, the bounded laws), :mod:`.cascade` (5, the cascade and the registries),
:mod:`.reference` (the reference as a function of its own clock).

Baseline (:class:`~ddmr_mj.core.baselines.KanayamaComputedTorque`, beside the cascades it is compared with): Kanayama et al. (1990),
:math:`v = v_d\cos\theta_e + k_x x_e`, :math:`\omega = \omega_d + v_d(k_y y_e + k_\theta\sin\theta_e)`,
with computed torque :math:`\tau = \mathbf M(\dot\omega_{ref} + k_w e) + \mathbf C` clipped at :math:`\bar\tau`.

See ``docs/feasible-cascade.md`` for the argument and the assumptions.
"""

from ddmr_mj.core.feasible.cascade import FEASIBLE_LAWS, FeasibleCascade, stacked_feasible
from ddmr_mj.core.feasible.design import BoundedLawSettings, GovernorGains, GovernorSettings, governor_gains
from ddmr_mj.core.feasible.governor import FeasibleGovernor
from ddmr_mj.core.feasible.laws import (
    BOUNDED_INNER_LAWS,
    BoundedKinematicGFTSMC,
    BoundedWheelSpeedGFTSMC,
    BoundedWheelSpeedSMC,
    bounded_inner_torque,
    bounded_sliding,
)
from ddmr_mj.core.feasible.limits import TractionLimits, largest_step
from ddmr_mj.core.feasible.reference import ReferenceFunction

__all__ = [
    "BOUNDED_INNER_LAWS",
    "FEASIBLE_LAWS",
    "BoundedKinematicGFTSMC",
    "BoundedWheelSpeedGFTSMC",
    "BoundedWheelSpeedSMC",
    "FeasibleCascade",
    "FeasibleGovernor",
    "GovernorGains",
    "BoundedLawSettings",
    "GovernorSettings",
    "ReferenceFunction",
    "TractionLimits",
    "bounded_inner_torque",
    "bounded_sliding",
    "governor_gains",
    "largest_step",
    "stacked_feasible",
]
