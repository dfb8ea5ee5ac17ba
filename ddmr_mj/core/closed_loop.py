"""Closed-loop simulation of a batch of runs: one cascade, one plant, one reference, many starts.

Works through the :class:`~ddmr_mj.core.plant.Plant` interface, so the analytic model and the
MuJoCo robot run the identical loop: at each step the cascade reads the plant's pose and wheel
speeds, its torque is limited to ``torque_limit``, and the plant steps with that torque plus the
disturbance sample of that step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ddmr_mj.core.contract import Observation, control_step
from ddmr_mj.core.digital import DigitalDrive, run_digital_loop
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.outer import OuterCommand
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.plant import MAX_VALUE, Plant, as_batch, refuse_voltage_drive
from ddmr_mj.core.references import ReferenceSamples
from ddmr_mj.core.single import LOG_COLUMNS, compiled_controller
from ddmr_mj.core.traces import Traces, record_divergence

PROGRESS_EVERY = 500  # steps between progress callbacks (also of MujocoPlant.run_single)
_STRETCH = 1024  # steps each robot of a compiled batch runs between records (run_each_compiled)


def start_array(starts) -> np.ndarray:
    """Starts as a (n, 5) array (x, y, theta, v, omega); a 3-number start is at rest."""
    rows = [tuple(float(v) for v in start) for start in starts]
    for row in rows:
        if len(row) not in (3, 5):
            raise DdmrError(f"a start is x,y,theta or x,y,theta,v,omega, got {row}")
        if not all(abs(v) <= MAX_VALUE for v in row):  # NaN fails too
            raise DdmrError(f"a start's numbers must be finite and within +-1e10 (MuJoCo's bound), got {row}")
    return np.array([row + (0.0, 0.0) * (len(row) == 3) for row in rows], dtype=float).reshape(-1, 5)


def simulate(
    plant: Plant,
    cascade,
    reference: ReferenceSamples,
    starts=None,
    disturbance: np.ndarray | None = None,
    *,
    torque_limit: float = float("inf"),
    measure_contacts: bool = False,
    snapshot_every: int | None = None,
    progress: Callable[[int], None] | None = None,
    drive: DigitalDrive | None = None, sensor_seeds=None,
) -> Traces:  # fmt: skip
    """Run ``cascade`` on ``plant`` from each of ``starts`` along ``reference``; every signal recorded.

    Args:
        plant: a batch of robots; its batch size is the number of starts.
        cascade: a controller (:class:`~ddmr_mj.core.contract.Controller`): ``reset()`` before
            the run, then called with an :class:`~ddmr_mj.core.contract.Observation` each period,
            returning the (batch, 2) torque [N m] or a :class:`~ddmr_mj.core.contract.ControlStep`
            (as :class:`~ddmr_mj.core.controllers.Cascade` does, so its signals are recorded too).
        reference: samples spaced by the plant timestep.
        starts: (batch, 3) poses (x [m], y [m], theta [rad]) of robots at rest, or (batch, 5)
            with the initial body velocities (v [m/s], omega [rad/s]) appended. Default: on the
            reference and moving with it.
        disturbance: wheel torque added by the plant at each sample [N m], (T, 2) for every
            robot alike or (T, batch, 2) per robot; default none.
        torque_limit: symmetric limit on the controller's torque [N m].
        measure_contacts: record wheel slip and normal force (MuJoCo plants).
        snapshot_every: record the MuJoCo state every this many steps (for video).
        progress: called with the number of steps done since the last call.
        drive, sensor_seeds: the loop as built (:class:`~ddmr_mj.core.digital.DigitalDrive`) and a
            seed per robot for its sensors (:func:`~ddmr_mj.core.digital.run_digital_loop`); none:
            the ideal loop. The traces then hold the ``estimate``; ``error`` is the true pose's.
    """
    digital = drive is not None and not drive.ideal
    motor = drive.motor if digital else None
    starts, disturbance = _check_inputs(plant, reference, starts, disturbance, torque_limit, motor)
    one = plant.batch_size == 1 and hasattr(plant, "run_single") and not digital
    controller = compiled_controller(cascade, 1, reference) if one else None
    if controller is not None:
        return _simulate_one(
            plant, controller, reference, starts, disturbance, torque_limit, measure_contacts, snapshot_every, progress
        )
    traces = empty_traces(reference.time, plant.batch_size, disturbance, measure_contacts, snapshot_every)
    record, contacts, snapshots = _recorders(traces, plant, measure_contacts, snapshot_every)
    if digital:
        loop = (plant, cascade, reference, starts, disturbance, torque_limit, drive)
        run_digital_loop(*loop, record, _estimate_recorder(traces, drive), contacts, progress, sensor_seeds)
    else:
        run_closed_loop(plant, cascade, reference, starts, disturbance, torque_limit, record, contacts, progress)
    record_divergence(traces, plant)
    if snapshot_every:
        traces.snapshots = np.array(snapshots)
    return traces


def _estimate_recorder(traces: Traces, drive: DigitalDrive):
    """``record_estimate`` of :func:`~ddmr_mj.core.digital.run_digital_loop` into ``traces``: the
    estimate and, where the loop senses, the sensors' true readings."""
    traces.estimate = np.empty_like(traces.pose)
    if drive.senses:
        traces.wheel_angles = np.full_like(traces.wheel_speeds, np.nan)
        traces.gyro_rate = np.full_like(traces.wheel_speeds[:, :, 0], np.nan)

    def record_estimate(k, pose, readings):
        traces.estimate[k] = pose
        if readings is not None:
            traces.wheel_angles[k], traces.gyro_rate[k] = readings

    return record_estimate


