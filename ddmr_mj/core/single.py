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

import numba
import numpy as np
from numba.extending import overload

from ddmr_mj.core import row_controller
from ddmr_mj.core.controllers import (
    Cascade,
    corrected_outer_row,
    gftsmc_inner_row,
    paper_outer_row,
    smc_inner_row,
)
from ddmr_mj.core.feasible.cascade import FeasibleCascade, feasible_step
from ddmr_mj.core.kernels import kernel, matrix_entries
from ddmr_mj.core.row_controller import RowController, RowLoop

# The columns of a single-robot run's log (ddmr_mj.mj.single.run_steps): the state the controller
# read, its outputs in their order, the torque applied after the limit.
LOG_COLUMNS = ("x", "y", "theta", "right", "left", "tau_r", "tau_l", "x_e", "y_e", "theta_e", "v", "omega")
LOG_COLUMNS += ("s1", "s2", "reference_r", "reference_l", "applied_r", "applied_l")


class CompiledController(Protocol):
    """What the compiled loops run (:meth:`ddmr_mj.mj.plant.MujocoPlant.run_single`,
    :class:`ddmr_mj.mj.batch.EachRobot`): one cascade for a batch of robots, each robot's
    loop run on its own through :func:`controller_step` with :meth:`arguments` of its row."""

    def reset(self) -> None:
        """Back to the state of a new run."""

    def prepare(self, states: np.ndarray) -> None:
        """Before the loops, with every robot's state (x, y, theta, right, left) at the first sample, (B, 5)."""

    def arguments(self, row: int) -> tuple:
        """:func:`controller_step`'s last argument for robot ``row``: its state in arrays, updated in place."""

    def finish(self) -> None:
        """After the loops: write back what the kernel kept in the arguments."""


# The laws a compiled cascade can run, by number. Kernels are chosen by number rather than handed to
# a kernel: a kernel in a compiled signature cannot be cached on disk (Numba pickles it by value and
# the copy it loads is another function).
OUTER_ROWS = (paper_outer_row, corrected_outer_row)
INNER_ROWS = (gftsmc_inner_row, smc_inner_row)
_CASCADE_ARGUMENTS = 7  # the length of cascade_step's arguments (feasible_step's: 15)


@kernel
def _outer_row(law, x, y, theta, x_d, y_d, theta_d, v_d, omega_d, g):
    if law == 0:
        return paper_outer_row(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, g[0], g[1], g[2])
    return corrected_outer_row(x, y, theta, x_d, y_d, theta_d, v_d, omega_d, g[0], g[1], g[2], g[3])


@kernel
def _inner_row(law, right, left, reference_r, reference_l, acceleration_r, acceleration_l, g):
    m00, m01, m10, m11, coefficient, eq33 = g[0], g[1], g[2], g[3], g[4], g[5] != 0.0
    if law == 0:
        return gftsmc_inner_row(
            right, left, reference_r, reference_l, acceleration_r, acceleration_l, m00, m01, m10, m11, coefficient,
            eq33, g[6], g[7], g[8],
        )  # fmt: skip
    return smc_inner_row(
        right, left, reference_r, reference_l, acceleration_r, acceleration_l, m00, m01, m10, m11, coefficient, eq33,
        g[6],
    )  # fmt: skip


@kernel
def cascade_step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
    """One step of a :class:`~ddmr_mj.core.controllers.Cascade` for one robot: the outer law's row
    kernel, Eq. (4) and the backward difference of ``Cascade.__call__``, the inner law's row kernel.
    ``arguments``: (outer law's number in :data:`OUTER_ROWS`, its gains, inner law's number in
    :data:`INNER_ROWS`, its gains (float arrays), K^-1 entries, period [s], ``previous``: the last
    wheel-speed reference (right, left) [rad/s] and 1 once there is one)."""
    outer, outer_gains, inner, inner_gains, (k00, k01, k10, k11), period, previous = arguments
    v, omega, x_e, y_e, theta_e, s1, s2 = _outer_row(outer, x, y, theta, x_d, y_d, theta_d, v_d, omega_d, outer_gains)
    reference_r = v * k00 + omega * k01
    reference_l = v * k10 + omega * k11
    if previous[2] > 0:
        acceleration_r = (reference_r - previous[0]) / period
        acceleration_l = (reference_l - previous[1]) / period
    else:
        acceleration_r = acceleration_l = 0.0
    previous[0], previous[1], previous[2] = reference_r, reference_l, 1.0
    tau_r, tau_l = _inner_row(inner, right, left, reference_r, reference_l, acceleration_r, acceleration_l, inner_gains)
    return tau_r, tau_l, x_e, y_e, theta_e, v, omega, s1, s2, reference_r, reference_l


def controller_step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
    """The step of a compiled controller: :func:`cascade_step` for a cascade's ``arguments``,
    :func:`~ddmr_mj.core.feasible.cascade.feasible_step` for a feasible cascade's (they differ in
    length). Returns (tau_r, tau_l, x_e, y_e, theta_e, v, omega, surface_1, surface_2, reference_r,
    reference_l). In compiled code the choice is made when the caller compiles (:func:`_choose`),
    so that a loop compiles only the controller it runs."""
    step = cascade_step if len(arguments) == _CASCADE_ARGUMENTS else feasible_step
    return step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments)


