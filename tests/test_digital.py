"""The closed loop as a robot runs it (ddmr_mj/core/digital.py): its rate, its delay, its sensors,
its motor, on both plants; and the ideal loop left as it was, bit for bit."""

import dataclasses

import numpy as np
import pytest

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.closed_loop import simulate
from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.digital import DigitalDrive
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.estimation import exact_dead_reckoning
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.realism import RealismConfig, drive_of
from ddmr_mj.core.references import sample_reference
from ddmr_mj.core.sensing import SensorSpec
from ddmr_mj.core.stacked import split_traces
from ddmr_mj.mj.as_built import load_as_built
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.mj.settings import ModelSettings


class Recorder:
    """A controller that notes when it was called and returns its call's number as the torque."""

    def __init__(self):
        self.calls = []

    def reset(self):
        self.calls = []

    def __call__(self, obs):
        self.calls.append((obs.time, obs.period))
        return np.full((len(obs.pose), 2), float(len(self.calls)))


@pytest.fixture(scope="module")
def robot():
    return load_robot("ddmr", settings=ModelSettings(imu_sensors=True))


def test_the_controller_runs_at_its_rate_and_its_output_lands_late(robot):
    plant = AnalyticPlant(robot.params, timestep=robot.timestep)
    reference = sample_reference("circle", duration=0.1, timestep=robot.timestep)
    controller = Recorder()
    traces = simulate(plant, controller, reference, drive=DigitalDrive(control_period=0.02, delay=0.0125))
    times = [time for time, _ in controller.calls]
    np.testing.assert_allclose(times, np.arange(0, 0.1001, 0.02))
    assert {period for _, period in controller.calls} == {0.02}
    # the call at step 20 j gives j + 1; it lands 13 steps later (12.5 ms up to the next 1 ms step)
    expected = np.zeros(len(reference.time))
    for j in range(len(times)):
        expected[20 * j + 13 :] = j + 1
    np.testing.assert_array_equal(traces.torque[:, 0, 0], expected)


class Watcher(Recorder):
    """A :class:`Recorder` that also keeps what each call saw: the pose and the reference pose."""

    def __call__(self, obs):
        self.seen = getattr(self, "seen", []) + [(obs.pose.copy(), obs.reference_pose.copy())]
        return super().__call__(obs)


def test_a_predicting_controller_acts_for_the_moment_its_output_lands(robot):
    """With ``predict``: the call at t sees the reference of t + delay (its time too), and its pose
    carried forward that far along the arc of the measured speeds."""
    plant = AnalyticPlant(robot.params, timestep=robot.timestep)
    reference = sample_reference("circle", duration=0.1, timestep=robot.timestep)
    plain, ahead = Watcher(), Watcher()
    drive = DigitalDrive(control_period=0.02, delay=0.0125)
    simulate(plant, plain, reference, drive=drive)
    simulate(plant, ahead, reference, drive=dataclasses.replace(drive, predict=True))
    last = len(reference.time) - 1
    ahead_steps = np.minimum(np.arange(0, last + 1, 20) + 13, last)  # 13 steps ahead, never past the run
    np.testing.assert_allclose([time for time, _ in ahead.calls], reference.time[ahead_steps])
    for j, (_, reference_pose) in enumerate(ahead.seen):
        np.testing.assert_array_equal(reference_pose[0], reference.pose[ahead_steps[j]])
    # the first call: on the reference at its speed, the pose carried 13 ms along its arc
    (pose, _), (predicted, _) = plain.seen[0], ahead.seen[0]
    v, w = reference.velocity[0]
    np.testing.assert_allclose(predicted[0, 2], pose[0, 2] + w * 0.013, atol=1e-12)
    assert np.hypot(*(predicted[0, :2] - pose[0, :2])) == pytest.approx(2 * v / w * np.sin(w * 0.013 / 2), rel=1e-9)
    with pytest.raises(DdmrError, match="predict takes true or false"):
        DigitalDrive(delay=0.01, predict="yes")
    with pytest.raises(DdmrError, match="this loop has none: give --delay"):
        DigitalDrive(control_period=0.01, predict=True)


