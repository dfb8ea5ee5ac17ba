"""The paper's cascade for one robot in Python floats: the same numbers as the batch code, ten times sooner.

Profiling one closed-loop MuJoCo run (``python -m experiments.bench``) found ~190 us a step of
which ``mj_step`` took ~6: the rest was NumPy's fixed cost per call on arrays of one row (about a
microsecond per ufunc, ~120 calls a step across the cascade, the plant's state reading and the
logging), not arithmetic. The right depth for one robot is therefore no arrays at all: this module
runs each law of :mod:`ddmr_mj.core.controllers` on Python floats, operation for operation in
the order the batch code uses, so that IEEE arithmetic gives the very same bits. The
transcendental functions whose NumPy kernels differ from ``math`` in the last bit on some inputs
(``power``, ``arctan2``) are NumPy's own ufuncs called on floats; ``sin`` and ``cos`` are too,
for the same reason on machines whose NumPy has other kernels. ``tests/test_single.py`` runs
every law combination both ways and asserts the traces are equal, bit for bit.

:func:`scalar_cascade` returns the float version of a :class:`~ddmr_mj.core.controllers.Cascade`
of the paper's laws, or ``None`` for any other controller (the traction-feasible cascades, which
then run on the batch code).
"""

from __future__ import annotations

import numpy as np

from ddmr_mj.core.controllers import (
    Cascade,
    CorrectedKinematicGFTSMC,
    PaperKinematicGFTSMC,
    WheelSpeedGFTSMC,
    WheelSpeedSMC,
)

_power, _cos, _sin = np.power, np.cos, np.sin


def _sign(x: float) -> float:
    """np.sign of a float (NaN stays NaN)."""
    return 1.0 if x > 0 else -1.0 if x < 0 else x * 0.0 if x != x else 0.0


def _sig2(a: float, b: float, exponent: float) -> tuple[float, float]:
    """(sig(a)^r, sig(b)^r), sig(x)^r = sign(x) |x|^r as :func:`ddmr_mj.core.controllers.sig`
    computes it; one NumPy call for both (the call, not the power, is what costs)."""
    power_a, power_b = _power((abs(a), abs(b)), exponent).tolist()
    return _sign(a) * power_a, _sign(b) * power_b


def _outer(law):
    """(v, omega, x_e, y_e, theta_e, surface_1, surface_2) of the outer law, from floats."""
    alpha, beta, exponent = law.alpha, law.beta, law.exponent
    if type(law) is PaperKinematicGFTSMC:

        def outer(x, y, theta, x_d, y_d, theta_d, v_d, omega_d):
            dx, dy = x_d - x, y_d - y
            cos, sin = float(_cos(theta)), float(_sin(theta))
            x_e, y_e, theta_e = cos * dx + sin * dy, -sin * dx + cos * dy, theta_d - theta
            z = x_e - y_e
            sig_theta, sig_z = _sig2(theta_e, z, exponent)
            omega = omega_d + alpha * theta_e + beta * sig_theta
            v = y_e * omega_d + v_d + x_e * omega_d + alpha * z + beta * sig_z
            return v, omega, x_e, y_e, theta_e, theta_e, z

        return outer
    if type(law) is CorrectedKinematicGFTSMC:
        lateral_gain = law.lateral_gain

        def outer(x, y, theta, x_d, y_d, theta_d, v_d, omega_d):
            dx, dy = x_d - x, y_d - y
            cos, sin = float(_cos(theta)), float(_sin(theta))
            x_e, y_e, theta_e = cos * dx + sin * dy, -sin * dx + cos * dy, theta_d - theta
            sin_e = float(_sin(theta_e))
            sig_x, sig_sin = _sig2(x_e, sin_e, exponent)
            v = v_d * float(_cos(theta_e)) + alpha * x_e + beta * sig_x
            omega = omega_d + lateral_gain * v_d * y_e + alpha * sin_e + beta * sig_sin
            return v, omega, x_e, y_e, theta_e, theta_e, x_e

        return outer
    return None


def _coriolis(params, model: str):
    """C(omega) of :func:`ddmr_mj.core.analytic.coriolis_torque` for two floats."""
    if model in ("derived", "eq10"):
        c = params.coriolis_coefficient if model == "derived" else params.paper_coriolis_coefficient
        return lambda right, left: (left * (c * (right - left)), -right * (c * (right - left)))
    c = params.paper_coriolis_coefficient
    return lambda right, left: (right * (c * (right - left)), -left * (c * (right - left)))


def _inner(law):
    """(tau_r, tau_l) of the inner law, from speeds, references and reference accelerations."""
    (m00, m01), (m10, m11) = law.params.wheel_space_inertia.tolist()
    coriolis = _coriolis(law.params, law.coriolis)
    if type(law) is WheelSpeedGFTSMC:
        alpha, beta, exponent = law.alpha, law.beta, law.exponent

        def accelerations(reference_r, reference_l, error_r, error_l):
            sig_r, sig_l = _sig2(error_r, error_l, exponent)
            return reference_r - (-alpha * error_r - beta * sig_r), reference_l - (-alpha * error_l - beta * sig_l)

    elif type(law) is WheelSpeedSMC:
        eta = law.eta

        def accelerations(reference_r, reference_l, error_r, error_l):
            return reference_r + eta * _sign(error_r), reference_l + eta * _sign(error_l)

    else:
        return None

    def inner(right, left, reference_right, reference_left, acceleration_right, acceleration_left):
        a_r, a_l = accelerations(acceleration_right, acceleration_left, reference_right - right, reference_left - left)
        c_r, c_l = coriolis(right, left)
        return (m00 * a_r + m01 * a_l) + c_r, (m10 * a_r + m11 * a_l) + c_l

    return inner


class ScalarCascade:
    """A :class:`~ddmr_mj.core.controllers.Cascade` of the paper's laws, for one robot, in floats."""

    def __init__(self, cascade: Cascade, outer, inner):
        self.outer, self.inner = outer, inner
        (self.k00, self.k01), (self.k10, self.k11) = cascade.params.inverse_kinematics.tolist()
        self.period = cascade.period
        self.reset()

    def reset(self) -> None:
        self.previous = None

    def __call__(self, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d) -> tuple:
        """(tau_r, tau_l, x_e, y_e, theta_e, v, omega, surface_1, surface_2, reference_r, reference_l)."""
        v, omega, x_e, y_e, theta_e, s1, s2 = self.outer(x, y, theta, x_d, y_d, theta_d, v_d, omega_d)
        reference_r = self.k00 * v + self.k01 * omega
        reference_l = self.k10 * v + self.k11 * omega
        if self.previous is None:
            acceleration_r = acceleration_l = 0.0
        else:
            acceleration_r = (reference_r - self.previous[0]) / self.period
            acceleration_l = (reference_l - self.previous[1]) / self.period
        self.previous = (reference_r, reference_l)
        tau_r, tau_l = self.inner(right, left, reference_r, reference_l, acceleration_r, acceleration_l)
        return tau_r, tau_l, x_e, y_e, theta_e, v, omega, s1, s2, reference_r, reference_l


def scalar_cascade(cascade) -> ScalarCascade | None:
    """The float version of ``cascade``, or ``None`` where it is not a Cascade of the paper's laws."""
    if type(cascade) is not Cascade:
        return None
    outer, inner = _outer(cascade.outer), _inner(cascade.inner)
    if outer is None or inner is None:
        return None
    return ScalarCascade(cascade, outer, inner)
