"""The sensors and the estimators of the robot as built (ddmr_mj/core/sensing.py, estimation.py).

The odometry is checked against ``diff_drive_controller``'s own integration, written out here from
its C++ source (``odometry.cpp``: ``integrateExact``, ``integrateRungeKutta2``); the EKF that
fuses a late external pose against a filter written here that is handed each pose at the moment it
was taken (no latency, no going back); its covariance against its errors on the analytic plant
(NEES within its chi-square bounds). Every stream is seeded.
"""

import math

import numpy as np
import pytest

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.estimation import GyroOdometry, PoseEKF, WheelOdometry, arc_step
from ddmr_mj.core.params import paper_table1
from ddmr_mj.core.sensing import PoseSample, Sensors, SensorSpec

MPU = {"gyro_noise_density": 8.7e-5, "gyro_bias": 8.7e-4, "gyro_bias_walk": 1.7e-5}


def _integrate_exact(x, y, heading, linear, angular):
    """diff_drive_controller's Odometry::integrateExact (and integrateRungeKutta2 below 1e-6 rad)."""
    if abs(angular) < 1e-6:
        direction = heading + angular * 0.5
        return x + linear * math.cos(direction), y + linear * math.sin(direction), heading + angular
    heading_old = heading
    r = linear / angular
    heading = heading + angular
    return (
        x + r * (math.sin(heading) - math.sin(heading_old)),
        y - r * (math.cos(heading) - math.cos(heading_old)),
        heading,
    )


def test_wheel_odometry_is_diff_drive_controllers_on_a_recorded_stream():
    rng = np.random.default_rng(4)
    radius, half_track = 0.05, 0.5
    angles = np.cumsum(rng.normal(0.2, 0.3, (400, 3, 2)), axis=0)  # three robots' encoder angles [rad]
    angles[100:120, 1] = angles[99, 1] + np.linspace(0, 1e-8, 20)[:, None]  # a straight, nearly still stretch
    odometry = WheelOdometry(radius, half_track)
    start = np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [-2.0, 3.0, -3.0]])
    odometry.reset(start, angles[0])
    for k in range(1, len(angles)):
        odometry.update(k * 0.01, angles[k], np.zeros(3), 0.01)
    for i in range(3):
        x, y, heading = start[i]
        for k in range(1, len(angles)):
            right, left = angles[k, i] - angles[k - 1, i]
            linear, angular = radius * (right + left) / 2, radius * (right - left) / (2 * half_track)
            x, y, heading = _integrate_exact(x, y, heading, linear, angular)
        np.testing.assert_allclose(odometry.pose[i], [x, y, heading], rtol=1e-12, atol=1e-12)


def test_an_arc_step_closes_a_circle_exactly():
    pose = np.array([[1.0, 0.0, math.pi / 2]])
    for _ in range(8):  # eight arcs of a unit circle about the origin
        pose = arc_step(pose, np.array([math.pi / 4]), np.array([math.pi / 4]))
    np.testing.assert_allclose(pose, [[1.0, 0.0, math.pi / 2 + 2 * math.pi]], atol=1e-12)


def test_gyro_odometry_takes_its_turn_from_the_gyro():
    odometry = GyroOdometry(0.05, 0.5)
    odometry.reset(np.zeros((1, 3)), np.zeros((1, 2)))
    odometry.update(0.1, np.array([[2.0, 2.0]]), np.array([1.0]), 0.1)  # the wheels say straight, the gyro 0.1 rad
    np.testing.assert_allclose(odometry.pose, arc_step(np.zeros((1, 3)), np.array([0.1]), np.array([0.1])))


def _reference_ekf(ekf, start, distances, rates, poses, period):
    """A filter handed each pose at the moment it was taken: for each period, predict to each pose's
    time, correct, predict to the period's end. One robot; plain loops over the same model."""
    state, covariance = np.array([*start, 0.0]), np.diag(ekf._initial_variance)
    out = []
    for k, (distance, rate) in enumerate(zip(distances, rates)):
        begin, now = k * period, 0.0
        for sample in sorted((p for p in poses if begin <= p.time < begin + period), key=lambda p: p.time):
            into = sample.time - begin
            if into > now:
                s, c = ekf._predict(state[None], covariance[None], np.array([distance]), np.array([rate]), into - now)
                state, covariance, now = s[0], c[0], into
            s, c = ekf._correct(state[None], covariance[None], sample.pose[:1])
            state, covariance = s[0], c[0]
        if period > now:
            s, c = ekf._predict(state[None], covariance[None], np.array([distance]), np.array([rate]), period - now)
            state, covariance = s[0], c[0]
        out.append(state.copy())
    return np.array(out)


