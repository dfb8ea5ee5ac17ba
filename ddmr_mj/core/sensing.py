"""The robot's sensors as built: wheel encoders, a gyro and an external pose. Pure NumPy, seeded.

Both plants hand the same raw readings to :class:`Sensors`: each wheel's joint angle [rad] and
the chassis's angular velocity about its own z axis [rad/s] (on MuJoCo, a ``jointpos`` sensor on
each wheel joint and a ``gyro`` at the IMU site, so the gyro sees the chassis as the contacts tilt
it; on the analytic plant, its state). Noise and quantisation are applied here and nowhere else,
identically for both plants:

* **encoders**: a count of ``ticks`` per revolution from a random phase drawn at the start, the
  angle the count gives (quantised), and the wheel speed as the difference of two counts over the
  control period, as ROS 2's ``diff_drive_controller`` computes it from a position interface;
* **gyro**: the rate over the period (the trapezoid of its values at the period's ends) plus a
  turn-on bias (drawn per robot, standard deviation ``gyro_bias``), a bias random walk
  (``gyro_bias_walk`` [rad/s/sqrt(s)]) and white noise of density ``gyro_noise_density``
  [rad/s/sqrt(Hz)], averaged over the control period (its standard deviation is the density over
  sqrt(period));
* **external pose** (motion capture, UWB): the true pose every ``1 / pose_rate`` seconds with
  Gaussian noise (``pose_sigma`` [m] on x and y, ``pose_heading_sigma`` [rad]), delivered
  ``pose_latency`` seconds later, stamped with the time it was taken.

Each robot's sensors draw from their own streams of its :class:`numpy.random.SeedSequence`, so that
a sensor switched on or off leaves the others' numbers as they were, and a robot's numbers do not
depend on the batch it runs in.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.errors import DdmrError


@dataclasses.dataclass(frozen=True)
class SensorSpec:
    """What the robot senses (every field a number from its as-built profile or a flag).

    Attributes:
        encoder_ticks: counts per wheel revolution; none: the exact angle.
        gyro_noise_density: white noise of the gyro's rate [rad/s/sqrt(Hz)].
        gyro_bias: standard deviation of the turn-on bias [rad/s] (drawn per robot and run).
        gyro_bias_walk: the bias's random walk [rad/s/sqrt(s)].
        pose_rate: rate of the external pose [Hz]; none: no external pose.
        pose_sigma: its noise on x and y [m].
        pose_heading_sigma: its noise on the heading [rad].
        pose_latency: from the pose's sample to its arrival at the estimator [s].
    """

    encoder_ticks: int | None = None
    gyro_noise_density: float = 0.0
    gyro_bias: float = 0.0
    gyro_bias_walk: float = 0.0
    pose_rate: float | None = None
    pose_sigma: float = 0.0
    pose_heading_sigma: float = 0.0
    pose_latency: float = 0.0

    def __post_init__(self):
        ticks = self.encoder_ticks
        if ticks is not None and (isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 1):
            raise DdmrError(f"encoder ticks must be a positive whole number per revolution, got {ticks!r}")
        for name in ("gyro_noise_density", "gyro_bias", "gyro_bias_walk", "pose_sigma", "pose_heading_sigma"):
            _non_negative(name, getattr(self, name))
        _non_negative("pose_latency", self.pose_latency)
        if self.pose_rate is not None and not (_is_number(self.pose_rate) and 0 < self.pose_rate < math.inf):
            raise DdmrError(f"pose rate must be a positive number of Hz, got {self.pose_rate!r}")

    @property
    def tick(self) -> float:
        """One encoder count [rad] (0: exact)."""
        return 0.0 if self.encoder_ticks is None else 2 * math.pi / self.encoder_ticks

    @property
    def has_gyro_noise(self) -> bool:
        return self.gyro_noise_density > 0 or self.gyro_bias > 0 or self.gyro_bias_walk > 0


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _non_negative(name: str, value) -> None:
    if not (_is_number(value) and 0 <= value < math.inf):
        raise DdmrError(f"{name.replace('_', ' ')} must be a finite number >= 0, got {value!r}")


def child(seed: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """``seed``'s child number ``key``, made without spawning (``spawn`` counts its children in
    ``seed`` itself: a seed handed in twice would give other children the second time)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, key))


