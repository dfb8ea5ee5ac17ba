"""The closed loop of one MuJoCo robot, compiled whole: read the state, control, limit, step, log.

:meth:`~ddmr_mj.mj.plant.MujocoPlant.run_single` calls :func:`run_steps` for a stretch of steps; it
returns to Python only for what needs Python: a MuJoCo warning to record (or the reset that comes
with one), a torque MuJoCo would not apply, an engine error, the contact measurements, progress.
Each step is the arithmetic of the plant's ``single_state`` and ``single_step`` and of the batch
loop (:func:`ddmr_mj.core.closed_loop.run_closed_loop`), operation for operation, with ``mj_step``
itself called through :class:`~ddmr_mj.mj.native.StepGuard`: the same bits as the batch code
(``tests/test_single.py``, ``tests/test_summary.py``).

The controller is :func:`~ddmr_mj.core.single.controller_step` with the ``arguments`` of a
:class:`~ddmr_mj.core.single.CompiledController`'s robot, its state in their arrays; for a
controller of yours that brings its own compiled step (a ``loop_step``: a
:class:`~ddmr_mj.core.row_controller.RowController`), :func:`loop_for` gives this same loop's code
compiled with that step in place of ``controller_step``.
"""

from __future__ import annotations

import functools
import math
import types

import numba

from ddmr_mj.core.kernels import NAN, clip, kernel
from ddmr_mj.core.plant import MAX_VALUE
from ddmr_mj.core.single import controller_step
from ddmr_mj.mj.native import guarded_step
from ddmr_mj.mj.pose import pose_of_qpos

# Why run_steps returned before ``end``, at step k (its log row written):
DONE = 0  # every step to ``end`` taken
WARNED = 1  # MuJoCo's warning counters moved in step k's mj_step: the plant records them and finishes the step
REFUSED_TORQUE = 2  # step k's torque is not a number MuJoCo would apply: the plant marks the robot diverged
ENGINE_ERROR = 3  # mj_step raised an engine error in step k (StepGuard.error has MuJoCo's message)


@kernel
def run_steps(begin, end, last, offset, arguments, reference_pose, reference_velocity, disturbance, limit, log, snapshots, snapshot_every, robot, seen, state, guard, sensordata, sensor_log, watched):  # fmt: skip
    """Steps ``begin`` to ``end`` of a run whose last sample is ``last``; (next step, :data:`DONE`
    or why it stopped at the step it returns).

    ``robot``: (qpos, qvel, ctrl, qfrc_applied and the warning counters, live views on the MjData;
    the wheels' dofs, actuators, signs and gears (right, left); the base qpos address, axle midpoint
    and heading axis; the timestep [s]). ``seen``: the counts last recorded of the
    warnings ``watched`` (their indices). ``state`` (x,
    y [m] of P, unwrapped yaw [rad], plant time [s], 1 if diverged) is read and written back.
    ``log`` gets :data:`~ddmr_mj.core.single.LOG_COLUMNS` of step k in row k - ``offset``;
    ``sensor_log`` (no rows for none) the live ``sensordata`` after each step, in the same row: the
    sensors of the state the step started from; ``snapshots`` qpos every ``snapshot_every`` steps
    (0: none), in row k // snapshot_every.
    """
    qpos, qvel, ctrl, applied, warnings, dofs, actuators, signs, gears, q, midpoint, heading, timestep = robot
    (dof_r, dof_l), (actuator_r, actuator_l), (sign_r, sign_l), (gear_r, gear_l) = dofs, actuators, signs, gears
    x, y, yaw, time, diverged = state[0], state[1], state[2], state[3], state[4] > 0
    stop, event = end, DONE
    for k in range(begin, end):
        if diverged:
            sx = sy = st = right = left = NAN
        else:
            sx, sy, st, right, left = x, y, yaw, qvel[dof_r] * sign_r, qvel[dof_l] * sign_l
        out = controller_step(
            sx, sy, st, right, left, reference_pose[k, 0], reference_pose[k, 1], reference_pose[k, 2],
            reference_velocity[k, 0], reference_velocity[k, 1], arguments,
        )  # fmt: skip
        applied_r, applied_l = clip(out[0], -limit, limit), clip(out[1], -limit, limit)  # np.clip's numbers
        row = log[k - offset]
        row[0], row[1], row[2], row[3], row[4] = sx, sy, st, right, left
        for j in range(11):
            row[5 + j] = out[j]
        row[16], row[17] = applied_r, applied_l
        if snapshot_every > 0 and k % snapshot_every == 0:
            for j in range(len(qpos)):  # element by element: an array copy compiles its shape checks (seconds)
                snapshots[k // snapshot_every, j] = qpos[j]
        if k >= last:
            continue
        if diverged:
            time += timestep
            continue
        if not (abs(applied_r) <= MAX_VALUE and abs(applied_l) <= MAX_VALUE):  # NaN fails <= too
            stop, event = k, REFUSED_TORQUE
            break
        ctrl[actuator_r], ctrl[actuator_l] = applied_r * sign_r / gear_r, applied_l * sign_l / gear_l
        applied[dof_r], applied[dof_l] = disturbance[k, 0] * sign_r, disturbance[k, 1] * sign_l
        if not guarded_step(guard):
            stop, event = k, ENGINE_ERROR
            break
        if len(sensor_log):
            for j in range(len(sensordata)):
                sensor_log[k - offset, j] = sensordata[j]
        if _moved(warnings, seen, watched):
            stop, event = k, WARNED
            break
        x, y, new_heading = pose_of_qpos(qpos, q, midpoint, heading)
        yaw = yaw + (new_heading - yaw + math.pi) % (2 * math.pi) - math.pi
        time += timestep
    state[0], state[1], state[2], state[3] = x, y, yaw, time
    return stop, event


@kernel
def _moved(counts, seen, watched) -> bool:
    """Whether any of the warning counters ``watched`` differs from its count ``seen``."""
    for j in range(len(watched)):
        if counts[watched[j]] != seen[j]:
            return True
    return False


def loop_for(controller):
    """:func:`run_steps` for ``controller`` (a :class:`~ddmr_mj.core.single.CompiledController`):
    the cached loop of the built-in cascades, or for one with its own ``loop_step`` the same code
    compiled around that step (once per step and process; not cached on disk, the step being in it)."""
    step = getattr(controller, "loop_step", None)
    return run_steps if step is None else _run_steps_around(step)


@functools.cache
def _run_steps_around(step):
    source = run_steps.py_func
    names = dict(source.__globals__, controller_step=step)
    code = types.FunctionType(source.__code__, names, source.__name__, source.__defaults__, source.__closure__)
    return numba.njit(nogil=True)(code)
