"""The reference as a function of its own time, for the governor. Pure NumPy."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ddmr_mj.core.errors import DdmrError

if TYPE_CHECKING:
    from ddmr_mj.core.feasible.limits import TractionLimits


class ReferenceFunction:
    """The paper's reference as a function of its own time sigma [s], for the governor.

    Args:
        sampler: :func:`ddmr_mj.core.references.sample_reference` (or a function with its signature).
        name, speed [m/s], turn_rate [rad/s], start (x [m], y [m], theta [rad]): as its arguments.
        period: (speed, turn_rate) -> the reference's period [s], ``math.inf`` if it never repeats:
            the reference's own (:attr:`ddmr_mj.core.references.Reference.period`), not guessed
            from its name.
        row: its index in :func:`ddmr_mj.core.references.reference_row`
            (:attr:`~ddmr_mj.core.references.Reference.row`), which the governor's kernels then
            sample themselves; -1 (a reference without one): sampled through ``sampler``.
    """

    def __init__(self, sampler, name: str, *, speed: float, turn_rate: float, start, period, row: int = -1):
        # sampler: ddmr_mj.core.references.sample_reference or any function with its signature, and
        # period: the reference's own (ddmr_mj.core.references.Reference.period), both passed in so
        # that this module depends on nothing but params/analytic/controllers/errors.
        self._sample, self._period = sampler, period
        self.name, self.speed, self.turn_rate = name, float(speed), float(turn_rate)
        self.start = tuple(start)
        self.row = int(row)
        # reference_row's arguments after the index and the time
        self.terms = (self.speed, self.turn_rate) + tuple(float(v) for v in self.start)
        self.period = float(period(self.speed, self.turn_rate))
        if not self.period > 0:
            raise DdmrError(
                f"the period of reference {name!r} must be positive (inf if it never repeats), got {self.period}"
            )
        probe = self.samples(np.linspace(0.0, self.period if math.isfinite(self.period) else 10.0, 4001))
        self.max_speed = float(np.max(np.abs(probe[1][:, 0])))
        self.max_turn_rate = float(np.max(np.abs(probe[1][:, 1])))

    def samples(self, sigma: np.ndarray):
        """(pose (B,3), velocity (B,2), acceleration (B,2)) at reference times sigma (B,) [s].

        The acceleration is the central difference of the velocity over 0.1 ms.
        """
        sigma = np.asarray(sigma, dtype=float)
        h, n = 1e-4, len(sigma)
        # one call for the three sample sets (a reference is sampled element by element)
        both = self._sample(
            self.name,
            np.concatenate([sigma, sigma + h, sigma - h]),
            speed=self.speed,
            turn_rate=self.turn_rate,
            start=self.start,
        )
        velocity = both.velocity
        return both.pose[:n], velocity[:n], (velocity[n : 2 * n] - velocity[2 * n :]) / (2 * h)

    def pose_velocity(self, sigma: np.ndarray):
        """(pose (B,3), velocity (B,2)) at reference times sigma (B,) [s]: :meth:`samples` without the
        acceleration, in one evaluation instead of three."""
        samples = self._sample(self.name, sigma, speed=self.speed, turn_rate=self.turn_rate, start=self.start)
        return samples.pose, samples.velocity

    def scaled(self, limits: TractionLimits, share: float, lateral_share: float) -> ReferenceFunction:
        """This reference at the largest speed factor <= 1 that fits ``share`` of the limits
        (:meth:`TractionLimits.reference_speed_factor`); the factor is ``self.speed_factor``."""
        t = np.linspace(0.0, self.period if math.isfinite(self.period) else 10.0, 4001)
        _, velocity, acceleration = self.samples(t)
        factor = limits.reference_speed_factor(velocity, acceleration, share, lateral_share)
        out = ReferenceFunction(
            self._sample,
            self.name,
            speed=self.speed * factor,
            turn_rate=self.turn_rate * factor,
            start=self.start,
            period=self._period,
            row=self.row,
        )
        out.speed_factor = factor
        return out
