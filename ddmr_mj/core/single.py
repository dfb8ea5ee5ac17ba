"""A cascade of one robot as a compiled controller: the loop around it runs whole in compiled code.

Profiling one closed-loop MuJoCo run found ~190 us a step of which ``mj_step`` took ~6: the rest was
NumPy's fixed cost per call on arrays of one row, then (with the laws' row kernels called from a
Python loop in floats) the interpreter's cost per call. For one robot the whole loop is therefore
compiled (:mod:`ddmr_mj.mj.single`), and the cascade in it is a *compiled controller*: a kernel
``kernel(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments)`` returning
(tau_r, tau_l, x_e, y_e, theta_e, v, omega, surface_1, surface_2, reference_r, reference_l), its
state in arrays of ``arguments``. Each controller calls the laws' own row kernels
(:mod:`ddmr_mj.core.kernels`), the very functions their batch kernels run on every row: there is no
second copy of any law, and ``tests/test_single.py`` runs every law combination both ways and
asserts the traces are equal, bit for bit.

:func:`compiled_controller` returns the controller of a :class:`~ddmr_mj.core.controllers.Cascade`
whose laws have row kernels (``row_kernel`` and ``gains``) or of a traction-feasible cascade
(:class:`~ddmr_mj.core.feasible.FeasibleCascade` with a compiled reference), or ``None`` for any
other controller (which runs on the batch path).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.feasible.cascade import FeasibleCascade, feasible_step
from ddmr_mj.core.kernels import kernel, matrix_entries

# The columns of a single-robot run's log (ddmr_mj.mj.single.run_steps): the state the controller
# read, its outputs in their order, the torque applied after the limit.
LOG_COLUMNS = ("x", "y", "theta", "right", "left", "tau_r", "tau_l", "x_e", "y_e", "theta_e", "v", "omega")
LOG_COLUMNS += ("s1", "s2", "reference_r", "reference_l", "applied_r", "applied_l")


class CompiledController(Protocol):
    """What the compiled single-robot loop runs (:meth:`ddmr_mj.mj.plant.MujocoPlant.run_single`)."""

    kernel: object  # a kernel: (x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments) -> 11 floats
    arguments: tuple  # its last argument; state in arrays, updated in place

    def reset(self) -> None:
        """Back to the state of a new run."""

    def prepare(self, x: float, y: float, theta: float, right: float, left: float) -> None:
        """Before the loop, with the robot's state at its first sample (may set :attr:`arguments`)."""

    def finish(self) -> None:
        """After the loop: write back what the kernel kept in ``arguments``."""


@kernel
def cascade_step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
    """One step of a :class:`~ddmr_mj.core.controllers.Cascade` for one robot: the outer law's row
    kernel, Eq. (4) and the backward difference of ``Cascade.__call__``, the inner law's row kernel.
    ``arguments``: (outer row kernel, its gains, inner row kernel, its gains, K^-1 entries, period
    [s], ``previous``: the last wheel-speed reference (right, left) [rad/s] and 1 once there is one)."""
    outer, outer_gains, inner, inner_gains, (k00, k01, k10, k11), period, previous = arguments
    v, omega, x_e, y_e, theta_e, s1, s2 = outer(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, *outer_gains)
    reference_r = v * k00 + omega * k01
    reference_l = v * k10 + omega * k11
    if previous[2] > 0:
        acceleration_r = (reference_r - previous[0]) / period
        acceleration_l = (reference_l - previous[1]) / period
    else:
        acceleration_r = acceleration_l = 0.0
    previous[0], previous[1], previous[2] = reference_r, reference_l, 1.0
    tau_r, tau_l = inner(right, left, reference_r, reference_l, acceleration_r, acceleration_l, *inner_gains)
    return tau_r, tau_l, x_e, y_e, theta_e, v, omega, s1, s2, reference_r, reference_l


class CascadeController:
    """A :class:`~ddmr_mj.core.controllers.Cascade` of one robot as a compiled controller (:func:`cascade_step`)."""

    kernel = staticmethod(cascade_step)

    def __init__(self, cascade: Cascade):
        self.previous = np.zeros(3)
        outer, inner = cascade.outer, cascade.inner
        entries = matrix_entries(cascade.params.inverse_kinematics)
        self.arguments = (outer.row_kernel, outer.gains, inner.row_kernel, inner.gains, entries, float(cascade.period))
        self.arguments += (self.previous,)

    def reset(self) -> None:
        self.previous[:] = 0.0

    def prepare(self, x, y, theta, right, left) -> None:
        """Before the first step, with the robot's state (nothing to do)."""

    def finish(self) -> None:
        """After the loop (nothing to write back)."""


class FeasibleController:
    """A :class:`~ddmr_mj.core.feasible.FeasibleCascade` of one robot as a compiled controller: its
    batch kernel's row (:func:`~ddmr_mj.core.feasible.cascade.feasible_step`) on the cascade's own
    arrays. The governor plans its join in :meth:`prepare` (Python, once a run) and gets its clock
    back in :meth:`finish`."""

    kernel = staticmethod(feasible_step)

    def __init__(self, cascade: FeasibleCascade):
        self.cascade = cascade
        self.clock = np.zeros(3)  # (1 if there is a previous command, the governor's time [s], its period [s])
        self.arguments = None

    def reset(self) -> None:
        self.cascade.reset()

    def prepare(self, x, y, theta, right, left) -> None:
        cascade, governor = self.cascade, self.cascade.governor
        if governor.pose is None:
            cascade._start(np.array([[x, y, theta]]), np.array([[right, left]]))
        laws, gains = cascade._inner_rows
        self.clock[:] = (float(governor._has_previous), governor.time, governor.period)
        self.arguments = (
            cascade.constants, governor.pose, governor.velocity, governor.sigma, governor.factor,
            governor._previous_command, self.clock, cascade._correction, governor.reference.row, int(laws[0]),
            *gains[0].tolist(),
        )  # fmt: skip

    def finish(self) -> None:
        governor = self.cascade.governor
        governor._has_previous, governor.time = bool(self.clock[0]), float(self.clock[1])


def compiled_controller(cascade) -> CascadeController | FeasibleController | None:
    """The compiled controller of ``cascade``, or ``None`` where it is neither a Cascade of laws with
    row kernels nor a feasible cascade with a compiled reference (a subclass may change what the
    call does: it runs its own code)."""
    if type(cascade) is FeasibleCascade:  # with a compiled reference (one sampled in Python takes the batch path)
        return FeasibleController(cascade) if cascade.governor.reference.row >= 0 else None
    if type(cascade) is not Cascade:
        return None
    if not all(_runs_its_row_kernel(law) for law in (cascade.outer, cascade.inner)):
        return None
    return CascadeController(cascade)


def _runs_its_row_kernel(law) -> bool:
    """Whether ``law``'s call is the one written beside its row kernel (a subclass that overrides
    ``__call__`` without a row kernel of its own runs its own code, on the batch path)."""
    for klass in type(law).__mro__:
        if "row_kernel" in vars(klass):
            return hasattr(law, "gains")
        if "__call__" in vars(klass):
            return False
    return False
