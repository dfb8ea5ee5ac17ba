"""The one record of a simulated batch, open or closed loop. Pure NumPy.

Arrays are sampled on the plant's time grid and shaped (T, batch, ...): T samples, one robot
per batch row. Sample k holds the state at ``time[k]`` and the input applied from there to
``time[k + 1]`` (the last input row repeats or is never applied). Closed-loop fields are ``None``
for an open-loop run; contact fields are ``None`` where the plant does not measure them.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class Traces:
    time: np.ndarray  # (T,) [s]
    pose: np.ndarray  # (T, B, 3): x [m], y [m], theta [rad] of P
    wheel_speeds: np.ndarray  # (T, B, 2) [rad/s]
    torque: np.ndarray  # (T, B, 2) wheel torque given to the plant [N m] (after any limit)
    diverged_at: np.ndarray  # (B,) [s], NaN where the run did not diverge
    # closed loop
    torque_command: np.ndarray | None = None  # (T, B, 2) controller output before the limit [N m]
    error: np.ndarray | None = None  # (T, B, 3) posture error (12): x_e [m], y_e [m], theta_e [rad]
    command: np.ndarray | None = None  # (T, B, 2) outer command v [m/s], omega [rad/s]
    outer_surface: np.ndarray | None = None  # (T, B, 2) the outer sliding variables
    wheel_reference: np.ndarray | None = None  # (T, B, 2) wheel-speed reference [rad/s]
    disturbance: np.ndarray | None = None  # (T, 2) disturbance torque [N m] for every robot, or (T, B, 2) per robot
    # measured by plants that have contacts (MuJoCo)
    slip: np.ndarray | None = None  # (T, B, 2) tyre slip speed [m/s]
    normal_force: np.ndarray | None = None  # (T, B, 2) floor normal force on each wheel [N]
    snapshots: np.ndarray | None = None  # (frames, B, nq) MuJoCo qpos every ``snapshot_every`` steps
    snapshot_every: int | None = None
    diverged_reason: tuple[str | None, ...] | None = None  # (B,) why a run diverged (none where it did not)
    # (T, B, 3) the estimate of the last control sample (a loop as built): what the controller saw,
    # or with ``predict`` the pose it carried forward from
    estimate: np.ndarray | None = None
    # the sensors' true readings at the last control sample (held), before quantisation and noise,
    # the plant's own (a loop that senses): the wheels' angles (T, B, 2) [rad] as the encoders'
    # shafts turned, and the chassis's yaw rate (T, B) [rad/s] as the gyro's axis sees it
    wheel_angles: np.ndarray | None = None
    gyro_rate: np.ndarray | None = None
    warnings: tuple[dict, ...] | None = None  # MuJoCo's warnings: robot, warning, first_s, last_s, count (MujocoPlant)

    @property
    def wheel_speed_error(self) -> np.ndarray:
        """e = w_d - w [rad/s], (T, B, 2) (closed loop only)."""
        return self.wheel_reference - self.wheel_speeds


def record_divergence(traces: Traces, plant) -> None:
    """Copy the plant's divergence record (times, reasons, MuJoCo warnings) into ``traces``."""
    traces.diverged_at = plant.diverged_at.copy()
    traces.diverged_reason = tuple(plant.diverged_reason)
    warnings = getattr(plant, "warnings", None)
    traces.warnings = None if warnings is None else tuple(dict(w) for w in warnings)


def divergence(traces: Traces, i: int, plant: str) -> dict | None:
    """Robot ``i``'s divergence: when [s], on which plant, why, and its last state that is a result
    (the sample before ``diverged_at``: pose x, y [m], theta [rad], wheel speeds [rad/s]); none if it ran to the end."""
    at = float(traces.diverged_at[i])
    if np.isnan(at):
        return None
    half_step = 0.5 * (traces.time[1] - traces.time[0]) if len(traces.time) > 1 else 0.0
    results = int(np.searchsorted(traces.time, at - half_step))  # the samples before ``at`` are results
    reason = traces.diverged_reason[i] if traces.diverged_reason is not None else None
    record = {"time_s": at, "plant": plant, "reason": reason}
    if results == 0:  # its very start was not a result
        return {**record, "last_time_s": None, "last_pose": None, "last_wheel_speeds_rad_s": None}
    last = results - 1
    return {
        **record,
        "last_time_s": float(traces.time[last]),
        "last_pose": [float(v) for v in traces.pose[last, i]],
        "last_wheel_speeds_rad_s": [float(v) for v in traces.wheel_speeds[last, i]],
    }


def robot_warnings(traces: Traces, i: int) -> list[dict]:
    """The MuJoCo warnings robot ``i`` got (empty for a plant that reports none)."""
    return [
        {key: value for key, value in w.items() if key != "robot"} for w in (traces.warnings or ()) if w["robot"] == i
    ]