def test_a_period_or_a_delay_that_does_not_fit_is_one_line(robot):
    plant = AnalyticPlant(robot.params, timestep=robot.timestep)
    reference = sample_reference("circle", duration=0.1, timestep=robot.timestep)
    with pytest.raises(DdmrError, match="control period must be a whole number of physics steps"):
        simulate(plant, Recorder(), reference, drive=DigitalDrive(control_period=0.0025))
    with pytest.raises(DdmrError, match="delay 0.2 s is longer than the run"):
        simulate(plant, Recorder(), reference, drive=DigitalDrive(delay=0.2))
    with pytest.raises(DdmrError, match="delay must be a finite number of seconds >= 0"):
        DigitalDrive(delay=-0.01)
    with pytest.raises(DdmrError, match="the drive has a DC motor but the plant's wheels take torques"):
        simulate(plant, Recorder(), reference, drive=DigitalDrive(motor=DCMotor(1.0, 0.1, supply_voltage=12.0)))


def test_the_digital_loop_at_the_physics_rate_on_the_truth_is_the_ideal_loop(robot):
    """A drive that runs every step, on time, on the truth goes through the digital loop and gives the
    ideal loop's run bit for bit (its posture error is wrapped: equal to rounding)."""
    reference = sample_reference("circle", duration=0.3, timestep=robot.timestep)
    starts = [(1.0, -1.0, 0.0), (0.0, 0.0, 0.0)]
    for plant in (MujocoPlant(robot, batch_size=2), AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=2)):
        runs = []
        for drive in (None, DigitalDrive(control_period=robot.timestep)):
            cascade = Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=robot.timestep)
            runs.append(simulate(plant, cascade, reference, starts, drive=drive))
        assert runs[0].estimate is None and runs[1].estimate is not None  # the second did go through it
        for field in ("pose", "wheel_speeds", "torque", "command", "wheel_reference"):
            np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))
        np.testing.assert_allclose(runs[0].error, runs[1].error, rtol=0, atol=1e-15)
    assert drive_of(RealismConfig()) is None  # --realism ideal takes the ideal path itself


def test_reading_mujocos_sensors_leaves_the_run_as_it_was(robot):
    torque = np.array([[0.3, 0.1]])
    runs = []
    for read in (False, True):
        plant = MujocoPlant(robot)
        plant.reset(np.zeros((1, 3)))
        for k in range(300):
            if read and k % 7 == 0:
                plant.sensor_readings()
            plant.step(torque)
        runs.append(plant.datas[0].qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_both_plants_encoders_and_gyro_read_the_motion(robot):
    """Rolling without slip on a turn, each plant's wheel angles are its speeds' integral and its gyro
    the yaw rate of its pose."""
    torque = np.array([[0.25, 0.1]])
    for plant in (MujocoPlant(robot), AnalyticPlant(robot.params, timestep=robot.timestep)):
        plant.reset(np.zeros((1, 3)))
        angles0, _ = plant.sensor_readings()
        speeds, headings = [plant.wheel_speeds[0]], [plant.pose[0, 2]]
        for _ in range(1000):
            plant.step(torque)
            speeds.append(plant.wheel_speeds[0])
            headings.append(plant.pose[0, 2])
        angles, yaw_rate = plant.sensor_readings()
        speeds = np.array(speeds)
        turned = np.sum(0.5 * robot.timestep * (speeds[1:] + speeds[:-1]), axis=0)
        np.testing.assert_allclose(angles[0] - angles0[0], turned, rtol=2e-3)
        rate = (headings[-1] - headings[-3]) / (2 * robot.timestep)
        assert abs(yaw_rate[0] - rate) < 2e-3 * abs(rate) + 1e-4, (type(plant).__name__, yaw_rate, rate)


def test_a_voltage_drive_gives_the_commanded_torque_at_the_true_speed(robot):
    """With the truth sensed and no delay, the volts the loop sends give, within the supply: with
    the back-EMF compensated at the measured speed, the limited command exactly; at the controller's
    wheel-speed reference (the default), the command plus the motor's damping times the wheel's
    speed error, within the limit."""
    motor = load_as_built(resolve_model("ddmr")).motor
    reference = sample_reference("circle", duration=1.0, timestep=robot.timestep)
    cascade = Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=robot.timestep)
    for back_emf in ("measured", "reference"):
        plant = AnalyticPlant(robot.params, timestep=robot.timestep, motor=motor)
        drive = DigitalDrive(motor=motor, back_emf=back_emf)
        traces = simulate(plant, cascade, reference, [(0.2, -0.1, 0.0)], torque_limit=0.5, drive=drive)
        asked = np.clip(traces.torque_command, -0.5, 0.5)
        if back_emf == "reference":
            pull = motor.back_emf_damping * (traces.wheel_reference - traces.wheel_speeds)
            assert np.abs(pull).max() > 1e-3  # the wheels are off their references at times
            asked = np.clip(asked + pull, -0.5, 0.5)
        least, most = motor.envelope(traces.wheel_speeds)
        inside = (asked >= least) & (asked <= most)
        assert inside.mean() > 0.9
        np.testing.assert_allclose(traces.torque[inside], asked[inside], atol=1e-9)
        assert np.all(traces.torque <= most + 1e-9) and np.all(traces.torque >= least - 1e-9)


