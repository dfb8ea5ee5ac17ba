"""What a sweep keeps of a closed-loop run, accumulated while it runs: memory O(batch), not O(time). Pure NumPy.

:func:`summarize` runs the same loop as :func:`~ddmr_mj.core.closed_loop.simulate` but keeps no
traces: at each sample it adds to running sums and extremes, so that a 10 s run of 10^4 steps and
a 10^3 s one cost the same memory. The numbers are those of the full traces
(``tests/test_summary.py`` computes both):

* the 15 indices: ITSE, IAE, ITAE (trapezoidal on the uniform time grid, as
  :mod:`ddmr_mj.core.metrics`) of theta_e, x_e, y_e and the right and left wheel-speed errors;
* the final posture error, and the time to converge: from when on the position error stays below
  ``position_tolerance`` and the heading error below ``heading_tolerance``
  (:func:`~ddmr_mj.core.metrics.convergence_time`);
* the peak applied torque, and the time during which a wheel's torque exceeded its grip mu N R
  (N measured where the plant measures contacts, the static load otherwise);
* the peak tyre slip after ``slip_grace`` (plants with contacts; NaN otherwise);
* chattering: the total variation of the applied torque sum_k |tau_(k+1) - tau_k| and its
  energy int tau^2 dt (zero-order hold), both summed over the wheels;
* the divergence time (NaN where the run did not diverge).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.closed_loop import _check_inputs, empty_traces, run_closed_loop
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.plant import Plant
from ddmr_mj.core.references import ReferenceSamples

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
    traces: object = None  # the full Traces, where asked for (record_traces)


class _Accumulator:
    def __init__(self, time, batch, grip_coefficient, static_load, tolerances, slip_grace, measured_load):
        self.time = time
        self.dt = np.diff(time, append=time[-1])  # hold of sample k; the last input is never applied
        self.grips = grip_coefficient is not None
        self.grip_coefficient = np.asarray(grip_coefficient if self.grips else (0.0, 0.0), dtype=float)  # mu R [m]
        self.static_load = np.asarray(static_load if static_load is not None else (0.0, 0.0), dtype=float)  # [N]
        self.position_tolerance, self.heading_tolerance = tolerances
        self.slip_grace = slip_grace
        self.measured_load = measured_load  # the grip is judged in record_contacts, on the measured load
        zeros = lambda *shape: np.zeros((batch,) + shape)  # noqa: E731
        self.sums = {index: zeros(5) for index in INDEX_NAMES}
        self.last = None  # (t, signals, |signals|) of the last sample, which the trapezoid weighs by half
        self.last_outside = np.full(batch, -1)
        self.final_error = zeros(3)
        self.peak_torque = zeros()
        self.time_over_grip = zeros()
        self.peak_slip = np.full(batch, np.nan)
        self.torque_variation = zeros()
        self.torque_energy = zeros()
        self.last_torque = None
        self.torque = None

    def record(self, k, pose, speeds, command, wheel_reference, torque_command, torque):
        t = self.time[k]
        error = command.error
        signals = np.concatenate([error[:, 2:3], error[:, :2], wheel_reference - speeds], axis=1)  # (B, 5)
        magnitude = np.abs(signals)
        # Trapezoidal rule on the uniform grid: half weight at both ends (added in result()).
        weight = 0.5 if k == 0 else 1.0
        self.sums["ITSE"] += (weight * t) * (signals * signals)
        self.sums["IAE"] += weight * magnitude if weight != 1.0 else magnitude
        self.sums["ITAE"] += (weight * t) * magnitude
        self.last = (t, signals, magnitude)
        worst = np.maximum(
            np.hypot(error[:, 0], error[:, 1]) / self.position_tolerance,
            np.abs(wrap_angle(error[:, 2])) / self.heading_tolerance,
        )
        outside = ~(worst < 1.0 + 1e-12)  # NaN counts as outside
        self.last_outside[outside] = k
        self.final_error = error
        magnitude = np.abs(torque)
        self.peak_torque = np.fmax(self.peak_torque, np.max(magnitude, axis=1))
        if k + 1 < len(self.time):  # the last sample's torque is never applied
            self.torque_energy += np.sum(torque**2, axis=1) * self.dt[k]
            if self.last_torque is not None:
                self.torque_variation += np.sum(np.abs(torque - self.last_torque), axis=1)
            self.last_torque = torque
            self.torque = magnitude
            if not self.measured_load:
                self.over_grip(k, self.static_load)

    def over_grip(self, k, load):
        """Count sample k's hold where a wheel's |torque| exceeded mu R N for the load N [N]."""
        if not self.grips:
            return
        self.time_over_grip += np.any(self.torque > self.grip_coefficient * load, axis=1) * self.dt[k]

    def record_contacts(self, k, slip, normal_force):
        if k + 1 < len(self.time):
            self.over_grip(k, np.nan_to_num(normal_force, nan=0.0))  # a wheel off the floor has no grip
        if self.time[k] >= self.slip_grace:
            self.peak_slip = np.fmax(self.peak_slip, np.max(slip, axis=1))

    def result(self, diverged_at) -> RunSummaries:
        steps = len(self.time)
        step = (self.time[-1] - self.time[0]) / (steps - 1) if steps > 1 else 0.0
        t, signals, magnitude = self.last
        if steps > 1:  # the last sample: half weight
            self.sums["ITSE"] -= (0.5 * t) * (signals * signals)
            self.sums["IAE"] -= 0.5 * magnitude
            self.sums["ITAE"] -= (0.5 * t) * magnitude
        else:
            self.sums = {name: 0.0 * value for name, value in self.sums.items()}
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
            final_error=np.array(self.final_error, dtype=float),
            converged_at=converged,
            peak_torque=self.peak_torque,
            time_over_grip=self.time_over_grip if self.grips else np.full(len(self.peak_torque), np.nan),
            peak_slip=self.peak_slip,
            torque_variation=self.torque_variation,
            torque_energy=self.torque_energy,
            diverged_at=np.array(diverged_at, dtype=float),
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
    progress=None,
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
    """
    starts, disturbance = _check_inputs(plant, reference, starts, disturbance, torque_limit)
    accumulator = _Accumulator(
        reference.time,
        plant.batch_size,
        grip_coefficient,
        static_load,
        (position_tolerance, heading_tolerance),
        slip_grace,
        measure_contacts,
    )

    record, on_contacts = accumulator.record, accumulator.record_contacts
    traces = None
    if record_traces:
        traces = empty_traces(reference.time, plant.batch_size, disturbance, measure_contacts, None)

        def record(k, pose, speeds, command, wheel_reference, torque_command, torque):
            accumulator.record(k, pose, speeds, command, wheel_reference, torque_command, torque)
            traces.pose[k], traces.wheel_speeds[k], traces.torque[k] = pose, speeds, torque
            traces.error[k], traces.command[k], traces.outer_surface[k] = command.error, command.velocity, command.surface
            traces.wheel_reference[k], traces.torque_command[k] = wheel_reference, torque_command

        def on_contacts(k, slip, normal_force):
            accumulator.record_contacts(k, slip, normal_force)
            traces.slip[k], traces.normal_force[k] = slip, normal_force

    def record_contacts(k):
        on_contacts(k, plant.wheel_slip(), plant.wheel_normal_force())

    run_closed_loop(
        plant,
        cascade,
        reference,
        starts,
        disturbance,
        torque_limit,
        record,
        record_contacts if measure_contacts else None,
        progress,
    )
    result = accumulator.result(plant.diverged_at.copy())
    if traces is not None:
        traces.diverged_at = result.diverged_at.copy()
        result.traces = traces
    return result
