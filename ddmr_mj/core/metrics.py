"""Performance indices of Tables 2 and 3 (trapezoidal integrals over the run). Pure NumPy."""

from __future__ import annotations

import numpy as np


def cumulative_indices(time: np.ndarray, error: np.ndarray) -> dict[str, np.ndarray]:
    """Running ITSE = int t e^2, IAE = int |e|, ITAE = int t |e| of ``error`` (T, ...) at ``time`` (T,)."""

    def running(integrand):
        steps = 0.5 * (integrand[1:] + integrand[:-1]) * np.diff(time).reshape((-1,) + (1,) * (integrand.ndim - 1))
        return np.concatenate([np.zeros_like(integrand[:1]), np.cumsum(steps, axis=0)])

    weight = time.reshape((-1,) + (1,) * (error.ndim - 1))
    return {"ITSE": running(weight * error**2), "IAE": running(np.abs(error)), "ITAE": running(weight * np.abs(error))}


def indices(time: np.ndarray, error: np.ndarray) -> dict[str, np.ndarray]:
    """ITSE, IAE and ITAE over the whole run; each of shape error.shape[1:]."""
    return {name: value[-1] for name, value in cumulative_indices(time, error).items()}


def reaching_time(time: np.ndarray, signal: np.ndarray, *, tolerance: float) -> float:
    """First time after which |signal| stays below ``tolerance`` [s]; inf if it never does (NaN counts as outside)."""
    outside = np.nonzero(~(np.abs(signal) < tolerance))[0]
    if outside.size == 0:
        return float(time[0])
    if outside[-1] == len(time) - 1:
        return float("inf")
    return float(time[outside[-1] + 1])


def path_length(pose: np.ndarray) -> np.ndarray:
    """Length of the path of P [m] for poses (T, B, 3); shape (B,)."""
    return np.sum(np.linalg.norm(np.diff(pose[:, :, :2], axis=0), axis=-1), axis=0)


def position_gap(pose: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Distance between the two paths at every sample [m], (T, B), for poses (T, B, 3)."""
    return np.linalg.norm(pose[:, :, :2] - other[:, :, :2], axis=-1)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle [rad] wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def convergence_time(
    time: np.ndarray, error: np.ndarray, *, position_tolerance: float, heading_tolerance: float
) -> np.ndarray:
    """First time after which |(x_e, y_e)| and |wrap(theta_e)| both stay within their tolerances [s], (B,).

    ``error`` is the posture error (12), (T, B, 3); inf where a run ends outside (NaN counts as outside).
    """
    position = np.hypot(error[..., 0], error[..., 1]) / position_tolerance
    heading = np.abs(wrap_angle(error[..., 2])) / heading_tolerance
    worst = np.maximum(position, heading)  # below 1 means inside both
    return np.array(
        [
            reaching_time(time, np.nan_to_num(worst[:, i], nan=np.inf), tolerance=1.0 + 1e-12)
            for i in range(worst.shape[1])
        ]
    )
