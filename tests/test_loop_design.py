"""The feasible cascade made for the loop it runs in: its gains at a slow loop, its scrub
compensation, and its approach where the wheels have a top speed."""

import dataclasses
import math

import numpy as np
import pytest
from lab_robots import TURTLEBOT_LAB

import ddmr_mj as dd
from ddmr_mj.core.config import ExperimentConfig
from ddmr_mj.core.digital import DigitalDrive
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import (
    BoundedLawSettings,
    BoundedWheelSpeedGFTSMC,
    FeasibleCascade,
    GovernorSettings,
    ReferenceFunction,
    TractionLimits,
    bounded_inner_torque,
    governor_gains,
)
from ddmr_mj.core.metrics import convergence_time
from ddmr_mj.core.references import REFERENCES, ReferenceConfig
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.core.scrub import TyreScrub
from ddmr_mj.studies.circle import run_circle
from ddmr_mj.studies.feasible import bounded_for_loop, compensated_scrub

PARAMS = dd.paper_table1()


def _limits(max_wheel_speed=math.inf):
    return TractionLimits.from_robot(PARAMS, 0.5, 1.0, 1.0, max_wheel_speed=max_wheel_speed)


def _reference(speed=2.0):
    """The paper's circle at ``speed`` [m/s] (2 rad/s), as the governor takes it."""
    paper = ReferenceConfig(speed=speed)
    return ReferenceFunction(
        dd.sample_reference, "circle", speed=paper.speed, turn_rate=paper.turn_rate, start=paper.start,
        period=REFERENCES["circle"].period, row=REFERENCES["circle"].row,
    )  # fmt: skip


def test_a_loop_at_the_physics_step_on_time_keeps_the_default_gains():
    """for_loop(timestep, timestep, 0) is the cascade the ideal loop runs, constant for constant."""
    limits, reference, step = _limits(), _reference(), 1e-3
    default = FeasibleCascade(PARAMS, limits, reference, step)
    at_step = FeasibleCascade(PARAMS, limits, reference, step, bounded=BoundedLawSettings().for_loop(step, step, 0.0))
    np.testing.assert_array_equal(default.constants, at_step.constants)
    assert default.inner_laws[0].gains == at_step.inner_laws[0].gains


def test_a_slow_late_loop_keeps_the_plants_time_scales_and_what_is_set():
    """At 50 Hz, 20 ms late, on a 1 ms plant: T_f = max(20 ms, 2 periods), tracking 20 T_f, and the
    inner alpha 1/(2 (period + delay)) instead of the 2.5/s that 1/(20 period) would give."""
    loop = BoundedLawSettings().for_loop(1e-3, 0.02, 0.02)
    assert (loop.filter_time, loop.tracking_time, loop.inner_alpha) == pytest.approx((0.04, 0.8, 12.5))
    fast = BoundedLawSettings().for_loop(1e-3, 2e-3, 0.0)  # the physics step's 20 ms filter holds
    assert (fast.filter_time, fast.inner_alpha) == pytest.approx((0.02, 50.0))
    chosen = BoundedLawSettings(filter_time=0.3, inner_alpha=4.0).for_loop(1e-3, 0.02, 0.02)
    assert (chosen.filter_time, chosen.tracking_time, chosen.inner_alpha) == pytest.approx((0.3, 6.0, 4.0))
    cascade = FeasibleCascade(PARAMS, _limits(), _reference(), 0.02, bounded=loop)
    assert cascade.filter_time == pytest.approx(0.04) and cascade.inner_laws[0].alpha == pytest.approx(12.5)


def test_the_scrub_compensation_is_the_tyres_couple_in_the_sense_of_the_turn():
    """+-M_s R/(2L) on the right and left wheel, signed by the reference's turn, ramped over
    SCRUB_YAW_RATE of it: nothing on a straight reference; the torques stay within the limit."""
    from ddmr_mj.core.feasible.laws import SCRUB_YAW_RATE

    R, L, moment = PARAMS.wheel_radius, PARAMS.half_track, 0.3
    plain = BoundedWheelSpeedGFTSMC(PARAMS, 5.0, 1e-3)
    scrubbed = BoundedWheelSpeedGFTSMC(PARAMS, 5.0, 1e-3, scrub_moment=moment)
    turn = 2 * L / R  # wheel-speed difference of a yaw rate of 1 rad/s
    references = np.array([[10.0, 10.0], [10.0 + turn, 10.0 - turn], [10.0 - turn, 10.0 + turn], [3.0, 3.0]])
    references[3] += np.array([0.5, -0.5]) * turn * SCRUB_YAW_RATE / 2  # half the ramp
    speeds = references.copy()  # on their references: no feedback, the feed-forward alone
    zero = np.zeros((4, 2))
    extra = bounded_inner_torque([scrubbed], speeds, references, zero) - bounded_inner_torque([plain], speeds, references, zero)  # fmt: skip
    each = moment * R / (2 * L)
    np.testing.assert_allclose(extra, [[0, 0], [each, -each], [-each, each], [each / 2, -each / 2]], atol=1e-12)
    for bad in (-1.0, math.nan, None):
        with pytest.raises(DdmrError, match="scrub moment must be a finite number of N m >= 0"):
            BoundedWheelSpeedGFTSMC(PARAMS, 5.0, 1e-3, scrub_moment=bad)