def test_the_ekf_fuses_a_late_pose_as_a_filter_that_had_it_on_time():
    rng = np.random.default_rng(7)
    period, steps = 0.01, 120
    spec = SensorSpec(
        encoder_ticks=1024, **MPU, pose_rate=50.0, pose_sigma=0.005, pose_heading_sigma=0.02, pose_latency=0.023
    )
    ekf = PoseEKF(0.05, 0.5, spec, period)
    start = np.array([0.5, -0.2, 0.3])
    ekf.reset(start[None], np.zeros((1, 2)))
    angles = np.cumsum(rng.normal(0.3, 0.1, (steps + 1, 1, 2)), axis=0)
    angles[0] = 0.0
    rates = rng.normal(0.4, 0.05, steps)
    poses = [PoseSample(0.004 + 0.02 * j, (start + rng.normal(0, 0.02, 3))[None]) for j in range(60)]
    estimates = []
    for k in range(1, steps + 1):
        time = k * period
        ekf.update(time, angles[k], rates[k - 1 : k], period)
        ekf.fuse([p for p in poses if time - period < p.time + spec.pose_latency <= time + 1e-12 and p.time <= time])
        estimates.append(ekf.state[0].copy())
    distances = [0.05 * (a[0, 0] + a[0, 1]) / 2 for a in np.diff(angles, axis=0)]
    for k in (7, 40, 81, steps):  # at each, the estimate of a filter that had on time every pose arrived by then
        arrived = [p for p in poses if p.time + spec.pose_latency <= k * period + 1e-12]
        reference = _reference_ekf(ekf, start, distances[:k], rates[:k], arrived, period)
        np.testing.assert_allclose(estimates[k - 1], reference[-1], rtol=0, atol=1e-12)
    assert len(arrived) > 50


def test_the_ekf_covariance_is_consistent_on_the_analytic_plant():
    """NEES of (x, y, theta) averaged over 24 robots against its two-sided 95 % chi-square bounds
    (Wilson-Hilferty's quantiles), the filter told that the wheels do not slip: they cannot here."""
    params, period, timestep, robots = paper_table1(), 0.01, 0.001, 24
    plant = AnalyticPlant(params, timestep=timestep, batch_size=robots)
    plant.reset(np.zeros((robots, 3)))
    spec = SensorSpec(
        encoder_ticks=1024, **MPU, pose_rate=50.0, pose_sigma=0.005, pose_heading_sigma=0.02, pose_latency=0.02
    )
    sensors = Sensors(spec, robots, period, np.random.SeedSequence(11))
    ekf = PoseEKF(params.wheel_radius, params.half_track, spec, period, slip_fraction=0.0)
    angles, _ = plant.sensor_readings()
    ekf.reset(plant.pose, sensors.encoders(angles)[0])
    in_flight, nees = [], []
    rng = np.random.default_rng(5)
    torque = rng.normal(0.0, 0.3, (robots, 2)) + np.array([0.4, 0.3])
    for k in range(1, 6001):
        plant.step(torque * (1 + 0.5 * math.sin(k * 1e-3)))
        if k % 20 == 0:
            in_flight.append((k + 20, sensors.external_pose(k * timestep, plant.pose)))
        if k % 10:
            continue
        angles, yaw_rate = plant.sensor_readings()
        ekf.update(k * timestep, sensors.encoders(angles)[0], sensors.gyro(yaw_rate), period)
        ekf.fuse([sample for due, sample in in_flight if due == k])
        error = ekf.state[:, :3] - plant.pose
        nees.append(np.einsum("bi,bij,bj->b", error, np.linalg.inv(ekf.covariance[:, :3, :3]), error).mean())
    nees = np.array(nees[50:])  # after the first half second
    dof = 3 * robots
    z = 1.959964
    low, high = (dof * (1 - 2 / (9 * dof) + s * z * math.sqrt(2 / (9 * dof))) ** 3 / robots for s in (-1, 1))
    inside = np.mean((nees > low) & (nees < high))
    assert inside > 0.9, (inside, nees.mean(), low, high)


