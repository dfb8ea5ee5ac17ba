"""A cascade for one robot in Python floats, through the laws' own compiled row kernels.

Profiling one closed-loop MuJoCo run (``python -m experiments.bench``) found ~190 us a step of
which ``mj_step`` took ~6: the rest was NumPy's fixed cost per call on arrays of one row, not
arithmetic. For one robot the loop therefore keeps no arrays at all: it calls each law's row
kernel (:mod:`ddmr_mj.core.kernels`), the very function its batch kernel runs on every row, with
floats. There is no second copy of any law: ``tests/test_single.py`` runs every law combination
both ways and asserts the traces are equal, bit for bit.

:func:`scalar_cascade` returns the float version of a :class:`~ddmr_mj.core.controllers.Cascade`
whose laws have row kernels (``row_kernel`` and ``gains``) or of a traction-feasible cascade
(:class:`~ddmr_mj.core.feasible.FeasibleCascade`, one compiled call a step: governor, outer
correction and bounded inner law), or ``None`` for any other controller.
"""

from __future__ import annotations

import numpy as np

from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.feasible.cascade import FeasibleCascade, feasible_step
from ddmr_mj.core.kernels import matrix_entries


class ScalarCascade:
    """A :class:`~ddmr_mj.core.controllers.Cascade` for one robot, in floats."""

    def __init__(self, cascade: Cascade):
        self.outer, self.outer_gains = cascade.outer.row_kernel, cascade.outer.gains
        self.inner, self.inner_gains = cascade.inner.row_kernel, cascade.inner.gains
        self.k00, self.k01, self.k10, self.k11 = matrix_entries(cascade.params.inverse_kinematics)
        self.period = cascade.period
        self.reset()

    def reset(self) -> None:
        self.previous = None

    def __call__(self, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d) -> tuple:
        """(tau_r, tau_l, x_e, y_e, theta_e, v, omega, surface_1, surface_2, reference_r, reference_l)."""
        v, omega, x_e, y_e, theta_e, s1, s2 = self.outer(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, *self.outer_gains)
        # Eq. (4) and the backward difference of Cascade.__call__, in floats
        reference_r = v * self.k00 + omega * self.k01
        reference_l = v * self.k10 + omega * self.k11
        if self.previous is None:
            acceleration_r = acceleration_l = 0.0
        else:
            acceleration_r = (reference_r - self.previous[0]) / self.period
            acceleration_l = (reference_l - self.previous[1]) / self.period
        self.previous = (reference_r, reference_l)
        tau_r, tau_l = self.inner(right, left, reference_r, reference_l, acceleration_r, acceleration_l, *self.inner_gains)
        return tau_r, tau_l, x_e, y_e, theta_e, v, omega, s1, s2, reference_r, reference_l


class ScalarFeasibleCascade:
    """A :class:`~ddmr_mj.core.feasible.FeasibleCascade` of one robot, in floats: its batch kernel's
    row (:func:`~ddmr_mj.core.feasible.cascade.feasible_row`) called with the robot's numbers."""

    def __init__(self, cascade: FeasibleCascade):
        self.cascade = cascade
        self.reset()

    def reset(self) -> None:
        self.cascade.reset()

    def __call__(self, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d) -> tuple:
        """(tau_r, tau_l, x_e, y_e, theta_e, v, omega, surface_1, surface_2, reference_r, reference_l)."""
        cascade = self.cascade
        governor = cascade.governor
        if governor.pose is None:
            cascade._start(np.array([[x, y, theta]]), np.array([[right, left]]))
            laws, gains = cascade._inner_rows
            self._law = (int(laws[0]),) + tuple(gains[0].tolist())
            self._state = (governor.pose, governor.velocity, governor.sigma, governor.factor)
            self._state += (governor._previous_command,)
        out = feasible_step(
            x, y, theta, right, left, x_d, y_d, theta_d, cascade.constants, *self._state, governor._has_previous,
            governor.time, cascade._correction, governor.reference.row, *self._law,
        )  # fmt: skip
        governor.advance()
        return out


def scalar_cascade(cascade) -> ScalarCascade | ScalarFeasibleCascade | None:
    """The float version of ``cascade``, or ``None`` where it is neither a Cascade of laws with row
    kernels nor a feasible cascade (a subclass may change what the call does: it runs its own code)."""
    if type(cascade) is FeasibleCascade:  # with a compiled reference (one sampled in Python takes the batch path)
        return ScalarFeasibleCascade(cascade) if cascade.governor.reference.row >= 0 else None
    if type(cascade) is not Cascade:
        return None
    if not all(_runs_its_row_kernel(law) for law in (cascade.outer, cascade.inner)):
        return None
    return ScalarCascade(cascade)


def _runs_its_row_kernel(law) -> bool:
    """Whether ``law``'s call is the one written beside its row kernel (a subclass that overrides
    ``__call__`` without a row kernel of its own runs its own code, on the batch path)."""
    for klass in type(law).__mro__:
        if "row_kernel" in vars(klass):
            return hasattr(law, "gains")
        if "__call__" in vars(klass):
            return False
    return False
