"""Reference trajectories, sampled on the simulation's time grid. Pure NumPy.

Each reference is a unicycle motion (x_d, y_d, theta_d) with its velocities (v_d, omega_d), so
the outer loop's feed-forward is consistent with the reference pose. All start from the same
reference pose, by default (2 m, 1 m, pi/6): with the robot at rest at (1, -1, 0) or (0, 0, 0)
that gives the paper's initial errors (1, 2, pi/6) and (2, 1, pi/6) (paper-notes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.arrays import stack_last
from ddmr_mj.core.budget import check_samples, sample_count
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.schema import setting

PAPER_REFERENCE_START = (2.0, 1.0, float(np.pi / 6))


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    """Which reference, how fast, and where it starts (Sec. 4: v_d = 2 m/s, omega_d = 2 rad/s)."""

    name: str = setting("circle", "reference: circle (the paper's), circle-cw, line, figure8", flag="--reference")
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
        turn_rate: |omega_d| of the circles [rad/s]; radius = speed / turn_rate.
        start: reference pose at t = 0 (x [m], y [m], theta [rad]).
    """
    config = (
        name
        if isinstance(name, ReferenceConfig)
        else ReferenceConfig(name, speed, turn_rate, tuple(float(v) for v in start))
    )
    return REFERENCES[config.name].sample(config, sample_times(time, duration, timestep))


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


def _circle(config: ReferenceConfig, time: np.ndarray, omega: float) -> ReferenceSamples:
    x0, y0, theta0 = config.start
    radius = config.speed / omega  # signed
    theta = theta0 + omega * time
    x = x0 + radius * (np.sin(theta) - np.sin(theta0))
    y = y0 - radius * (np.cos(theta) - np.cos(theta0))
    velocity = stack_last(np.full_like(time, config.speed), np.full_like(time, omega))
    return ReferenceSamples(time, stack_last(x, y, theta), velocity)


def _line(config: ReferenceConfig, time: np.ndarray) -> ReferenceSamples:
    x0, y0, theta0 = config.start
    x = x0 + config.speed * time * np.cos(theta0)
    y = y0 + config.speed * time * np.sin(theta0)
    pose = stack_last(x, y, np.full_like(time, theta0))
    return ReferenceSamples(time, pose, stack_last(np.full_like(time, config.speed), np.zeros_like(time)))


def _figure_eight(config: ReferenceConfig, time: np.ndarray) -> ReferenceSamples:
    x0, y0, theta0 = config.start
    # Figure-eight (lemniscate of Gerono) in a frame turned so that it starts heading theta0:
    # (a sin(w t), (a/2) sin(2 w t)); it starts at pi/4 in its own frame, with speed a w sqrt(2).
    amplitude = FIGURE_EIGHT_AMPLITUDE
    rate = config.speed / (amplitude * np.sqrt(2.0))
    phase = rate * time
    local = stack_last(amplitude * np.sin(phase), 0.5 * amplitude * np.sin(2 * phase))
    d1 = stack_last(amplitude * rate * np.cos(phase), amplitude * rate * np.cos(2 * phase))
    d2 = stack_last(-amplitude * rate**2 * np.sin(phase), -2 * amplitude * rate**2 * np.sin(2 * phase))
    turn = theta0 - np.pi / 4
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    xy = np.array([x0, y0]) + local @ rotation.T
    heading = _continuous_heading(np.arctan2(d1[:, 1], d1[:, 0]), time, rate) + turn
    v = np.hypot(d1[:, 0], d1[:, 1])
    omega = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / v**2
    return ReferenceSamples(time, np.column_stack([xy, heading]), stack_last(v, omega))


def _continuous_heading(direction: np.ndarray, time: np.ndarray, rate: float) -> np.ndarray:
    """The figure-eight's heading, continuous from t = 0 (where it is pi/4 in its own frame), at any times.

    ``direction`` is the direction of motion modulo 2 pi; the branch is chosen by unwrapping on a
    grid from 0 fine enough (0.05 rad of phase a sample) to follow the heading, so that arbitrary
    sample times (not a grid from 0) get the same heading as a grid would.
    """
    if time.size == 0:
        return direction
    low, high = min(0.0, float(time.min())), max(0.0, float(time.max()))
    grid = np.linspace(low, high, max(2, int(np.ceil((high - low) * rate / 0.05)) + 1))
    grid = np.union1d(grid, [0.0])
    dense = np.unwrap(np.arctan2(np.cos(2 * rate * grid), np.cos(rate * grid)))
    dense += np.pi / 4 - dense[np.searchsorted(grid, 0.0)]
    approx = np.interp(time, grid, dense)
    return direction + 2 * np.pi * np.round((approx - direction) / (2 * np.pi))


@dataclasses.dataclass(frozen=True)
class Reference:
    """A reference trajectory: how to sample it, and how long it takes to repeat.

    Attributes:
        sample: (configuration, times (T,) [s]) -> :class:`ReferenceSamples`.
        period: (speed [m/s], turn rate [rad/s]) -> period [s], ``math.inf`` for one that never
            repeats; the feasible governor joins a periodic reference wherever it is nearest.
    """

    sample: Callable[[ReferenceConfig, np.ndarray], ReferenceSamples]
    period: Callable[[float, float], float]


FIGURE_EIGHT_AMPLITUDE = 1.5  # [m] half the figure-eight's width


def _circle_period(speed: float, turn_rate: float) -> float:
    return 2 * math.pi / turn_rate


def _figure_eight_period(speed: float, turn_rate: float) -> float:
    return 2 * math.pi * FIGURE_EIGHT_AMPLITUDE * math.sqrt(2.0) / speed


def _never(speed: float, turn_rate: float) -> float:
    return math.inf


REFERENCES = Registry(
    "reference",
    {
        "circle": Reference(lambda config, time: _circle(config, time, config.turn_rate), _circle_period),
        "circle-cw": Reference(lambda config, time: _circle(config, time, -config.turn_rate), _circle_period),
        "line": Reference(_line, _never),
        "figure8": Reference(_figure_eight, _figure_eight_period),
    },
)