@dataclasses.dataclass(frozen=True)
class PoseSample:
    """External poses taken at ``time`` [s] of every robot, (B, 3), noise included."""

    time: float
    pose: np.ndarray


class Sensors:
    """The sensors of a batch of robots, read once per control period.

    Args:
        spec: what they sense.
        batch_size: robots.
        period: the control period [s] (the encoders' difference and the gyro's average span it).
        seed: the run's :class:`numpy.random.SeedSequence` (each robot gets one of its children) or
            one per robot; each robot's feeds its encoders' phases, its gyro and its external pose,
            so that a robot's numbers do not depend on the batch it runs in.
    """

    def __init__(self, spec: SensorSpec, batch_size: int, period: float, seed):
        self.spec, self.batch_size, self.period = spec, batch_size, float(period)
        seeds = [child(seed, i) for i in range(batch_size)] if isinstance(seed, np.random.SeedSequence) else list(seed)
        if len(seeds) != batch_size:
            raise DdmrError(f"the sensors take one seed per robot, {batch_size}, got {len(seeds)}")
        self._streams = [[child(robot_seed, k) for k in range(3)] for robot_seed in seeds]
        self.reset()

    def reset(self) -> None:
        """Back to the start of a run: the same seeds draw the same phases, biases and noise again."""
        rngs = [[np.random.default_rng(stream) for stream in streams] for streams in self._streams]
        self._gyro_rngs, self._pose_rngs = [r[1] for r in rngs], [r[2] for r in rngs]
        self._phase = np.array([r[0].uniform(0.0, 1.0, 2) for r in rngs]).reshape(-1, 2)  # where each count starts
        self.gyro_bias = self._normal(self._gyro_rngs, 1)[:, 0] * self.spec.gyro_bias
        self._start_angles = None
        self._previous_angles = None
        self._previous_rate = None

    @staticmethod
    def _normal(rngs, size: int) -> np.ndarray:
        """(B, size) standard normal numbers, each robot's row from its own stream."""
        return np.array([rng.standard_normal(size) for rng in rngs]).reshape(len(rngs), size)

    def encoders(self, wheel_angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(angle each encoder's count gives, from its start [rad], (B, 2); wheel speed as the
        difference of the counts over the period [rad/s], (B, 2): zero at the first read)."""
        angles = np.asarray(wheel_angles, dtype=float)
        if self._start_angles is None:
            self._start_angles = angles.copy()
        turned = angles - self._start_angles
        tick = self.spec.tick
        measured = turned if tick == 0 else np.floor(turned / tick + self._phase) * tick
        previous = measured if self._previous_angles is None else self._previous_angles
        self._previous_angles = measured
        return measured, (measured - previous) / self.period

    def gyro(self, yaw_rate: np.ndarray) -> np.ndarray:
        """The gyro's z rate over the last period [rad/s], (B,): the true rate averaged over the
        period (the trapezoid of its values at the period's ends: the IMU integrates its own fast
        samples), its bias and white noise; the bias then walks for one period."""
        spec, rate = self.spec, np.asarray(yaw_rate, dtype=float)
        previous = rate if self._previous_rate is None else self._previous_rate
        self._previous_rate = rate.copy()
        rate = 0.5 * (previous + rate)
        if not spec.has_gyro_noise:
            return rate
        noise = self._normal(self._gyro_rngs, 2)
        measured = rate + self.gyro_bias + spec.gyro_noise_density / math.sqrt(self.period) * noise[:, 0]
        self.gyro_bias = self.gyro_bias + spec.gyro_bias_walk * math.sqrt(self.period) * noise[:, 1]
        return measured

    def external_pose(self, time: float, pose: np.ndarray) -> PoseSample:
        """The external pose of every robot taken at ``time`` [s] from the true ``pose`` (B, 3)."""
        spec = self.spec
        noise = self._normal(self._pose_rngs, 3)
        noise *= np.array([spec.pose_sigma, spec.pose_sigma, spec.pose_heading_sigma])
        return PoseSample(float(time), np.asarray(pose, dtype=float) + noise)