def test_sensing_runs_on_the_estimate_and_records_the_truth(robot):
    reference = sample_reference("circle", duration=2.0, timestep=robot.timestep)
    spec = SensorSpec(encoder_ticks=1024, gyro_noise_density=8.7e-5, gyro_bias=8.7e-4, gyro_bias_walk=1.7e-5)
    drive = DigitalDrive(control_period=0.01, delay=0.01, sensors=spec, estimator="gyro-odometry", seed=2)
    plant = AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=2)
    cascade = Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=0.01)
    traces = simulate(plant, cascade, reference, [(0.5, -0.5, 0.0), (0.0, 0.0, 0.0)], drive=drive)
    estimate_error = traces.estimate - traces.pose
    assert 0 < np.abs(estimate_error[-1]).max() < 0.05  # it drifts a little, it is not the truth
    np.testing.assert_array_equal(estimate_error[0], 0.0)  # the start is known
    again = simulate(plant, cascade, reference, [(0.5, -0.5, 0.0), (0.0, 0.0, 0.0)], drive=drive)
    np.testing.assert_array_equal(traces.pose, again.pose)  # seeded
    other = simulate(
        plant, cascade, reference, [(0.5, -0.5, 0.0), (0.0, 0.0, 0.0)], drive=dataclasses.replace(drive, seed=3)
    )
    assert not np.array_equal(traces.estimate, other.estimate)
    first, second = split_traces(traces, [1, 1])  # a stacked batch's parts each keep their own robots' estimate
    np.testing.assert_array_equal(second.estimate[:, 0], traces.estimate[:, 1])
    assert first.estimate.shape == second.estimate.shape == (len(reference.time), 1, 3)


@pytest.mark.parametrize("estimator", ["odometry", "gyro-odometry"])
def test_the_drift_comes_apart_into_the_sensors_and_the_slip(robot, estimator):
    """The loop records the sensors' true readings beside the estimate: dead reckoning on them is the
    estimate itself when the sensors are exact (to rounding), and on the analytic plant (it cannot
    slip) it stays on the truth but for its integration's error, far below what the counts and the gyro's
    noise make of the estimate. (Under a limit: the unlimited paper cascade's wheel accelerations
    take the trapezoid of the wheel speeds millimetres off the plant's RK4 in 2 s.)"""
    reference = sample_reference("circle", duration=2.0, timestep=robot.timestep)
    plant = AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=2)
    cascade = Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=0.01)
    starts = [(0.5, -0.5, 0.0), (0.0, 0.0, 0.0)]
    params, every = robot.params, 10
    noisy = SensorSpec(encoder_ticks=1024, gyro_noise_density=8.7e-5, gyro_bias=8.7e-4, gyro_bias_walk=1.7e-5)
    parts = {}
    for name, spec in (("exact", SensorSpec()), ("noisy", noisy)):
        drive = DigitalDrive(control_period=0.01, delay=0.01, sensors=spec, estimator=estimator, seed=4)
        traces = simulate(plant, cascade, reference, starts, torque_limit=0.5, drive=drive)
        pose, angles, rate = (t[::every] for t in (traces.pose, traces.wheel_angles, traces.gyro_rate))
        assert angles.shape == (len(pose), 2, 2) and rate.shape == (len(pose), 2) and np.isfinite(rate).all()
        reckoned = exact_dead_reckoning(
            traces.time[::every], pose[0], angles, rate, params.wheel_radius, params.half_track, estimator
        )
        estimate = traces.estimate[::every]
        parts[name] = (np.abs(estimate - reckoned).max(), np.hypot(*(reckoned - pose)[..., :2].T).max())
    assert parts["exact"][0] < 1e-12  # the estimate is the dead reckoning of the readings recorded
    sensors, arc = parts["noisy"]
    assert sensors > 1e-4 and arc < 2e-5 and arc < 0.1 * sensors
    with pytest.raises(DdmrError, match="exact dead reckoning is of odometry or gyro-odometry"):
        exact_dead_reckoning(traces.time[:2], pose[0], angles[:2], rate[:2], 0.05, 0.25, "ekf")
