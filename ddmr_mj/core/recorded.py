r"""A recorded path as a reference: ``--reference PATH.csv`` with columns ``t,x,y`` (and optionally ``theta``).

The rows may be sampled at any rate (``t`` in seconds, increasing; ``x``, ``y`` in metres). Each
coordinate is smoothed by a cubic smoothing spline (:func:`scipy.interpolate.make_smoothing_spline`,
its smoothing chosen by generalised cross-validation), so the reference is :math:`C^2` and its
velocity and turn rate are the spline's exact derivatives:

.. math:: v_d = \sqrt{\dot x^2 + \dot y^2},\quad \theta_d = \operatorname{atan2}(\dot y, \dot x),\quad
          \omega_d = \frac{\dot x\,\ddot y - \dot y\,\ddot x}{v_d^2}

(the unicycle that drives the path forwards). Its start and heading are the file's: the first row
is the reference at t = 0 (``theta``, where given, is the heading wherever the path is at rest).
A path whose last row repeats its first point (within 1 cm) is closed and periodic, its period
the recording's duration; an open path holds its last pose, at rest, once it has ended.
``--speed`` scales the pace: 2 (the default) runs the path as recorded, 1 at half its pace (its
period doubles); ``--turn-rate`` and the reference start do not apply to a recorded path.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import pathlib

import numpy as np

from ddmr_mj.core.errors import DdmrError

RECORDED_PACE = 2.0  # [m/s] the --speed (ReferenceConfig's default) that runs a recorded path as recorded
CLOSED_WITHIN = 0.01  # [m] a last row this near the first closes the path
MIN_ROWS = 8


def is_recorded(name: str) -> bool:
    """Whether a reference name is a recorded path (a ``.csv`` file) rather than a shipped reference."""
    return isinstance(name, str) and name.lower().endswith(".csv")


@dataclasses.dataclass(frozen=True)
class RecordedPath:
    """The smoothed path: the spline of (x, y)(t) over [0, duration] [s] (periodic: over one period)."""

    xy: object  # scipy BSpline with (x, y) coefficients: xy(t, nu) is (..., 2)
    duration: float  # [s] from the first row to the last
    closed: bool
    lap_turn: float  # [rad] the heading gained over one period of a closed path
    heading_grid: np.ndarray  # (N,) times [s] of the unwrapped heading below
    heading: np.ndarray  # (N,) [rad] unwrapped heading, to put atan2 on its branch

    def period(self, speed: float) -> float:
        """The period [s] at ``speed`` (a pace of speed / :data:`RECORDED_PACE`); inf for an open path."""
        return self.duration * RECORDED_PACE / speed if self.closed else math.inf

    def sample(self, time: np.ndarray, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """(pose (..., 3), velocity (..., 2)) at ``time`` [s] at ``speed``'s pace."""
        pace = speed / RECORDED_PACE
        tau = pace * np.asarray(time, dtype=float)
        laps = np.zeros_like(tau)
        if self.closed:
            laps = np.floor(tau / self.duration)
            local = tau - laps * self.duration
            moving = np.ones(tau.shape, dtype=bool)
        else:
            local = np.clip(tau, 0.0, self.duration)
            moving = (tau >= 0.0) & (tau <= self.duration)
        position, first, second = self.xy(local), self.xy(local, 1), self.xy(local, 2)
        dx, dy, ddx, ddy = first[..., 0], first[..., 1], second[..., 0], second[..., 1]
        speed_along = np.hypot(dx, dy)
        on_branch = np.interp(local, self.heading_grid, self.heading)
        raw = np.arctan2(dy, dx)
        theta = raw + 2 * np.pi * np.round((on_branch - raw) / (2 * np.pi))
        theta = np.where(speed_along > 1e-9, theta, on_branch) + laps * self.lap_turn
        omega = np.where(speed_along > 1e-9, (dx * ddy - dy * ddx) / np.maximum(speed_along, 1e-9) ** 2, 0.0)
        pose = np.stack([position[..., 0], position[..., 1], theta], axis=-1)
        velocity = np.stack([np.where(moving, pace * speed_along, 0.0), np.where(moving, pace * omega, 0.0)], axis=-1)
        return pose, velocity


