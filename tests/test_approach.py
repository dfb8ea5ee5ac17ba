"""The approach of a robot as built: the governor's far field and wheel budget, and the drive's
back-EMF compensation at the wheel-speed reference (the TurtleBot 2.2 m from a 0.1 m circle)."""

import dataclasses
import functools
import math

import numpy as np
import pytest
from lab_robots import TURTLEBOT_LAB, turtlebot_lab_run

from ddmr_mj.core.config import ExperimentConfig
from ddmr_mj.core.digital import DigitalDrive, DigitalLoop
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import design
from ddmr_mj.core.feasible.governor import FeasibleGovernor
from ddmr_mj.core.feasible.virtual_robot import far_field_sample
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.outer import posture_error
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.studies import feasible
from ddmr_mj.studies.circle import run_circle

GAINS = (0.15, 7.0, 90.0, 0.02, 1.0, 1.0, 0.6, 0.43)  # a bounded law's (V, W, k, l, alpha, beta, e, a)


def test_the_far_field_pursues_the_point_along_the_line_of_sight_and_hands_over_near_it():
    """Within ``near`` the sample and gains as given; beyond ``far`` the heading of the line of sight,
    no velocity and the speed bound ``speed``; linear in the distance between."""
    near, far, speed = 0.025, 0.1, 0.16
    sample = (0.3, 0.07, 0.7)  # theta_d [rad], v_d [m/s], omega_d [rad/s] at the point (1, 1)
    close = far_field_sample(0.99, 1.0, 1.0, 1.0, *sample, GAINS, (near, far), speed)
    assert close == (*sample, GAINS, 0.0)
    x, y = 1.0 - 0.3, 1.0 - 0.4  # 0.5 m away
    theta, v_d, omega_d, gains, weight = far_field_sample(x, y, 1.0, 1.0, *sample, GAINS, (near, far), speed)
    assert weight == 1.0 and theta == pytest.approx(math.atan2(0.4, 0.3))
    assert (v_d, omega_d, gains) == (0.0, 0.0, (speed, *GAINS[1:]))
    x = 1.0 - (near + 0.25 * (far - near))  # a quarter of the way out, straight behind the point
    theta, v_d, omega_d, gains, weight = far_field_sample(x, 1.0, 1.0, 1.0, *sample, GAINS, (near, far), speed)
    assert weight == pytest.approx(0.25) and theta == pytest.approx(0.75 * 0.3)  # the line of sight: 0
    assert (v_d, omega_d) == pytest.approx((0.75 * 0.07, 0.75 * 0.7))
    assert gains[0] == pytest.approx(GAINS[0] + 0.25 * (speed - GAINS[0])) and gains[1:] == GAINS[1:]


def _turtlebot_lab(**overrides):
    """The TurtleBot's lab loop on its circle of 0.1 m (:data:`lab_robots.TURTLEBOT_LAB`) and ``overrides``."""
    return TURTLEBOT_LAB | overrides


class _Captured(Exception):
    pass


@functools.cache
def _turtlebot_governor_terms():
    """(limits, reference function, control period, governor settings) of the TurtleBot's lab run:
    what its feasible cascade's governor is made of, captured where the cascade is made."""
    got = {}

    def capture(laws, params, limits, function, period, *rest):
        got.update(limits=limits, function=function, period=period, settings=rest[1])
        raise _Captured

    original, feasible.stacked_feasible = feasible.stacked_feasible, capture
    try:
        with pytest.raises(_Captured):
            run_circle(with_overrides(ExperimentConfig(), _turtlebot_lab()))
    finally:
        feasible.stacked_feasible = original
    return got["limits"], got["function"], got["period"], got["settings"]


def _virtual_robot_alone(seconds=20.0):
    """The governor alone from the paper's starts at rest: its poses and velocities every period,
    the distance of each to the reference (at the run's clock), and the period."""
    limits, function, period, settings = _turtlebot_governor_terms()
    governor = FeasibleGovernor(limits, function, period, settings)
    governor.start(np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((2, 2)))
    poses, velocities, errors = [], [], []
    for k in range(round(seconds / period)):
        pose, velocity, _ = governor.step()
        reference, _ = function.pose_velocity(np.full(2, k * period))
        poses.append(pose.copy()), velocities.append(velocity.copy()), errors.append(posture_error(pose, reference))
    return np.array(poses), np.array(velocities), np.array(errors), period, governor


