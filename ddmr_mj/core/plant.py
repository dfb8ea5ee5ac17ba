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


class Plant(Protocol):
    params: RobotParams
    timestep: float
    batch_size: int
    diverged_at: np.ndarray

    @property
    def time(self) -> float: ...

    @property
    def pose(self) -> np.ndarray: ...

    @property
    def wheel_speeds(self) -> np.ndarray: ...

    def reset(self, pose: np.ndarray, wheel_speeds: np.ndarray | None = None) -> None: ...

    def step(self, wheel_torque: np.ndarray, disturbance_torque: np.ndarray | None = None) -> None: ...


def as_batch(array, batch_size: int, width: int, name: str) -> np.ndarray:
    """``array`` as a float array of shape (batch_size, width); a single row is broadcast."""
    value = np.asarray(array, dtype=float)
    if value.ndim == 1:
        value = value[None, :]
    if value.ndim != 2 or value.shape[1] != width or value.shape[0] not in (1, batch_size):
        raise DdmrError(f"{name} must have shape ({batch_size}, {width}) or ({width},), got {np.shape(array)}")
    if not np.all(np.isfinite(value)):
        raise DdmrError(f"{name} must be finite, got {value.tolist()}")
    return np.broadcast_to(value, (batch_size, width)).copy()


def torque_input(torque, diverged_at: np.ndarray, name: str) -> np.ndarray:
    """``torque`` as (batch, 2) [N m], with the rows of diverged robots (which read NaN) set to zero."""
    value = np.asarray(torque, dtype=float)
    batch_size = len(diverged_at)
    if value.ndim == 2 and value.shape[0] == batch_size:
        value = np.where(np.isnan(diverged_at)[:, None], value, 0.0)
    return as_batch(value, batch_size, 2, name)


def check_timestep(timestep: float) -> float:
    if not isinstance(timestep, (int, float)) or not np.isfinite(timestep) or timestep <= 0:
        raise DdmrError(f"timestep must be a positive number of seconds, got {timestep!r}")
    return float(timestep)