def recorded_path(path: str | pathlib.Path) -> RecordedPath:
    """The :class:`RecordedPath` of the CSV file ``path`` (read again when the file changes).

    Raises:
        DdmrError: one line: the file is missing or unreadable, lacks a column, has too few rows,
            a time that does not increase or a value that is not a finite number.
    """
    file = pathlib.Path(path)
    if not file.is_file():
        raise DdmrError(f"reference {str(path)!r}: no such file (a recorded path is a CSV with columns t,x,y[,theta])")
    return _smoothed(str(file.resolve()), file.stat().st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _smoothed(path: str, modified: int) -> RecordedPath:
    t, x, y, theta = _read(path)
    t = t - t[0]
    closed = bool(np.hypot(x[-1] - x[0], y[-1] - y[0]) <= CLOSED_WITHIN)
    xy = _spline(t, x, y, closed)
    duration = float(t[-1])
    grid = np.linspace(0.0, duration, max(2001, int(duration / 0.005) + 1))
    dx, dy = xy(grid, 1).T
    start = theta[0] if theta is not None else math.atan2(dy[0], dx[0])
    heading = np.unwrap(np.arctan2(dy, dx))
    heading += 2 * np.pi * np.round((start - heading[0]) / (2 * np.pi))
    if theta is not None:  # where the path is at rest, the file's heading
        still = np.hypot(dx, dy) <= 1e-9
        heading[still] = np.interp(grid[still], t, np.unwrap(theta))
    lap_turn = float(heading[-1] - heading[0]) if closed else 0.0
    if closed:  # a whole number of turns per lap, to the precision of the spline
        lap_turn = 2 * np.pi * round(lap_turn / (2 * np.pi))
    return RecordedPath(xy, duration, closed, lap_turn, grid, heading)


def _read(path: str):
    try:
        table = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
    except (OSError, ValueError) as error:
        raise DdmrError(f"reference {path!r}: not a CSV of numbers with a header row t,x,y[,theta]: {error}") from None
    names = table.dtype.names or ()
    missing = [name for name in ("t", "x", "y") if name not in names]
    if missing:
        raise DdmrError(f"reference {path!r}: no column {missing[0]!r} (a recorded path has columns t,x,y[,theta])")
    table = np.atleast_1d(table)
    if len(table) < MIN_ROWS:
        raise DdmrError(f"reference {path!r}: {len(table)} rows; a recorded path needs at least {MIN_ROWS}")
    columns = {name: np.asarray(table[name], dtype=float) for name in names if name in ("t", "x", "y", "theta")}
    for name, values in columns.items():
        if not np.all(np.isfinite(values)):
            row = int(np.argmin(np.isfinite(values))) + 2
            raise DdmrError(f"reference {path!r}: column {name!r} is not a finite number in line {row}")
    if not np.all(np.diff(columns["t"]) > 0):
        row = int(np.argmin(np.diff(columns["t"]) > 0)) + 3
        raise DdmrError(f"reference {path!r}: t must increase from row to row (line {row} does not)")
    return columns["t"], columns["x"], columns["y"], columns.get("theta")


def _spline(t: np.ndarray, x: np.ndarray, y: np.ndarray, closed: bool):
    """One spline of (x, y)(t) from a smoothing spline of each coordinate (their knots are the
    sample times, the same for both); a closed path's from three laps, smooth across its seam."""
    from scipy.interpolate import BSpline, make_smoothing_spline

    if closed:
        period, lap = t[-1], slice(0, len(t) - 1)  # the last row repeats the first
        t = np.concatenate([t[lap] - period, t[lap], t[lap] + period, [2 * period]])
        x = np.concatenate([x[lap], x[lap], x[lap], x[:1]])
        y = np.concatenate([y[lap], y[lap], y[lap], y[:1]])
    spline_x, spline_y = make_smoothing_spline(t, x), make_smoothing_spline(t, y)
    if not np.array_equal(spline_x.t, spline_y.t):  # not expected: each coordinate on its own
        raise AssertionError("the smoothing splines of x and y have different knots")
    return BSpline(spline_x.t, np.column_stack([spline_x.c, spline_y.c]), spline_x.k)