def test_the_virtual_robot_reaches_a_small_circle_far_away_within_its_wheels_top_speed(monkeypatch):
    """2.2 m from the TurtleBot's circle (0.1 m, slowed by its motor to 0.070 m/s): the virtual robot
    holds 2 cm and 0.02 rad of the reference within 17.5 s of the paper's starts, asking no wheel
    more than catch_up_share of its top speed; without the far field it is still far off at 20 s."""
    _, velocities, errors, period, governor = _virtual_robot_alone()
    time = np.arange(len(errors)) * period
    off = (np.hypot(errors[..., 0], errors[..., 1]) > 0.02) | (np.abs(wrap_angle(errors[..., 2])) > 0.02)
    last_off = np.array([time[off[:, i]].max() for i in range(2)])
    assert np.all(last_off < 17.5), last_off
    # Its command keeps |v|/speed + |omega|/turn <= 1 (catch_up_share of the top speed); its velocity
    # follows the command through a lag and may overshoot it a little, never to a wheel's top speed.
    speed, turn = governor.gains.wheel_budget
    used = np.abs(velocities[..., 0]) / speed + np.abs(velocities[..., 1]) / turn
    assert 0.95 < used.max() < 1 / governor.settings.catch_up_share
    # At 50 Hz it is stepped 8 times a period (its join search's 2.8 ms); stepped once, its heading
    # loop at 20 ms turned it back and forth at 7 Hz, 0.08-1.28 rad/s about the circle's 0.70.
    assert governor.substeps == 8
    turning = velocities[-100:, :, 1]  # the last 2 s, on the reference
    assert np.abs(turning - governor.reference.max_turn_rate).max() < 0.01
    monkeypatch.setattr(design, "_FAR_FIELD", (math.inf, math.inf))
    *_, errors_without, _, _ = _virtual_robot_alone()
    assert np.hypot(errors_without[-1, :, 0], errors_without[-1, :, 1]).min() > 0.1


def test_the_far_field_is_off_for_a_line_and_for_an_ideal_torque_source():
    """(r/4, r) of the circle's turning radius r = v_n/omega_n with a top speed, never within the
    posture law's length l and 4 l; none on a line or for an ideal torque source, which has no
    wheel budget and steps its virtual robot once a period."""
    import ddmr_mj as dd
    from ddmr_mj.core.feasible import ReferenceFunction
    from ddmr_mj.core.references import REFERENCES

    limits, function, period, settings = _turtlebot_governor_terms()
    length = design.governor_gains(limits, function, settings).law.length  # 0.020 m: below r/4 and r/4
    assert length < 0.025 and design._far_field(limits, function, length) == pytest.approx((0.025, 0.1), rel=1e-6)
    # a law whose length is the circle's (the paper's robot: 1.15 m on 1 m): not within it and 4 of it
    assert design._far_field(limits, function, 0.2) == pytest.approx((0.2, 0.8))
    line = ReferenceFunction(
        dd.sample_reference, "line", speed=0.07, turn_rate=0.7, start=(2.0, 1.0, 0.5),
        period=REFERENCES["line"].period, row=REFERENCES["line"].row,
    )  # fmt: skip
    assert design._far_field(limits, line, length) == (math.inf, math.inf)
    ideal = dataclasses.replace(limits, max_wheel_speed=math.inf)
    assert design._far_field(ideal, function, length) == (math.inf, math.inf)
    assert design.governor_gains(ideal, function, settings).wheel_budget == (math.inf, math.inf)
    assert FeasibleGovernor(ideal, function, period, settings).substeps == 1


def _motor():
    return DCMotor.from_nominal(12.0, 1.4, 6.0, supply_voltage=12.0)


def test_the_drive_compensates_the_back_emf_at_the_wheel_reference_within_the_limit():
    """The volts give the torque asked plus b_m (w_ref - w_meas) at the measured speed, clipped to the
    limit; a row without a reference (NaN), and the drive told ``measured``, compensate at the
    measurement: the torque asked."""
    motor = _motor()
    b = motor.back_emf_damping
    loop = DigitalLoop.__new__(DigitalLoop)  # plant_input reads the drive alone
    loop.drive = DigitalDrive(control_period=0.02, motor=motor)
    torque = np.array([[0.01, -0.02], [0.01, -0.02], [0.01, -0.02]])
    measured = np.array([[2.0, 1.0], [2.0, 1.0], [2.0, 1.0]])
    reference = np.array([[2.1, 0.95], [2.0 + 1.0 / b, 1.0], [np.nan, np.nan]])
    volts = loop.plant_input(torque, measured, reference, limit=0.1)
    got = motor.wheel_torque(volts, measured)
    expected = [[0.01 + 0.1 * b, -0.02 - 0.05 * b], [0.1, -0.02], [0.01, -0.02]]
    np.testing.assert_allclose(got, expected, atol=1e-12)
    loop.drive = DigitalDrive(control_period=0.02, motor=motor, back_emf="measured")
    np.testing.assert_allclose(motor.wheel_torque(loop.plant_input(torque, measured, reference, 0.1), measured), torque)
    with pytest.raises(DdmrError, match="unknown back-EMF compensation 'tacho'; choose one of reference, measured"):
        DigitalDrive(motor=motor, back_emf="tacho")


