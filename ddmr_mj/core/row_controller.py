"""A controller of yours on the compiled loops: written as one robot's step, compiled by Numba.

A controller the harness only knows by its ``__call__`` runs a step at a time from Python: a few
hundred microseconds a MuJoCo step, most of it the interpreter's and NumPy's fixed costs, where the built-in
cascades run their whole loop compiled (:mod:`ddmr_mj.core.single`, :mod:`ddmr_mj.mj.single`).
A :class:`RowController` opts into that fast path: it is one robot's step, a ``numba.njit``
function of plain numbers, its gains in a float array and its state between steps in another::

    @numba.njit
    def step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
        ...                       # memory: this robot's (n,) float array, kept between steps
        return tau_r, tau_l       # [N m], right, left

    def make(robot, period):
        return dd.RowController(step, gains=[k_1, k_2], memory_size=n)

The arguments are those of an :class:`~ddmr_mj.core.contract.Observation`, one robot's row,
in its units: time [s], pose x, y [m] and theta [rad], wheel speeds right, left [rad/s], the
reference's pose, velocity (v_d [m/s], omega_d [rad/s]) and acceleration (dv_d/dt [m/s^2],
domega_d/dt [rad/s^2]). Wherever the loop is compiled (one MuJoCo robot in ``dd.simulate``, the
sweep's and the scorecard's batches) the harness compiles it with your step in place of the
built-in cascade's; everywhere else :meth:`RowController.__call__` runs the same step on each
row, so both paths give the same bits (``tests/test_row_controller.py``). The loop around your
step is compiled once per process (a second or two: it holds your step, so it is not cached on
disk), for runs of at least :data:`COMPILE_FROM_ROBOT_STEPS` robot-steps, where that pays (a
controller's ``compile_from`` sets its own threshold: 0 compiles for every run); a
shorter run takes the step-by-step path, calling your step on each row (compiled in a batch
kernel for more than :data:`PYTHON_ROWS` rows). Either way the numbers are the same bits.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.contract import Observation
from ddmr_mj.core.errors import DdmrError

__all__ = ["RowController"]

# Runs of fewer robot-steps take the step-by-step path: the compiled loop's 1-2 s of compiling a
# process would cost more than it saves (a step-by-step MuJoCo step costs ~0.3 ms, a compiled one ~15 us).
COMPILE_FROM_ROBOT_STEPS = 20_000
# Up to this many rows, __call__ calls the step row by row from Python (no batch kernel to compile).
PYTHON_ROWS = 8


class RowController:
    """A :class:`~ddmr_mj.core.contract.Controller` made of one robot's compiled step (module docstring).

    Args:
        step: a ``numba.njit`` function ``step(time, x, y, theta, right, left, x_d, y_d, theta_d,
            v_d, omega_d, dv_d, domega_d, gains, memory) -> (tau_r, tau_l)`` [N m].
        gains: the numbers the step reads, a 1-D float array (``gains`` in the step).
        memory_size: the length n of each robot's memory (``memory``, (n,), zeros at the start of
            a run unless :meth:`initial_memory` says otherwise); 0 for a step without state.

    Raises:
        DdmrError: one line where ``step`` is not a Numba-compiled function, ``gains`` not numbers
            (NaN included) or ``memory_size`` not a whole number >= 0.
    """

    def __init__(self, step, gains=(), memory_size: int = 0):
        if not isinstance(step, numba.core.registry.CPUDispatcher) and not (
            numba.config.DISABLE_JIT and callable(step)
        ):
            raise DdmrError(  # (NUMBA_DISABLE_JIT=1 makes numba.njit return the plain function)
                f"a RowController's step must be a numba.njit function, got {type(step).__name__} "
                f"({getattr(step, '__name__', step)!r})"
            )
        try:
            gains = np.array(gains, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as error:
            raise DdmrError(f"a RowController's gains must be numbers: {error}") from None
        if np.any(np.isnan(gains)):  # an infinite limit is a number a step may compare with
            raise DdmrError(f"a RowController's gains must be numbers, not NaN, got {gains.tolist()}")
        if isinstance(memory_size, bool) or not isinstance(memory_size, (int, np.integer)) or memory_size < 0:
            raise DdmrError(f"a RowController's memory_size must be a whole number >= 0, got {memory_size!r}")
        self.step, self.gains, self.memory_size = step, gains, int(memory_size)
        self.memory: np.ndarray | None = None  # (B, n) once a run has started
        self._compile_from: int | None = None

    @property
    def compile_from(self) -> int | None:
        """The least robot-steps of a run that takes the compiled loops (None: :data:`COMPILE_FROM_ROBOT_STEPS`; 0: every run)."""
        return self._compile_from

    @compile_from.setter
    def compile_from(self, value: int | None) -> None:
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0):
            raise DdmrError(f"a RowController's compile_from must be a whole number >= 0 or None, got {value!r}")
        self._compile_from = None if value is None else int(value)

    def initial_memory(self, batch: int) -> np.ndarray:
        """Each robot's memory at the start of a run, (batch, n): zeros (override for other values)."""
        return np.zeros((batch, self.memory_size))

    def reset(self) -> None:
        """A new run: the memory is made again at its first step."""
        self.memory = None

    def start(self, batch: int) -> np.ndarray:
        """The memory of a run of ``batch`` robots, made at its first step (checked: (batch, n) numbers)."""
        if self.memory is None or len(self.memory) != batch:
            memory = np.asarray(self.initial_memory(batch))
            if memory.shape != (batch, self.memory_size) or not np.issubdtype(memory.dtype, np.number):
                raise DdmrError(
                    f"a RowController's initial_memory({batch}) must be a ({batch}, {self.memory_size}) array "
                    f"of numbers, got {memory.dtype} {memory.shape}"
                )
            self.memory = kernels.rows_of(memory)
        return self.memory

    def __call__(self, obs: Observation) -> np.ndarray:
        """The step on every robot of ``obs``: torque (B, 2) [N m]."""
        memory = self.start(len(obs.pose))
        arrays = (obs.pose, obs.wheel_speeds, obs.reference_pose, obs.reference_velocity, obs.reference_acceleration)
        pose, speeds, reference_pose, reference_velocity, acceleration = map(kernels.rows_of, arrays)
        if len(pose) > PYTHON_ROWS:
            rows = batch_kernel(self.step)
            return rows(
                float(obs.time), pose, speeds, reference_pose, reference_velocity, acceleration, self.gains, memory
            )
        out = np.empty((len(pose), 2))
        for i in range(len(pose)):  # the same machine code as the batch kernel's call: the same bits
            out[i] = self.step(
                float(obs.time), *pose[i].tolist(), *speeds[i].tolist(), *reference_pose[i].tolist(),
                *reference_velocity[i].tolist(), *acceleration[i].tolist(), self.gains, memory[i],
            )  # fmt: skip
        return out