def test_a_pose_from_the_future_or_older_than_kept_is_refused():
    spec = SensorSpec(pose_rate=50.0, pose_sigma=0.01, pose_heading_sigma=0.01, pose_latency=0.02)
    ekf = PoseEKF(0.05, 0.5, spec, 0.01)
    ekf.reset(np.zeros((1, 3)), np.zeros((1, 2)))
    ekf.update(0.01, np.zeros((1, 2)), np.zeros(1), 0.01)
    with pytest.raises(DdmrError, match="arrived before its time"):
        ekf.fuse([PoseSample(0.05, np.zeros((1, 3)))])
    for k in range(2, 20):
        ekf.update(0.01 * k, np.zeros((1, 2)), np.zeros(1), 0.01)
    with pytest.raises(DdmrError, match="older than the inputs the EKF keeps"):
        ekf.fuse([PoseSample(0.0, np.zeros((1, 3)))])


def test_encoders_count_whole_ticks_from_a_random_phase():
    spec = SensorSpec(encoder_ticks=500)
    sensors = Sensors(spec, 4, 0.01, np.random.SeedSequence(1))
    turned = np.linspace(0, 3, 4)[:, None] * np.ones((4, 2))
    sensors.encoders(np.zeros((4, 2)))
    measured, speed = sensors.encoders(turned)
    tick = 2 * math.pi / 500
    np.testing.assert_allclose(measured / tick, np.round(measured / tick), atol=1e-9)  # whole counts
    assert np.all(np.abs(measured - turned) < tick)
    np.testing.assert_allclose(speed, measured / 0.01)
    exact = Sensors(SensorSpec(), 4, 0.01, np.random.SeedSequence(1))
    exact.encoders(np.zeros((4, 2)))
    np.testing.assert_array_equal(exact.encoders(turned)[0], turned)


def test_the_gyro_noise_has_its_density_its_bias_and_its_walk():
    spec = SensorSpec(**MPU)
    period, robots, samples = 0.02, 400, 500
    sensors = Sensors(spec, robots, period, np.random.SeedSequence(3))
    start_bias = sensors.gyro_bias.copy()
    readings = np.array([sensors.gyro(np.zeros(robots)) for _ in range(samples)])
    assert abs(np.std(start_bias) / spec.gyro_bias - 1) < 0.15  # turn-on bias, across robots
    white = readings[1:] - readings[:-1]  # the bias moves little between two samples
    assert abs(np.std(white) / (math.sqrt(2) * spec.gyro_noise_density / math.sqrt(period)) - 1) < 0.05
    walked = sensors.gyro_bias - start_bias
    assert abs(np.std(walked) / (spec.gyro_bias_walk * math.sqrt(samples * period)) - 1) < 0.15


def test_each_sensor_draws_its_own_stream():
    base = SensorSpec(encoder_ticks=100, pose_rate=10.0, pose_sigma=0.01)
    noisy = SensorSpec(encoder_ticks=100, pose_rate=10.0, pose_sigma=0.01, **MPU)
    one, two = (Sensors(spec, 3, 0.01, np.random.SeedSequence(9)) for spec in (base, noisy))
    angles = np.full((3, 2), 1.234)
    for sensors in (one, two):
        sensors.encoders(np.zeros((3, 2)))
    np.testing.assert_array_equal(one.encoders(angles)[0], two.encoders(angles)[0])
    np.testing.assert_array_equal(
        one.external_pose(0.0, np.zeros((3, 3))).pose, two.external_pose(0.0, np.zeros((3, 3))).pose
    )
    assert not np.array_equal(one.gyro(np.zeros(3)), two.gyro(np.zeros(3)))
    two.reset()  # a reset draws the same numbers again
    again = Sensors(noisy, 3, 0.01, np.random.SeedSequence(9))
    np.testing.assert_array_equal(two.gyro(np.zeros(3)), again.gyro(np.zeros(3)))


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("encoder_ticks", 0, "encoder ticks must be a positive whole number"),
        ("encoder_ticks", 2.5, "encoder ticks must be a positive whole number"),
        ("gyro_noise_density", -1.0, "gyro noise density must be a finite number >= 0"),
        ("gyro_bias", math.nan, "gyro bias must be a finite number >= 0"),
        ("pose_rate", 0.0, "pose rate must be a positive number of Hz"),
        ("pose_latency", math.inf, "pose latency must be a finite number >= 0"),
    ],
)
def test_a_bad_sensor_number_is_one_line(field, value, fragment):
    with pytest.raises(DdmrError, match=fragment):
        SensorSpec(**{field: value})
