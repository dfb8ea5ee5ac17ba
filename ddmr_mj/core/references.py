"""Reference trajectories, sampled on the simulation's time grid (compiled, :mod:`ddmr_mj.core.kernels`).

Each reference is a unicycle motion (x_d, y_d, theta_d) with its velocities (v_d, omega_d), so
the outer loop's feed-forward is consistent with the reference pose. All start from the same
reference pose, by default (2 m, 1 m, pi/6): with the robot at rest at (1, -1, 0) or (0, 0, 0)
that gives the paper's initial errors (1, 2, pi/6) and (2, 1, pi/6) (paper-notes).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import pathlib
from collections.abc import Callable

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.budget import check_samples, sample_count
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.recorded import is_recorded, recorded_path
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.schema import setting

PAPER_REFERENCE_START = (2.0, 1.0, float(np.pi / 6))


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    """Which reference, how fast, and where it starts (Sec. 4: v_d = 2 m/s, omega_d = 2 rad/s)."""

    name: str = setting(
        "circle",
        "reference: circle (the paper's), circle-cw, line, figure8, or a recorded path PATH.csv",
        flag="--reference",
    )
    speed: float = setting(2.0, "v_d [m/s] (the figure-eight's speed at its start)", flag="--speed")
    turn_rate: float = setting(2.0, "|omega_d| of the circles [rad/s]; radius = speed / turn rate", flag="--turn-rate")
    start: tuple[float, float, float] = setting(
        PAPER_REFERENCE_START, "reference pose at t = 0: x [m], y [m], theta [rad] (ours, paper-notes 23)"
    )

    def __post_init__(self):
        REFERENCES.check(self.name)
        if not self.speed > 0:
            raise DdmrError(f"reference speed must be positive, got {self.speed}")
        if not self.turn_rate > 0:
            raise DdmrError(f"reference turn rate must be positive, got {self.turn_rate}")


@dataclasses.dataclass(frozen=True)
class ReferenceSamples:
    time: np.ndarray  # (T,) [s]
    pose: np.ndarray  # (T, 3): x_d [m], y_d [m], theta_d [rad] (unwrapped)
    velocity: np.ndarray  # (T, 2): v_d [m/s], omega_d [rad/s]

    def acceleration(self) -> np.ndarray:
        """(T, 2) dv_d/dt [m/s^2], domega_d/dt [rad/s^2]: the velocity's second-order central
        difference over the samples (one-sided at the ends; exactly zero for a constant velocity)."""
        if len(self.time) < 2:
            return np.zeros_like(self.velocity)
        return np.gradient(self.velocity, self.time, axis=0)


def sample_reference(
    name: str | ReferenceConfig = "circle",
    time: np.ndarray | None = None,
    *,
    duration: float | None = None,
    timestep: float | None = None,
    speed: float = 2.0,
    turn_rate: float = 2.0,
    start=PAPER_REFERENCE_START,
) -> ReferenceSamples:
    """Sample a reference at ``time`` [s], or every ``timestep`` [s] from 0 to ``duration`` [s].

    Args:
        name: one of :data:`REFERENCES`, or a :class:`ReferenceConfig` (which then gives speed,
            turn rate and start).
        speed: v_d [m/s] (circle, line; the figure-eight's speed at its start).
        turn_rate: the magnitude of omega_d of the circles [rad/s]; radius = speed / turn_rate.
        start: reference pose at t = 0 (x [m], y [m], theta [rad]).
    """
    config = (
        name
        if isinstance(name, ReferenceConfig)
        else ReferenceConfig(name, speed, turn_rate, tuple(float(v) for v in start))
    )
    return REFERENCES[config.name].sample(config, sample_times(time, duration, timestep))


def reference_label(name: str) -> str:
    """A reference's name as a file or folder name: a recorded path's file stem (``loop`` for ``paths/loop.csv``)."""
    return pathlib.Path(name).stem if is_recorded(name) else name


def reference_period(name: str, speed: float, turn_rate: float) -> float:
    """The period [s] of reference ``name`` at ``speed`` [m/s] and ``turn_rate`` [rad/s]; inf if it does not repeat."""
    return REFERENCES[name].period(speed, turn_rate)


def sample_times(time, duration, timestep) -> np.ndarray:
    """``time`` as an array, or the grid 0, timestep, ..., duration [s]."""
    if time is not None:
        if duration is not None or timestep is not None:
            raise DdmrError("give either the sample times or a duration and a timestep, not both")
        return np.asarray(time, dtype=float)
    if duration is None or timestep is None:
        raise DdmrError("give the sample times, or a duration and a timestep")
    for label, value in (("duration", duration), ("timestep", timestep)):
        if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise DdmrError(f"{label} must be a positive number of seconds, got {value!r}")
    samples = sample_count(duration, timestep)
    check_samples(samples, duration, timestep)
    return np.arange(samples) * float(timestep)


# The shipped references' indices in reference_row (ReferenceFunction.row; -1: a reference without one).
CIRCLE, CIRCLE_CW, LINE, FIGURE_EIGHT = 0, 1, 2, 3
FIGURE_EIGHT_AMPLITUDE = 1.5  # [m] half the figure-eight's width


@kernel
def reference_row(kind, time, speed, turn_rate, x0, y0, theta0):
    """(x_d [m], y_d [m], theta_d [rad], v_d [m/s], omega_d [rad/s]) of shipped reference ``kind``
    (:data:`CIRCLE`, ...) at ``time`` [s], from its speed, turn rate and start pose.

    The one implementation of every shipped reference: :func:`sample_reference` runs it over a time
    grid, the feasible governor at its own clock, a sample at a time.
    """
    if kind == LINE:
        x = x0 + speed * time * math.cos(theta0)
        y = y0 + speed * time * math.sin(theta0)
        return x, y, theta0, speed, 0.0
    if kind == FIGURE_EIGHT:
        return _figure_eight_row(time, speed, x0, y0, theta0)
    omega = turn_rate if kind == CIRCLE else -turn_rate
    radius = speed / omega  # signed
    theta = theta0 + omega * time
    x = x0 + radius * (math.sin(theta) - math.sin(theta0))
    y = y0 - radius * (math.cos(theta) - math.cos(theta0))
    return x, y, theta, speed, omega


@kernel
def _figure_eight_row(time, speed, x0, y0, theta0):
    """The figure-eight (lemniscate of Gerono) (a sin(w t), (a/2) sin(2 w t)) in a frame turned so that
    it starts heading theta0; it starts at pi/4 in its own frame, with speed a w sqrt(2)."""
    amplitude = FIGURE_EIGHT_AMPLITUDE
    rate = speed / (amplitude * math.sqrt(2.0))
    phase = rate * time
    local_x, local_y = amplitude * math.sin(phase), 0.5 * amplitude * math.sin(2 * phase)
    d1_x, d1_y = amplitude * rate * math.cos(phase), amplitude * rate * math.cos(2 * phase)
    d2_x, d2_y = -amplitude * rate**2 * math.sin(phase), -2 * amplitude * rate**2 * math.sin(2 * phase)
    turn = theta0 - math.pi / 4
    cos_turn, sin_turn = math.cos(turn), math.sin(turn)
    # the rotation as the NumPy code's matrix product rounded it (kernels.fused_multiply_add)
    x = x0 + kernels.fused_multiply_add(local_y, -sin_turn, local_x * cos_turn)
    y = y0 + kernels.fused_multiply_add(local_y, cos_turn, local_x * sin_turn)
    # The heading in the curve's own frame, continuous from pi/4 at t = 0, is periodic (the two lobes
    # turn opposite ways) and stays within [-5 pi/4, pi/4]: the direction of motion, less a turn
    # where atan2 gives it in (pi/2, pi] (it never lies in (pi/4, 3 pi/4)).
    direction = math.atan2(d1_y, d1_x)
    if direction > math.pi / 2:
        direction = direction + 2 * math.pi * -1.0
    v = math.hypot(d1_x, d1_y)
    omega = (d1_x * d2_y - d1_y * d2_x) / v**2
    return x, y, direction + turn, v, omega


@kernel
def _reference_rows(kind, time, speed, turn_rate, x0, y0, theta0):
    """:func:`reference_row` at every time of ``time`` (T,): (pose (T, 3), velocity (T, 2))."""
    pose, velocity = np.empty((len(time), 3)), np.empty((len(time), 2))
    for k in range(len(time)):
        pose[k, 0], pose[k, 1], pose[k, 2], velocity[k, 0], velocity[k, 1] = reference_row(
            kind, time[k], speed, turn_rate, x0, y0, theta0
        )
    return pose, velocity


def _sampler(kind: int) -> Callable[[ReferenceConfig, np.ndarray], ReferenceSamples]:
    """The :attr:`Reference.sample` of shipped reference ``kind``: :func:`reference_row` over the times."""

    def sample(config: ReferenceConfig, time: np.ndarray) -> ReferenceSamples:
        flat = np.ascontiguousarray(time, dtype=float).reshape(-1)
        speed, turn_rate, start = float(config.speed), float(config.turn_rate), tuple(map(float, config.start))
        pose, velocity = _reference_rows(kind, flat, speed, turn_rate, *start)
        return ReferenceSamples(time, pose.reshape(np.shape(time) + (3,)), velocity.reshape(np.shape(time) + (2,)))

    return sample


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference trajectory: how to sample it, and how long it takes to repeat.

    Attributes:
        sample: (configuration, times (T,) [s]) -> :class:`ReferenceSamples`.
        period: (speed [m/s], turn rate [rad/s]) -> period [s], ``math.inf`` for one that never
            repeats; the feasible governor joins a periodic reference wherever it is nearest.
        row: its index in :func:`reference_row` (the shipped ones), or -1: a reference without a
            compiled sampler, which the feasible governor then samples through ``sample`` at every
            step (the same numbers, about 20 us a step slower).
    """

    sample: Callable[[ReferenceConfig, np.ndarray], ReferenceSamples]
    period: Callable[[float, float], float]
    row: int = -1


def _circle_period(speed: float, turn_rate: float) -> float:
    return 2 * math.pi / turn_rate


def _figure_eight_period(speed: float, turn_rate: float) -> float:
    return 2 * math.pi * FIGURE_EIGHT_AMPLITUDE * math.sqrt(2.0) / speed


def _never(speed: float, turn_rate: float) -> float:
    return math.inf


def _recorded(name: str) -> Reference:
    """The :class:`Reference` of the recorded path in CSV file ``name`` (:mod:`ddmr_mj.core.recorded`),
    made again only when the file changes (the governor samples it thousands of times a run)."""
    try:
        modified = os.stat(name).st_mtime_ns
    except OSError:
        modified = None  # recorded_path says what is wrong
    return _recorded_at(name, modified)


@functools.lru_cache(maxsize=16)
def _recorded_at(name: str, modified: int | None) -> Reference:
    path = recorded_path(name)

    def sample(config: ReferenceConfig, time: np.ndarray) -> ReferenceSamples:
        pose, velocity = path.sample(time, config.speed)
        return ReferenceSamples(np.asarray(time, dtype=float), pose, velocity)

    return Reference(sample, lambda speed, turn_rate: path.period(speed), -1)


class _References(Registry):
    """The shipped references by name, and any recorded path by its file name (``PATH.csv``)."""

    def __getitem__(self, name: str) -> Reference:
        if is_recorded(name):
            return _recorded(name)
        try:
            return super().__getitem__(name)
        except DdmrError as error:
            raise DdmrError(f"{error}, or a recorded path PATH.csv (columns t,x,y[,theta])") from None

    def __contains__(self, name) -> bool:
        return is_recorded(name) or super().__contains__(name)


#: The shipped references by name (each with its sampler and its period); a name ``PATH.csv`` is a
#: recorded path (:mod:`ddmr_mj.core.recorded`).
REFERENCES = _References(
    "reference",
    {
        "circle": Reference(_sampler(CIRCLE), _circle_period, CIRCLE),
        "circle-cw": Reference(_sampler(CIRCLE_CW), _circle_period, CIRCLE_CW),
        "line": Reference(_sampler(LINE), _never, LINE),
        "figure8": Reference(_sampler(FIGURE_EIGHT), _figure_eight_period, FIGURE_EIGHT),
    },
)