@functools.cache
def batch_kernel(step):
    """The loop of ``step`` over a batch's rows, compiled for that step (not cached on disk: the
    step is in its code)."""

    @numba.njit(nogil=True)
    def rows(time, pose, speeds, reference_pose, reference_velocity, reference_acceleration, gains, memory):
        out = np.empty((len(pose), 2))
        for i in range(len(pose)):
            out[i, 0], out[i, 1] = step(
                time, pose[i, 0], pose[i, 1], pose[i, 2], speeds[i, 0], speeds[i, 1], reference_pose[i, 0],
                reference_pose[i, 1], reference_pose[i, 2], reference_velocity[i, 0], reference_velocity[i, 1],
                reference_acceleration[i, 0], reference_acceleration[i, 1], gains, memory[i],
            )  # fmt: skip
        return out

    return rows


@functools.cache
def loop_step(step):
    """``step`` as the compiled loops call a controller (:func:`ddmr_mj.core.single.controller_step`'s
    arguments and outputs), for the ``arguments`` of :meth:`RowLoop.arguments`: the posture error
    (12) recorded as :func:`~ddmr_mj.core.contract.control_step` records it for a bare torque, the
    command and wheel-speed reference NaN."""
    nan = kernels.NAN

    @numba.njit(nogil=True)
    def controller_step(x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, arguments):
        gains, memory, clock, time, acceleration = arguments
        k = int(clock[0])
        clock[0] = k + 1.0
        tau_r, tau_l = step(
            time[k], x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, acceleration[k, 0],
            acceleration[k, 1], gains, memory,
        )  # fmt: skip
        x_e, y_e, theta_e = kernels.posture_error(x, y, theta, x_d, y_d, theta_d)
        return float(tau_r), float(tau_l), x_e, y_e, theta_e, nan, nan, nan, nan, nan, nan

    return controller_step


class RowLoop:
    """A :class:`RowController` of ``batch`` robots as a compiled controller
    (:class:`~ddmr_mj.core.single.CompiledController`) on ``reference``'s samples: its
    :attr:`loop_step` is what the compiled loops call in place of the built-in cascades' step.
    Each robot's clock counts its steps (the loops call a robot's step once per sample, in order)."""

    def __init__(self, controller: RowController, batch: int, reference):
        self.controller, self.batch = controller, batch
        self.loop_step = loop_step(controller.step)
        self.clocks = np.zeros((batch, 1))
        self.time = np.ascontiguousarray(reference.time, dtype=np.float64)
        self.acceleration = kernels.rows_of(reference.acceleration())

    def reset(self) -> None:
        self.controller.reset()
        self.clocks[:] = 0.0

    def prepare(self, states: np.ndarray) -> None:
        self.controller.start(self.batch)

    def arguments(self, row: int) -> tuple:
        return self.controller.gains, self.controller.memory[row], self.clocks[row], self.time, self.acceleration

    def finish(self) -> None:
        """Nothing to write back: the memory was updated in place."""
