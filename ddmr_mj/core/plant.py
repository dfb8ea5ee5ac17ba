"""The interface both plants share, so that a controller cannot tell which one it drives.

A plant holds a batch of ``batch_size`` robots (a single run is a batch of one). Its state is the
pose of the axle midpoint P, ``pose`` of shape (batch, 3) = (x [m], y [m], theta [rad], unwrapped),
and ``wheel_speeds`` of shape (batch, 2) = (right, left) [rad/s]. Its input is the wheel torque
[N m], shape (batch, 2), held for one ``timestep``, plus an additive disturbance torque of the same
shape that is applied to the wheels but is not the controller's (it never meets a torque limit).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import RobotParams

# MuJoCo's mjMAXVAL: beyond it MuJoCo calls a number in the state or the controls bad. Both plants
# stop a robot whose state or torque leaves [-MAX_VALUE, MAX_VALUE] (or is NaN).
MAX_VALUE = 1e10
BAD_TORQUE = "the wheel torque asked for was not finite (NaN, infinite or beyond 1e10 N m)"


class Plant(Protocol):
    """A batch of robots. A robot that diverges stops: ``diverged_at[i]`` is the time [s] of its
    first sample that is not a result (NaN while it runs), ``diverged_reason[i]`` says why (none
    while it runs), and its pose and wheel speeds read NaN from then on."""

    params: RobotParams
    timestep: float
    batch_size: int
    diverged_at: np.ndarray
    diverged_reason: list[str | None]

    @property
    def time(self) -> float: ...

    @property
    def pose(self) -> np.ndarray: ...

    @property
    def wheel_speeds(self) -> np.ndarray: ...

    def reset(self, pose: np.ndarray, wheel_speeds: np.ndarray | None = None) -> None: ...

    def step(self, wheel_torque: np.ndarray, disturbance_torque: np.ndarray | None = None) -> None: ...


def as_batch(array, batch_size: int, width: int, name: str, *, finite: bool = True) -> np.ndarray:
    """``array`` as a float array of shape (batch_size, width); a single row is broadcast."""
    value = np.asarray(array, dtype=float)
    if value.ndim == 1:
        value = value[None, :]
    if value.ndim != 2 or value.shape[1] != width or value.shape[0] not in (1, batch_size):
        raise DdmrError(f"{name} must have shape ({batch_size}, {width}) or ({width},), got {np.shape(array)}")
    if finite and not np.all(np.isfinite(value)):
        raise DdmrError(f"{name} must be finite, got {value.tolist()}")
    if value.shape[0] == batch_size:
        return value.copy()
    return np.broadcast_to(value, (batch_size, width)).copy()


def torque_input(torque, diverged_at: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(``torque`` as (batch, 2) [N m], the live rows whose torque is bad, or none if no row is).

    A bad torque (NaN, infinite, or beyond :data:`MAX_VALUE`) cannot be applied: the plant stops
    that robot (:data:`BAD_TORQUE`) instead of stepping it. The rows of diverged robots (which read
    NaN) and bad rows are set to zero.
    """
    value = as_batch(torque, len(diverged_at), 2, name, finite=False)
    live = diverged_at != diverged_at  # NaN: still running
    if np.abs(value).max() <= MAX_VALUE:  # the common case (NaN fails <=): nothing bad
        if not live.all():
            value[~live] = 0.0
        return value, None
    bad = ~np.all(np.abs(value) <= MAX_VALUE, axis=1) & live
    value[bad | ~live] = 0.0
    return value, bad


def mark_diverged(diverged_at: np.ndarray, reasons: list, rows: np.ndarray, time: float, reason: str) -> None:
    """Stop the robots of boolean ``rows`` that are still live: diverged at ``time`` [s] for ``reason``."""
    for i in np.flatnonzero(rows & np.isnan(diverged_at)):
        diverged_at[i] = time
        reasons[i] = reason


def check_timestep(timestep: float) -> float:
    if not isinstance(timestep, (int, float)) or not np.isfinite(timestep) or timestep <= 0:
        raise DdmrError(f"timestep must be a positive number of seconds, got {timestep!r}")
    return float(timestep)


def refuse_voltage_drive(plant) -> None:
    """Refuse a closed loop on a plant whose wheels take volts (a DC motor: ``input_kind``
    ``"voltage"``): the controllers give torques, and a torque read as volts is wrong silently.

    Raises:
        DdmrError: the plant is voltage-driven.
    """
    if getattr(plant, "input_kind", "torque") != "torque":
        raise DdmrError(
            "this robot's wheels are driven by DC motors (volts in) and the controllers give torques:"
            " run the loop with its motor (a DigitalDrive with it, or --realism as-built), which sends the torque as volts"
        )