def test_a_loop_as_built_compensates_the_friction_there_is_and_the_ideal_loop_none():
    """M_s of the tyres; on a pyramidal cone its smallest, 1/sqrt 2 of it; 0 without a drive (the
    ideal loop runs the cascade as it was) and for point-contact tyres."""
    elliptic = TyreScrub(friction=1.0, tyre_widths=(0.018, 0.018), wheel_loads=(4.67, 4.67))
    pyramid = dataclasses.replace(elliptic, pyramid_axis=0.3)
    drive = DigitalDrive(control_period=0.02, delay=0.02)
    assert compensated_scrub(elliptic, drive) == pytest.approx(0.5 * 1.0 * 0.018 * 4.67 * 2)
    assert compensated_scrub(pyramid, drive) == pytest.approx(elliptic.moment / math.sqrt(2))
    assert compensated_scrub(elliptic, None) == 0.0 and compensated_scrub(None, drive) == 0.0


def test_the_loop_gains_refuse_a_loop_that_is_not_one():
    for args, fragment in (
        ((0.0, 0.02, 0.0), "physics step must be a positive number of seconds"),
        ((1e-3, -0.02, 0.0), "control period must be a positive number of seconds"),
        ((1e-3, 5e-4, 0.0), "the control period 0.0005 s is shorter than the physics step 0.001 s"),
        ((1e-3, 0.02, math.nan), "delay must be a finite number of seconds >= 0"),
    ):
        with pytest.raises(DdmrError, match=fragment):
            BoundedLawSettings().for_loop(*args)
    settings = BoundedLawSettings()
    assert bounded_for_loop(settings, None, 1e-3) is settings  # the ideal loop: the defaults themselves
    loop = bounded_for_loop(settings, DigitalDrive(control_period=0.02, delay=0.02), 1e-3)
    assert loop == settings.for_loop(1e-3, 0.02, 0.02)


def test_the_approach_may_use_the_motors_top_speed_and_only_where_there_is_one():
    """V = min(a_g T/2, cap): the cap is v_n for an ideal torque source (the design as it was), and
    for wheels with a top speed the share of it left after s_min v_n, never below v_n."""
    slow, settings = _reference(speed=0.1), GovernorSettings()
    ideal = governor_gains(_limits(), slow, settings)
    assert ideal.law.speed_gain == pytest.approx(slow.max_speed)  # a_g T/2 is far above 0.1 m/s here
    top = 4.0  # [rad/s] at the wheels: 0.4 m/s
    motor = governor_gains(_limits(top), slow, settings)
    v_top, v_n = PARAMS.wheel_radius * top, slow.max_speed
    expected = settings.catch_up_share * v_top - settings.min_speed_factor * v_n
    assert motor.law.speed_gain == pytest.approx(expected) and expected > v_n
    crawling = governor_gains(_limits(0.5), slow, settings)  # a top speed below the reference's: v_n
    assert crawling.law.speed_gain == pytest.approx(v_n)
    fast = governor_gains(_limits(), _reference(), settings)  # a_g T/2 binds: the cap changes nothing
    assert fast.law.speed_gain == pytest.approx(governor_gains(_limits(1e3), _reference(), settings).law.speed_gain)


# 3 s of its start on the reference alone (and a start the paper's short runs need)
TURTLEBOT_ON_REFERENCE = TURTLEBOT_LAB | {
    "duration": "0.2",
    "feasible.duration": "3",
    "starts": "2,1,0.5236",
    "start_on_reference": "true",
}


def _on_reference_bar(overrides):
    """The analytic plant's first time after which the on-reference start stays within 2 cm and
    0.02 rad of the reference (inf: not by the end), for the TurtleBot's lab loop."""
    result = run_circle(with_overrides(ExperimentConfig(), TURTLEBOT_ON_REFERENCE | overrides))
    traces = result.feasible.run(plant="analytic", law="gftsmc").traces
    return convergence_time(traces.time, traces.error, position_tolerance=0.02, heading_tolerance=0.02)[-1]


@pytest.mark.slow
def test_the_turtlebots_lab_loop_holds_the_reference_under_either_back_emf_compensation():
    """50 Hz, 20 ms late, EKF and DC motor, point-contact tyres: with the loop's gains the feasible
    GFTSMC started on its reference stays within 2 cm and 0.02 rad, its motor's back-EMF
    compensated at the wheel-speed reference or at the measured speed. (Before the correction was
    capped at the wheels' top speed, the gains of a loop at the physics step scaled to 20 ms, T_f
    0.4 s, tracking 8 s, alpha 2.5/s, set its heading oscillating at about 2 Hz: docs/as-built.md.)"""
    sphere = {"robot.wheel_shape": "sphere"}
    assert _on_reference_bar(sphere) == 0.0
    assert _on_reference_bar(sphere | {"realism.back_emf": "measured"}) == 0.0


@pytest.mark.slow
def test_the_turtlebots_cylinder_tyres_turn_with_their_scrub_compensated(monkeypatch):
    """On its published 18 mm cylinders (a dry yaw friction of 0.084 N m) the analytic TurtleBot in
    its lab loop holds the reference with the scrub compensated. Without, and with the back-EMF
    compensated at the measured speed, its feedback cannot hold the scrub and it leaves the bar;
    compensated at the wheel-speed reference, the motor's damping b_m (0.23 N m s/rad) holds the
    scrub's 0.017 N m a wheel at a wheel-speed error of 0.08 rad/s, and it holds the bar."""
    from ddmr_mj.studies import feasible

    assert _on_reference_bar({}) == 0.0  # the MJCF's tyres
    monkeypatch.setattr(feasible, "compensated_scrub", lambda scrub, drive: 0.0)
    assert _on_reference_bar({"realism.back_emf": "measured"}) == math.inf
    assert _on_reference_bar({}) == 0.0
