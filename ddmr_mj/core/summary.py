"""What a sweep keeps of a closed-loop run, accumulated while it runs: memory O(batch), not O(time). Pure NumPy.

:func:`summarize` runs the same loop as :func:`~ddmr_mj.core.closed_loop.simulate` but keeps no
traces: it buffers a chunk of samples (128) and folds each full chunk into running sums and
extremes, so that a 10 s run of 10^4 steps and a 10^3 s one cost the same memory. The numbers are those of the full traces
(``tests/test_summary.py`` computes both):

* the 15 indices: ITSE, IAE, ITAE (trapezoidal on the uniform time grid, as
  :mod:`ddmr_mj.core.metrics`) of theta_e, x_e, y_e and the right and left wheel-speed errors;
* the final posture error, and the time to converge: from when on the position error stays below
  ``position_tolerance`` and the heading error below ``heading_tolerance``
  (:func:`~ddmr_mj.core.metrics.convergence_time`);
* the peak torque given to the plant (the samples whose torque is applied), and the time during which a wheel's torque exceeded its grip mu N R
  (N measured where the plant measures contacts, the static load otherwise);
* the peak tyre slip after ``slip_grace`` (plants with contacts; NaN otherwise);
* chattering: the total variation of the applied torque sum_k |tau_(k+1) - tau_k| and its
  energy int tau^2 dt (zero-order hold), both summed over the wheels;
* the divergence time (NaN where the run did not diverge).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.closed_loop import _check_inputs, empty_traces, run_closed_loop, run_each_compiled
from ddmr_mj.core.digital import run_digital_loop
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.plant import Plant
from ddmr_mj.core.references import ReferenceSamples
from ddmr_mj.core.single import compiled_controller
from ddmr_mj.core.traces import Traces, record_divergence

SIGNALS = ("theta", "x", "y", "right", "left")
INDEX_NAMES = ("ITSE", "IAE", "ITAE")


@dataclasses.dataclass
class RunSummaries:
    """Per-robot results of a batch; every array has the batch as its first axis."""

    indices: dict[str, dict[str, np.ndarray]]  # signal -> index -> (B,)
    final_error: np.ndarray  # (B, 3): x_e [m], y_e [m], theta_e [rad] at the last sample
    converged_at: np.ndarray  # (B,) [s], inf where the run ends outside the tolerances
    peak_torque: np.ndarray  # (B,) [N m]
    time_over_grip: np.ndarray  # (B,) [s]
    peak_slip: np.ndarray  # (B,) [m/s], NaN without contact measurements
    torque_variation: np.ndarray  # (B,) [N m]
    torque_energy: np.ndarray  # (B,) [N^2 m^2 s]
    diverged_at: np.ndarray  # (B,) [s], NaN where it did not diverge
    diverged_reason: tuple[str | None, ...] = ()  # (B,) why (none where it did not diverge)
    traces: object = None  # the full Traces, where asked for (record_traces)
    path: np.ndarray | None = None  # (B, K, 2) x, y [m] every path_every samples, where asked for


def _over_time(values: np.ndarray) -> np.ndarray:
    """The sum over the first axis (time), sample after sample for each robot.

    A cumulative sum is sequential whatever the array's layout, so a robot's sums do not depend on
    the batch it ran in; ``np.sum`` is not (it adds pairwise along a contiguous axis, which a batch
    of one makes the time axis) and neither is ``einsum`` (BLAS blocks by size).
    """
    if len(values) == 0:
        return np.zeros(values.shape[1:])
    return np.cumsum(values, axis=0)[-1]


class _Accumulator:
    """Buffers each sample's signals for ``CHUNK`` samples, then reduces the chunk at once: the
    per-step cost is a few row copies, and the reductions run on (CHUNK, B, ...) arrays."""

    CHUNK = 128

    def __init__(self, time, batch, grip_coefficient, static_load, tolerances, slip_grace, measured_load, path_every=0):
        self.time = time
        self.path_every = path_every
        self.path = np.full((batch, (len(time) - 1) // path_every + 1, 2), np.nan) if path_every else None
        self.steps = len(time)
        self.dt = np.diff(time, append=time[-1])  # hold of sample k; the last input is never applied
        # trapezoidal weights of the uniform grid: half at both ends
        self.weight = np.ones(self.steps)
        self.weight[[0, -1]] = 0.5 if self.steps > 1 else 0.0
        self.grips = grip_coefficient is not None
        self.grip_coefficient = np.asarray(grip_coefficient if self.grips else (0.0, 0.0), dtype=float)  # mu R [m]
        self.static_load = np.asarray(static_load if static_load is not None else (0.0, 0.0), dtype=float)  # [N]
        self.position_tolerance, self.heading_tolerance = tolerances
        self.slip_grace = slip_grace
        self.measured_load = measured_load  # the grip is judged on the measured load
        chunk = min(self.CHUNK, self.steps)
        self.signals = np.full((chunk, batch, 5), np.nan)  # theta_e, x_e, y_e, right and left wheel errors
        self.position = np.full((chunk, batch), np.nan)  # |(x_e, y_e)| [m]
        self.torque = np.full((chunk, batch, 2), np.nan)
        self.slip = np.full((chunk, batch, 2), np.nan)
        self.load = np.full((chunk, batch, 2), np.nan)
        self.start = 0  # first sample of the buffered chunk
        zeros = lambda *shape: np.zeros((batch,) + shape)  # noqa: E731
        self.sums = {index: zeros(5) for index in INDEX_NAMES}
        self.last_outside = np.full(batch, -1)
        self.final_error = np.full((batch, 3), np.nan)
        self.peak_torque = zeros()
        self.time_over_grip = zeros()
        self.peak_slip = np.full(batch, np.nan)
        self.torque_variation = zeros()
        self.torque_energy = zeros()
        self.previous_torque = None  # the last applied torque of the chunk before

    def record(self, k, pose, speeds, command, wheel_reference, torque_command, torque):
        i = k - self.start
        if i == len(self.signals):  # the buffer is full: samples start .. k - 1 are complete
            self._reduce(len(self.signals))
            i = 0
        error = command.error
        signals = self.signals[i]
        signals[:, 0], signals[:, 1:3] = error[:, 2], error[:, :2]
        np.subtract(wheel_reference, speeds, out=signals[:, 3:])
        self.position[i] = np.hypot(error[:, 0], error[:, 1])
        self.torque[i] = torque
        if self.path is not None and k % self.path_every == 0:
            self.path[:, k // self.path_every] = pose[:, :2]
        if k + 1 == self.steps:
            self.final_error = np.array(error, dtype=float)

    def record_contacts(self, k, slip, normal_force):
        i = k - self.start
        self.slip[i], self.load[i] = slip, normal_force

    def _reduce(self, count: int) -> None:
        """Fold samples start .. start + count - 1 of the buffer into the sums and extremes."""
        rows = slice(self.start, self.start + count)
        time, weight, dt = self.time[rows], self.weight[rows], self.dt[rows]
        signals, torque = self.signals[:count], self.torque[:count]
        magnitude = np.abs(signals)
        timed = (weight * time)[:, None, None]
        self.sums["ITSE"] += _over_time(timed * (signals * signals))
        self.sums["IAE"] += _over_time(weight[:, None, None] * magnitude)
        self.sums["ITAE"] += _over_time(timed * magnitude)
        worst = np.maximum(
            self.position[:count] / self.position_tolerance,
            np.abs(wrap_angle(signals[:, :, 0])) / self.heading_tolerance,
        )
        outside = ~(worst < 1.0 + 1e-12)  # NaN counts as outside
        any_outside = outside.any(axis=0)
        last = count - 1 - np.argmax(outside[::-1], axis=0)
        self.last_outside = np.where(any_outside, self.start + last, self.last_outside)
        applied = count if self.start + count < self.steps else count - 1  # the last sample's torque is never applied
        held = torque[:applied]
        if applied:
            self.peak_torque = np.fmax(self.peak_torque, np.fmax.reduce(np.abs(held), axis=(0, 2)))
        squared = held[:, :, 0] * held[:, :, 0] + held[:, :, 1] * held[:, :, 1]
        self.torque_energy += _over_time(dt[:applied, None] * squared)
        if applied:
            with_previous = held if self.previous_torque is None else np.concatenate([self.previous_torque[None], held])
            change = np.abs(np.diff(with_previous, axis=0))
            self.torque_variation += _over_time(change[:, :, 0] + change[:, :, 1])
            self.previous_torque = held[-1].copy()
            if self.grips:
                load = np.nan_to_num(self.load[:applied], nan=0.0) if self.measured_load else self.static_load
                over = np.any(np.abs(held) > self.grip_coefficient * load, axis=2)  # a wheel off the floor has no grip
                self.time_over_grip += _over_time(dt[:applied, None] * over)
        late = time >= self.slip_grace
        if late.any():
            self.peak_slip = np.fmax(self.peak_slip, np.fmax.reduce(self.slip[:count][late], axis=(0, 2)))
        self.slip[:] = np.nan
        self.load[:] = np.nan
        self.start += count

    def result(self, diverged_at, diverged_reason=()) -> RunSummaries:
        self._reduce(self.steps - self.start)
        steps = self.steps
        step = (self.time[-1] - self.time[0]) / (steps - 1) if steps > 1 else 0.0
        converged = np.where(
            self.last_outside < 0,
            self.time[0],
            np.where(self.last_outside >= steps - 1, np.inf, self.time[np.minimum(self.last_outside + 1, steps - 1)]),
        )
        indices = {
            signal: {name: step * self.sums[name][:, i] for name in INDEX_NAMES} for i, signal in enumerate(SIGNALS)
        }
        return RunSummaries(
            indices=indices,
            final_error=self.final_error,
            converged_at=converged,
            peak_torque=self.peak_torque,
            time_over_grip=self.time_over_grip if self.grips else np.full(len(self.peak_torque), np.nan),
            peak_slip=self.peak_slip,
            torque_variation=self.torque_variation,
            torque_energy=self.torque_energy,
            diverged_at=np.array(diverged_at, dtype=float),
            diverged_reason=tuple(diverged_reason),
            path=self.path,
        )


def summarize(
    plant: Plant,
    cascade,
    reference: ReferenceSamples,
    starts,
    disturbance=None,
    *,
    torque_limit: float = float("inf"),
    grip_coefficient=None,
    static_load=None,
    position_tolerance: float = 0.01,
    heading_tolerance: float = 0.01,
    slip_grace: float = 0.1,
    measure_contacts: bool = False,
    record_traces: bool = False,
    path_every: int = 0,
    progress=None,
    drive=None,
    sensor_seeds=None,
) -> RunSummaries:
    """Run the closed loop like :func:`~ddmr_mj.core.closed_loop.simulate` and keep only its summary.

    Args:
        grip_coefficient: mu R of each wheel [m]: its grip is mu R N [N m]; none: no grip check
            (``time_over_grip`` is NaN).
        static_load: each wheel's normal force at rest [N], for plants that do not measure it.
        position_tolerance, heading_tolerance: converged within these [m], [rad].
        slip_grace: slip is judged from this time on [s] (the contacts settle).
        measure_contacts: read slip and normal force from the plant (MuJoCo plants).
        record_traces: also keep every signal (``.traces``), from the same loop: the summary's
            numbers are the same either way.
        path_every: also keep each robot's x, y every this many samples (``.path``); 0: none.
        drive, sensor_seeds: the loop as built (:class:`~ddmr_mj.core.digital.DigitalDrive`) and one
            :class:`numpy.random.SeedSequence` per robot for its sensors, as
            :func:`~ddmr_mj.core.digital.run_digital_loop` takes them; none: the ideal loop.
    """
    digital = drive is not None and not drive.ideal
    motor = drive.motor if digital else None
    starts, disturbance = _check_inputs(plant, reference, starts, disturbance, torque_limit, motor)
    tolerances = (position_tolerance, heading_tolerance)
    accumulator = _Accumulator(
        reference.time, plant.batch_size, grip_coefficient, static_load, tolerances, slip_grace, measure_contacts, path_every
    )  # fmt: skip

    traces = None
    if record_traces:
        traces = empty_traces(reference.time, plant.batch_size, disturbance, measure_contacts, None)
    record, on_contacts = _recorders(accumulator, traces)

    loop = (plant, cascade, reference, starts, disturbance, torque_limit, record)
    _run(loop, on_contacts if measure_contacts else None, progress, drive if digital else None, sensor_seeds)
    result = accumulator.result(plant.diverged_at.copy(), plant.diverged_reason)
    if traces is not None:
        record_divergence(traces, plant)
        result.traces = traces
    return result


def _run(loop: tuple, on_contacts, progress, drive, sensor_seeds) -> None:
    """The loop of :func:`summarize`: under ``drive`` (the loop as built), else every robot's loop
    compiled whole where the plant and the controller can, else the loop in Python; ``on_contacts(k,
    slip, normal_force)``: the contacts' record, or none."""
    plant, cascade, reference, starts, disturbance, torque_limit, record = loop

    def record_contacts(k):
        on_contacts(k, plant.wheel_slip(), plant.wheel_normal_force())

    contacts = record_contacts if on_contacts else None
    if drive is not None:
        run_digital_loop(*loop[:6], drive, record, None, contacts, progress, sensor_seeds)
        return
    controller = compiled_controller(cascade, plant.batch_size, reference) if hasattr(plant, "each_robot") else None
    if controller is not None:  # every robot's loop compiled whole, then the same records
        run_each_compiled(
            plant, controller, reference, starts, disturbance, torque_limit, record, on_contacts, progress
        )
    else:
        run_closed_loop(*loop, contacts, progress)


def _recorders(accumulator: _Accumulator, traces: Traces | None):
    """(record of a step, record of its contacts) that feed the accumulator and, given, the traces."""
    if traces is None:
        return accumulator.record, accumulator.record_contacts

    def record(k, pose, speeds, command, wheel_reference, torque_command, torque):
        accumulator.record(k, pose, speeds, command, wheel_reference, torque_command, torque)
        traces.pose[k], traces.wheel_speeds[k], traces.torque[k] = pose, speeds, torque
        traces.error[k], traces.command[k], traces.outer_surface[k] = command.error, command.velocity, command.surface
        traces.wheel_reference[k], traces.torque_command[k] = wheel_reference, torque_command

    def record_contacts(k, slip, normal_force):
        accumulator.record_contacts(k, slip, normal_force)
        traces.slip[k], traces.normal_force[k] = slip, normal_force

    return record, record_contacts