def _recorders(traces: Traces, plant, measure_contacts: bool, snapshot_every: int | None):
    """(record, record_contacts or none, the snapshots' list) of :func:`simulate`'s loop, into ``traces``."""
    snapshots = []

    def record(k, pose, speeds, command, wheel_reference, torque_command, torque):
        traces.pose[k], traces.wheel_speeds[k] = pose, speeds
        traces.error[k], traces.command[k], traces.outer_surface[k] = command.error, command.velocity, command.surface
        traces.wheel_reference[k], traces.torque_command[k], traces.torque[k] = wheel_reference, torque_command, torque
        if snapshot_every and k % snapshot_every == 0:
            snapshots.append(plant.snapshot())

    def record_contacts(k):
        traces.slip[k], traces.normal_force[k] = plant.wheel_slip(), plant.wheel_normal_force()

    return record, record_contacts if measure_contacts else None, snapshots


def _simulate_one(
    plant, controller, reference, starts, disturbance, torque_limit, measure_contacts, snapshot_every, progress
):
    """:func:`simulate` for one robot of a plant that runs a compiled controller's whole loop
    (``run_single``, :mod:`ddmr_mj.mj.single`): the same numbers, in compiled code."""
    time = reference.time
    steps = len(time)
    plant.reset(starts[:, :3], apply_2x2(plant.params.inverse_kinematics, starts[:, 3:]))
    controller.reset()
    traces = empty_traces(time, 1, disturbance, measure_contacts, snapshot_every)
    log = np.empty((steps, len(LOG_COLUMNS)))
    snapshots = np.empty(((steps - 1) // snapshot_every + 1, plant.model.nq)) if snapshot_every else None
    plant.run_single(
        controller, reference.pose, reference.velocity, np.ascontiguousarray(disturbance.reshape(steps, 2)),
        torque_limit, log, snapshots=snapshots, snapshot_every=snapshot_every or 0,
        contacts=(traces.slip, traces.normal_force) if measure_contacts else None, progress=progress,
    )  # fmt: skip
    column = {name: log[:, i, None] for i, name in enumerate(LOG_COLUMNS)}
    traces.pose = np.stack([column["x"], column["y"], column["theta"]], axis=-1)
    traces.wheel_speeds = np.stack([column["right"], column["left"]], axis=-1)
    traces.torque_command = np.stack([column["tau_r"], column["tau_l"]], axis=-1)
    traces.torque = np.stack([column["applied_r"], column["applied_l"]], axis=-1)
    traces.error = np.stack([column["x_e"], column["y_e"], column["theta_e"]], axis=-1)
    traces.command = np.stack([column["v"], column["omega"]], axis=-1)
    traces.outer_surface = np.stack([column["s1"], column["s2"]], axis=-1)
    traces.wheel_reference = np.stack([column["reference_r"], column["reference_l"]], axis=-1)
    record_divergence(traces, plant)
    if snapshot_every:
        traces.snapshots = snapshots[:, None, :]
    return traces


def run_closed_loop(
    plant: Plant,
    cascade,
    reference: ReferenceSamples,
    starts: np.ndarray,
    disturbance: np.ndarray,
    torque_limit: float,
    record: Callable,
    record_contacts: Callable[[int], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> None:
    """The loop itself, for callers that keep their own record (:func:`simulate`,
    :func:`ddmr_mj.core.summary.summarize`): checked ``starts`` (batch, 5) and ``disturbance``
    (T, 2) or (T, batch, 2).

    At sample k it calls ``record(k, pose, wheel_speeds, command, wheel_reference,
    torque_command, torque)`` and, where given, ``record_contacts(k)``: before the step for a
    plant that measures its current state, after it for one whose measurements describe the state
    its last step started from (``plant.measures_after_step``, the batched MuJoCo plant; its last
    sample then has none).
    """
    refuse_voltage_drive(plant)
    steps = len(reference.time)
    plant.reset(starts[:, :3], apply_2x2(plant.params.inverse_kinematics, starts[:, 3:]))
    cascade.reset()
    after_step = getattr(plant, "measures_after_step", False)
    # every robot's reference and disturbance at each sample, as read-only views (no copies)
    batch = plant.batch_size
    reference_poses = np.broadcast_to(reference.pose[:, None, :], (steps, batch, 3))
    reference_velocities = np.broadcast_to(reference.velocity[:, None, :], (steps, batch, 2))
    reference_accelerations = np.broadcast_to(reference.acceleration()[:, None, :], (steps, batch, 2))
    if disturbance.ndim == 2:
        disturbance = np.broadcast_to(disturbance[:, None, :], (steps, batch, 2))
    time, period = reference.time, float(plant.timestep)
    for k in range(steps):
        pose, speeds = plant.pose, plant.wheel_speeds
        obs = Observation(
            float(time[k]),
            pose,
            speeds,
            reference_poses[k],
            reference_velocities[k],
            reference_accelerations[k],
            period,
        )
        step = control_step(cascade(obs), obs)
        torque_command, command, wheel_reference = step.torque, step.command, step.wheel_reference
        torque = np.clip(torque_command, -torque_limit, torque_limit)
        record(k, pose, speeds, command, wheel_reference, torque_command, torque)
        step_plant(plant, k, steps, torque, disturbance[k], record_contacts, after_step, progress)


def step_plant(
    plant, k: int, steps: int, plant_input, disturbance, record_contacts, after_step: bool, progress
) -> None:
    """The end of sample ``k`` of a closed loop, after its record: its contacts' record (before the
    step, or after it for a plant whose measurements describe the state its step started from), the
    plant's step under ``plant_input`` and ``disturbance`` (none after the last sample), and the
    progress callback every :data:`PROGRESS_EVERY` samples."""
    if record_contacts and not after_step:
        record_contacts(k)
    if k + 1 < steps:
        plant.step(plant_input, disturbance)
        if record_contacts and after_step:
            record_contacts(k)
    if progress and (k % PROGRESS_EVERY == PROGRESS_EVERY - 1 or k + 1 == steps):
        progress(k % PROGRESS_EVERY + 1)


def run_each_compiled(
    plant,
    controller,
    reference: ReferenceSamples,
    starts: np.ndarray,
    disturbance: np.ndarray,
    torque_limit: float,
    record: Callable,
    on_contacts: Callable | None = None,
    progress: Callable[[int], None] | None = None,
) -> None:
    """:func:`run_closed_loop` for a plant that runs each robot's loop compiled whole (``each_robot``,
    :class:`ddmr_mj.mj.batch.EachRobot`) and a compiled controller of the cascade: the robots run
    :data:`_STRETCH` steps at a time, then ``record`` and ``on_contacts(k, slip, normal_force)``
    get those samples' numbers in the order and with the values :func:`run_closed_loop` gives them
    (memory O(batch), as the loop's)."""
    steps, batch = len(reference.time), plant.batch_size
    plant.reset(starts[:, :3], apply_2x2(plant.params.inverse_kinematics, starts[:, 3:]))
    controller.reset()
    if disturbance.ndim == 2:
        disturbance = np.broadcast_to(disturbance[:, None, :], (steps, batch, 2))
    robots = plant.each_robot(controller, reference.pose, reference.velocity, disturbance, torque_limit)
    stretch = min(_STRETCH, steps)
    logs, sensors = np.empty((batch, stretch, len(LOG_COLUMNS))), np.empty((batch, stretch, plant.model.nsensordata))
    try:
        for begin in range(0, steps, stretch):
            end = min(begin + stretch, steps)
            robots.run(begin, end, logs[:, : end - begin], sensors[:, : end - begin])
            rows = logs.transpose(1, 0, 2)  # (stretch, batch, 18)
            slip, normal_force = plant.contacts_of(sensors.transpose(1, 0, 2)) if on_contacts else (None, None)
            for k in range(begin, end):
                row = rows[k - begin]
                command = OuterCommand(row[:, 10:12], row[:, 7:10], row[:, 12:14])
                record(k, row[:, 0:3], row[:, 3:5], command, row[:, 14:16], row[:, 5:7], row[:, 16:18])
                if on_contacts and k + 1 < steps:  # measured after the step (the state it started from)
                    on_contacts(k, slip[k - begin], normal_force[k - begin])
                if progress and (k % PROGRESS_EVERY == PROGRESS_EVERY - 1 or k + 1 == steps):
                    progress(k % PROGRESS_EVERY + 1)
    finally:  # the robots' states and the controller's handed back, also after an exception
        robots.finish()


def _check_inputs(plant: Plant, reference: ReferenceSamples, starts, disturbance, torque_limit: float, motor=None):
    """(starts (batch, 5), disturbance (T, 2)) with their defaults; one-line errors for what does not fit
    (a plant whose wheels take volts needs a drive with its ``motor``)."""
    if not motor:
        refuse_voltage_drive(plant)  # simulate and summarize alike
    steps = len(reference.time)
    disturbance = np.zeros((steps, 2)) if disturbance is None else np.asarray(disturbance, dtype=float)
    if disturbance.shape not in ((steps, 2), (steps, plant.batch_size, 2)):
        raise DdmrError(
            f"disturbance must have shape ({steps}, 2) or ({steps}, {plant.batch_size}, 2), got {disturbance.shape}"
        )
    if not np.all(np.isfinite(disturbance)):
        raise DdmrError("disturbance must be finite")
    if not np.allclose(np.diff(reference.time), plant.timestep, rtol=1e-9, atol=1e-12):
        raise DdmrError("reference samples must be spaced by the plant timestep")
    if not torque_limit > 0:
        raise DdmrError(f"torque limit must be positive, got {torque_limit}")
    if starts is None:
        starts = [np.concatenate([reference.pose[0], reference.velocity[0]])]
    return as_batch(start_array(np.atleast_2d(starts)), plant.batch_size, 5, "starts"), disturbance


def empty_traces(time, batch, disturbance, measure_contacts, snapshot_every) -> Traces:
    def empty(*shape):
        return np.empty((len(time), batch) + shape)

    return Traces(
        time=time,
        pose=empty(3),
        wheel_speeds=empty(2),
        torque=empty(2),
        diverged_at=np.full(batch, np.nan),
        torque_command=empty(2),
        error=empty(3),
        command=empty(2),
        outer_surface=empty(2),
        wheel_reference=empty(2),
        disturbance=disturbance,
        slip=np.full((len(time), batch, 2), np.nan) if measure_contacts else None,
        normal_force=np.full((len(time), batch, 2), np.nan) if measure_contacts else None,
        snapshot_every=snapshot_every,
    )
