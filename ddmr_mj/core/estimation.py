r"""What the controller sees when the robot senses: its pose estimated from the sensors. Pure NumPy.

Three estimators, each for a batch of B robots, each updated once per control period from the
encoder angles and the gyro rate of :class:`~ddmr_mj.core.sensing.Sensors`:

* :class:`WheelOdometry`: ``diff_drive_controller``'s odometry: the distance
  ds = R (dphi_r + dphi_l) / 2 and the turn dtheta = R (dphi_r - dphi_l) / (2 L) of each period,
  integrated exactly along the arc (:func:`arc_step`);
* :class:`GyroOdometry`: the distance from the encoders, the turn from the gyro (as the
  TurtleBot3's firmware does: its heading comes from the IMU), along the same arc;
* :class:`PoseEKF`: the same motion with the gyro's bias in the state, [x, y, theta, b], and the
  external pose fused as it arrives: a pose taken at t_m and delivered a latency later is fused at
  t_m, by going back to the estimate of the period that holds t_m, predicting to t_m, correcting,
  and predicting forward again through the inputs kept since (the estimate is then what a filter
  that had the pose at t_m would hold). Its process noise: a slip of ``slip_fraction`` of each
  period's distance along and across the heading, the gyro's white noise (density^2 T on the
  turn) and the bias's walk; the encoders' quantisation is none (its error does not accumulate).

Signs and units: pose (x [m], y [m], theta [rad], not wrapped); rates [rad/s]; periods [s].
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.sensing import PoseSample, SensorSpec

ESTIMATORS = ("odometry", "gyro-odometry", "ekf")
SLIP_FRACTION = 0.01  # [-] of each period's distance, along and across the heading (PoseEKF's default; ours)
_STRAIGHT = 1e-6  # [rad] below this turn a period is integrated as a straight step (diff_drive_controller's)


def arc_step(pose: np.ndarray, distance: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """The poses (B, 3) after moving ``distance`` [m] while turning ``turn`` [rad] along a circular
    arc (``diff_drive_controller``'s ``integrateExact``; second-order Runge-Kutta below 1e-6 rad)."""
    x, y, theta = pose[:, 0], pose[:, 1], pose[:, 2]
    straight = np.abs(turn) < _STRAIGHT
    safe_turn = np.where(straight, 1.0, turn)
    radius = distance / safe_turn
    heading = theta + turn
    middle = theta + 0.5 * turn
    out = np.empty_like(pose)
    out[:, 0] = np.where(straight, x + distance * np.cos(middle), x + radius * (np.sin(heading) - np.sin(theta)))
    out[:, 1] = np.where(straight, y + distance * np.sin(middle), y - radius * (np.cos(heading) - np.cos(theta)))
    out[:, 2] = heading
    return out


class WheelOdometry:
    """Pose from the wheel encoders alone.

    Args:
        wheel_radius: R [m]; half_track: L [m] (the robot's, as the controller knows them).
    """

    name = "odometry"

    def __init__(self, wheel_radius: float, half_track: float):
        self.wheel_radius, self.half_track = float(wheel_radius), float(half_track)
        self.pose = np.zeros((0, 3))
        self._angles = None

    def reset(self, pose: np.ndarray, encoder_angles: np.ndarray | None = None) -> None:
        """Start at ``pose`` (B, 3) (the robot's known start), the encoders reading ``encoder_angles`` (B, 2) [rad]."""
        self.pose = np.array(pose, dtype=float)
        self._angles = None if encoder_angles is None else np.array(encoder_angles, dtype=float)

    def _increments(self, encoder_angles: np.ndarray) -> np.ndarray:
        previous = encoder_angles if self._angles is None else self._angles
        self._angles = encoder_angles.copy()
        return encoder_angles - previous

    def update(self, time: float, encoder_angles: np.ndarray, gyro_rate: np.ndarray, period: float) -> None:
        """One control period: the encoders' angles (B, 2) [rad] and the gyro's rate (B,) [rad/s]."""
        turned = self._increments(encoder_angles)
        radius = self.wheel_radius
        distance = radius * (turned[:, 0] + turned[:, 1]) / 2
        turn = radius * (turned[:, 0] - turned[:, 1]) / (2 * self.half_track)
        self.pose = arc_step(self.pose, distance, turn)

    def fuse(self, samples: list[PoseSample]) -> None:
        """Odometry fuses no external pose."""


class GyroOdometry(WheelOdometry):
    """The distance from the encoders, the turn from the gyro's rate over the period."""

    name = "gyro-odometry"

    def update(self, time: float, encoder_angles: np.ndarray, gyro_rate: np.ndarray, period: float) -> None:
        turned = self._increments(encoder_angles)
        distance = self.wheel_radius * (turned[:, 0] + turned[:, 1]) / 2
        self.pose = arc_step(self.pose, distance, gyro_rate * period)


class PoseEKF(WheelOdometry):
    """An extended Kalman filter on [x, y, theta, gyro bias], fusing a delayed external pose.

    Args:
        wheel_radius, half_track: the robot's R and L [m].
        spec: the sensors (their noise sets the filter's).
        period: the control period [s].
        slip_fraction: the wheels' slip as a share of each period's distance (process noise).
        initial_sigma: the start's standard deviations (x [m], y [m], theta [rad], bias [rad/s]).
    """

    name = "ekf"

    def __init__(self, wheel_radius, half_track, spec: SensorSpec, period: float, *, slip_fraction=SLIP_FRACTION,
                 initial_sigma=(0.005, 0.005, 0.005, None)):  # fmt: skip
        super().__init__(wheel_radius, half_track)
        if not (0 <= slip_fraction < 1):
            raise DdmrError(f"slip fraction must be in [0, 1), got {slip_fraction!r}")
        self.spec, self.period, self.slip_fraction = spec, float(period), float(slip_fraction)
        bias = max(spec.gyro_bias, 1e-6) if initial_sigma[3] is None else initial_sigma[3]
        self._initial_variance = np.square(np.array([*initial_sigma[:3], bias], dtype=float))
        self._pose_variance = np.square([spec.pose_sigma, spec.pose_sigma, spec.pose_heading_sigma])
        latency_periods = math.ceil(spec.pose_latency / self.period + 1e-9)
        pose_periods = 0 if spec.pose_rate is None else math.ceil(1 / (spec.pose_rate * self.period))
        self._keep = latency_periods + pose_periods + 2  # periods of inputs kept to go back to
        self.state, self.covariance = np.zeros((0, 4)), np.zeros((0, 4, 4))

    def reset(self, pose: np.ndarray, encoder_angles: np.ndarray | None = None) -> None:
        super().reset(pose, encoder_angles)
        batch = len(self.pose)
        self.state = np.zeros((batch, 4))
        self.state[:, :3] = self.pose
        self.covariance = np.repeat(np.diag(self._initial_variance)[None], batch, axis=0)
        self._time = 0.0
        self._history = []  # per period: (start time [s], state, covariance, distance, gyro rate)

    def update(self, time: float, encoder_angles: np.ndarray, gyro_rate: np.ndarray, period: float) -> None:
        turned = self._increments(encoder_angles)
        distance = self.wheel_radius * (turned[:, 0] + turned[:, 1]) / 2
        rate = np.asarray(gyro_rate, dtype=float).copy()
        # one period: [its start time [s], the estimate then, the covariance, its distance, its rate, poses fused in it]
        self._history.append([time - period, self.state, self.covariance, distance, rate, []])
        del self._history[: -self._keep]
        self.state, self.covariance = self._through(self._history[-1])
        self._time = float(time)
        self.pose = self.state[:, :3].copy()

    def _through(self, period: list) -> tuple[np.ndarray, np.ndarray]:
        """The estimate at the end of ``period`` (a history entry): predicted from its start to each
        pose fused in it (in the order they were taken), corrected there, and on to its end."""
        start, state, covariance, distance, rate, samples = period
        now = 0.0
        for sample in sorted(samples, key=lambda s: s.time):
            into = sample.time - start
            if into > now:
                state, covariance = self._predict(state, covariance, distance, rate, into - now)
                now = into
            state, covariance = self._correct(state, covariance, sample.pose)
        if self.period > now:
            state, covariance = self._predict(state, covariance, distance, rate, self.period - now)
        return state, covariance

    def _predict(self, state, covariance, distance, rate, duration):
        """The state and covariance after ``duration`` [s] of a period whose distance [m] and gyro rate
        [rad/s] are given (a part of a period moves that part of its distance)."""
        share = duration / self.period
        moved, turn = distance * share, (rate - state[:, 3]) * duration
        out = state.copy()
        out[:, :3] = arc_step(state[:, :3], moved, turn)
        middle = state[:, 2] + 0.5 * turn
        cos, sin = np.cos(middle), np.sin(middle)
        jacobian = np.repeat(np.eye(4)[None], len(state), axis=0)
        jacobian[:, 0, 2], jacobian[:, 1, 2] = -moved * sin, moved * cos
        jacobian[:, 0, 3], jacobian[:, 1, 3] = 0.5 * duration * moved * sin, -0.5 * duration * moved * cos
        jacobian[:, 2, 3] = -duration
        spec = self.spec
        # The encoders' quantisation is no process noise: each period's count error is the difference
        # of two quantisation errors, so their sum over any stretch is one count at most (bounded, not
        # a random walk); modelled as one, it made the filter too cautious (NEES 1.9 for 3).
        along = (self.slip_fraction * moved) ** 2
        across = (self.slip_fraction * moved) ** 2
        noise = np.zeros((len(state), 4, 4))
        noise[:, 0, 0] = along * cos**2 + across * sin**2
        noise[:, 1, 1] = along * sin**2 + across * cos**2
        noise[:, 0, 1] = noise[:, 1, 0] = (along - across) * cos * sin
        noise[:, 2, 2] = spec.gyro_noise_density**2 * duration
        noise[:, 3, 3] = spec.gyro_bias_walk**2 * duration + 1e-18 * duration  # a floor keeps P positive
        return out, jacobian @ covariance @ jacobian.transpose(0, 2, 1) + noise

    def _correct(self, state, covariance, measured: np.ndarray):
        innovation = measured - state[:, :3]
        innovation[:, 2] = np.angle(np.exp(1j * innovation[:, 2]))  # the heading's difference, wrapped
        projected = covariance[:, :3, :3] + np.diag(self._pose_variance)
        gain = covariance[:, :, :3] @ np.linalg.inv(projected)
        state = state + np.einsum("bij,bj->bi", gain, innovation)
        kept = np.eye(4)[None] - gain @ np.eye(4)[None, :3, :]
        # Joseph's form: the covariance stays symmetric and positive under rounding
        covariance = kept @ covariance @ kept.transpose(0, 2, 1) + gain @ np.diag(self._pose_variance) @ gain.transpose(0, 2, 1)  # fmt: skip
        return state, covariance

    def fuse(self, samples: list[PoseSample]) -> None:
        """Fuse the external poses that arrived this period, each at the time it was taken: each goes
        into the period that holds its time, and the estimate is made again from the first of them."""
        if not samples:
            return
        history, first = self._history, len(self._history)
        starts = [period[0] for period in history]
        for sample in samples:
            if sample.time > self._time + 1e-12:
                raise DdmrError(f"an external pose taken at {sample.time:g} s arrived before its time")
            if not history:  # at the start, before any period
                self.state, self.covariance = self._correct(self.state, self.covariance, sample.pose)
                continue
            j = min(int(np.searchsorted(starts, sample.time + 1e-12, side="right")) - 1, len(history) - 1)
            if j < 0:
                raise DdmrError(f"an external pose taken at {sample.time:g} s is older than the inputs the EKF keeps")
            history[j][5].append(sample)
            first = min(first, j)
        if first == len(history):
            self.pose = self.state[:, :3].copy()
            return
        state, covariance = self._through(history[first])
        for period in history[first + 1 :]:  # the later periods again, from the corrected estimate
            period[1], period[2] = state, covariance
            state, covariance = self._through(period)
        self.state, self.covariance = state, covariance
        self.pose = self.state[:, :3].copy()


def make_estimator(name: str, wheel_radius: float, half_track: float, spec: SensorSpec, period: float):
    """The estimator ``name`` (one of :data:`ESTIMATORS`)."""
    if name == "odometry":
        return WheelOdometry(wheel_radius, half_track)
    if name == "gyro-odometry":
        return GyroOdometry(wheel_radius, half_track)
    if name == "ekf":
        return PoseEKF(wheel_radius, half_track, spec, period)
    raise DdmrError(f"unknown estimator {name!r}; choose one of {', '.join(ESTIMATORS)}")


def exact_dead_reckoning(time: np.ndarray, start: np.ndarray, wheel_angles: np.ndarray, gyro_rate: np.ndarray,
                         wheel_radius: float, half_track: float, estimator: str = "gyro-odometry") -> np.ndarray:  # fmt: skip
    """The dead reckoning of ``estimator`` (``odometry`` or ``gyro-odometry``) on exact sensors, (T, B, 3),
    from the pose ``start`` (B, 3), at the control samples ``time`` [s] (T,): the sensors' true
    readings, the wheels' angles (T, B, 2) [rad] and the gyro's rate (T, B) [rad/s], taken as the
    estimators take them (the gyro's over a period: the trapezoid of its ends) with no quantisation,
    bias or noise. Against the true pose, what is left is what the wheels' slip makes of the
    estimate (and the integration's error: all of it on a plant that cannot slip); against the
    estimate, what the sensors' quantisation and noise make of it."""
    if estimator not in ("odometry", "gyro-odometry"):
        raise DdmrError(f"exact dead reckoning is of odometry or gyro-odometry, got {estimator!r}")
    odometry = (WheelOdometry if estimator == "odometry" else GyroOdometry)(wheel_radius, half_track)
    odometry.reset(start, wheel_angles[0])
    poses = [odometry.pose.copy()]
    for k in range(1, len(time)):
        period = float(time[k] - time[k - 1])
        odometry.update(float(time[k]), wheel_angles[k], 0.5 * (gyro_rate[k - 1] + gyro_rate[k]), period)
        poses.append(odometry.pose.copy())
    return np.array(poses)