@overload(controller_step)
def _choose(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
    step = cascade_step if len(arguments) == _CASCADE_ARGUMENTS else feasible_step

    def chosen(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
        return step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments)

    return chosen


class CascadeController:
    """A :class:`~ddmr_mj.core.controllers.Cascade` of ``batch`` robots as a compiled controller (:func:`cascade_step`)."""

    def __init__(self, cascade: Cascade, batch: int = 1):
        outer, inner = cascade.outer, cascade.inner
        self.previous = np.zeros((batch, 3))
        self._laws = (
            OUTER_ROWS.index(outer.row_kernel), np.array(outer.gains, dtype=float),
            INNER_ROWS.index(inner.row_kernel), np.array(inner.gains, dtype=float),
            matrix_entries(cascade.params.inverse_kinematics), float(cascade.period),
        )  # fmt: skip

    def reset(self) -> None:
        self.previous[:] = 0.0

    def prepare(self, states: np.ndarray) -> None:
        """Nothing to do before the first step."""

    def arguments(self, row: int) -> tuple:
        return self._laws + (self.previous[row],)

    def finish(self) -> None:
        """Nothing to write back."""


class FeasibleController:
    """A :class:`~ddmr_mj.core.feasible.FeasibleCascade` of ``batch`` robots as a compiled controller:
    its batch kernel's row (:func:`~ddmr_mj.core.feasible.cascade.feasible_step`) on the cascade's
    own arrays. The governor plans every robot's join in :meth:`prepare` (one compiled call) and gets
    its clock back in :meth:`finish`; each robot's loop keeps a copy of the clock, started at
    ``start_time`` [s] (the reference's first sample, as the batch path's first observation)."""

    def __init__(self, cascade: FeasibleCascade, batch: int = 1, start_time: float = 0.0):
        self.cascade, self.start_time = cascade, float(start_time)
        self.clocks = np.zeros((batch, 3))  # per robot: (1 if there is a previous command, time [s], period [s])

    def reset(self) -> None:
        self.cascade.reset()

    def prepare(self, states: np.ndarray) -> None:
        cascade, governor = self.cascade, self.cascade.governor
        if governor.pose is None:
            cascade._start(states[:, :3], states[:, 3:], self.start_time)
        self.clocks[:] = (float(governor._has_previous), governor.time, governor.period)

    def arguments(self, row: int) -> tuple:
        cascade, governor = self.cascade, self.cascade.governor
        laws, gains = cascade._inner_rows
        return (
            cascade.constants, governor.pose, governor.velocity, governor.sigma, governor.factor,
            governor._previous_command, self.clocks[row], cascade._correction, governor.reference.row, row,
            int(laws[row]), *gains[row].tolist(),
        )  # fmt: skip

    def finish(self) -> None:
        governor = self.cascade.governor
        governor._has_previous, governor.time = bool(self.clocks[0, 0]), float(self.clocks[0, 1])


def compiled_controller(
    cascade, batch: int = 1, reference=None
) -> CascadeController | FeasibleController | RowLoop | None:
    """The compiled controller of ``cascade`` for ``batch`` robots on ``reference`` (its
    :class:`~ddmr_mj.core.references.ReferenceSamples`), or ``None`` where it is neither a
    Cascade of the laws of :data:`OUTER_ROWS` and :data:`INNER_ROWS`, nor a feasible cascade with a
    compiled reference, nor a :class:`~ddmr_mj.core.row_controller.RowController` on a run long
    enough to pay for compiling its loop (``compile_from``, :data:`~ddmr_mj.core.row_controller.COMPILE_FROM_ROBOT_STEPS`) (a subclass may
    change what the call does: it runs its own code); ``None`` for every cascade where
    ``NUMBA_DISABLE_JIT=1`` (the loop calls MuJoCo's C step, which needs compiled code)."""
    if numba.config.DISABLE_JIT:
        return None
    if isinstance(cascade, RowController):  # yours, opted in: its step in the loop (ddmr_mj.mj.single.loop_for)
        runs_its_step = type(cascade).__call__ is RowController.__call__ and reference is not None
        least = row_controller.COMPILE_FROM_ROBOT_STEPS if cascade.compile_from is None else cascade.compile_from
        pays = runs_its_step and len(reference.time) * batch >= least
        return RowLoop(cascade, batch, reference) if pays else None
    if type(cascade) is FeasibleCascade:  # with a compiled reference (one sampled in Python takes the batch path)
        if cascade.governor.reference.row < 0:
            return None
        return FeasibleController(cascade, batch, 0.0 if reference is None else float(reference.time[0]))
    if type(cascade) is not Cascade:
        return None
    if not all(_runs_its_row_kernel(law, rows) for law, rows in ((cascade.outer, OUTER_ROWS), (cascade.inner, INNER_ROWS))):  # fmt: skip
        return None
    return CascadeController(cascade, batch)


def _runs_its_row_kernel(law, rows: tuple) -> bool:
    """Whether ``law``'s call is the one written beside its row kernel, one of ``rows`` (a subclass that
    overrides ``__call__`` or the batch kernel ``_rows`` it runs, without a row kernel of its own,
    runs its own code, on the batch path)."""
    for klass in type(law).__mro__:
        if "row_kernel" in vars(klass):
            return hasattr(law, "gains") and any(law.row_kernel is row for row in rows)
        if "__call__" in vars(klass) or "_rows" in vars(klass):
            return False
    return False