def test_the_bounded_inner_law_keeps_within_the_motors_envelope_at_the_speed_and_the_reference():
    """With a DC motor's envelope (the limit to the corner, 0 at the no-load speed): below the corner
    the law as without; near the no-load speed no more than the motor gives there, at the measured
    speed or at the reference (up to the no-load speed), whichever gives less."""
    import ddmr_mj as dd
    from ddmr_mj.core.feasible import BoundedWheelSpeedGFTSMC, bounded_inner_torque

    params, limit, corner, no_load = dd.paper_table1(), 0.5, 8.0, 10.0
    plain = BoundedWheelSpeedGFTSMC(params, limit, 1e-3)
    motor = BoundedWheelSpeedGFTSMC(params, limit, 1e-3, envelope=(corner, no_load))
    speeds = np.array([[2.0, 2.0], [9.0, 2.0], [2.0, 9.5], [9.5, -9.5]])
    references = np.array([[4.0, 1.0], [12.0, 2.5], [9.0, 9.5], [12.0, -12.0]])
    zero = np.zeros((4, 2))
    free, bounded = (bounded_inner_torque([law], speeds, references, zero) for law in (plain, motor))
    np.testing.assert_allclose(bounded[0], free[0])  # below the corner: as without
    line = limit / (no_load - corner)  # the envelope's slope beyond the corner [N m s/rad]
    assert free[1, 0] == limit and bounded[1, 0] == 0.0  # heading beyond the no-load speed: 0 there
    assert bounded[2, 0] == pytest.approx(line * (no_load - 9.0))  # at its reference of 9 rad/s
    assert bounded[2, 1] == free[2, 1]  # braking at 9.5 rad/s: within the envelope
    np.testing.assert_array_equal(np.abs(bounded[3]), [0.0, 0.0])  # both ways, at 9.5 towards 12


def test_the_correction_about_the_governor_is_capped_at_what_the_wheels_give():
    """Its bounds V and W (the torque to spare over the tracking time) are at most the chassis speed
    and turn rate of the wheels at their top speed, and as they were for an ideal torque source."""
    import ddmr_mj as dd
    from ddmr_mj.core.feasible import FeasibleCascade, TractionLimits

    params = dd.paper_table1()
    ideal = TractionLimits.from_robot(params, 0.5, 1.0, 1.0)
    motor = TractionLimits.from_robot(params, 0.5, 1.0, 1.0, max_wheel_speed=2.0, no_load_wheel_speed=3.0)
    function = _turtlebot_governor_terms()[1]
    free = FeasibleCascade(params, ideal, function, 0.02).outer
    capped = FeasibleCascade(params, motor, function, 0.02).outer
    spare, t_track = 0.3 * 0.5, 400 * 0.02  # (1 - share) of the limit over 20 T_f, T_f = 20 periods
    expected = (0.5 * spare / ideal.torque_per_acceleration * t_track, 0.5 * spare / ideal.torque_per_yaw_acceleration * t_track)  # fmt: skip
    assert (free.speed_gain, free.turn_gain) == pytest.approx(expected)  # the ideal torque source's, as they were
    assert free.speed_gain > motor.max_speed and free.turn_gain > motor.max_turn_rate  # so the cap binds
    assert (capped.speed_gain, capped.turn_gain) == pytest.approx((motor.max_speed, motor.max_turn_rate))
    with pytest.raises(DdmrError, match="the no-load wheel speed 2 rad/s must be above the top speed 3 rad/s"):
        TractionLimits.from_robot(params, 0.5, 1.0, 1.0, max_wheel_speed=3.0, no_load_wheel_speed=2.0)


@pytest.mark.slow
def test_the_turtlebot_reaches_its_circle_from_the_papers_starts_and_not_with_the_measured_back_emf(monkeypatch):
    """From 2.2 m away the analytic TurtleBot (50 Hz, 20 ms late, EKF, DC motor, its cylinders) holds
    its reference within 20 s, its command within the motor's envelope at every step; with the
    back-EMF compensated at the 20 ms old measured speed the wheels lag their references (the
    motor's 0.23 N m s/rad damping acting on the measurement's error) and it does not."""
    bar, outside, _ = turtlebot_lab_run(monkeypatch, "analytic")
    assert np.all(bar < 19.0) and np.all(outside == 0), (bar, outside)
    bar, _, _ = turtlebot_lab_run(monkeypatch, "analytic", **{"realism.back_emf": "measured"})
    assert np.all(bar == math.inf)
