"""The analytic plant on MuJoCo's integration scheme (integrator="mujoco", ddmr_mj/core/matched.py):
it converges to the RK4 model at first order in the timestep, it follows MuJoCo where the base
body's origin is not P, and what is wrong with its options is one line."""

import tempfile

import numpy as np
import pytest
from robot_generator import DiffDriveDesign, write_robot

import ddmr_mj as dd
from ddmr_mj.core.metrics import position_gap
from ddmr_mj.core.open_loop import PROFILES, run_open_loop
from ddmr_mj.mj.analysis import origin_offset
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.studies.validation import MATCHED, validate


def _turning(params, timestep: float, **options):
    plant = dd.AnalyticPlant(params, timestep=timestep, **options)
    return run_open_loop(plant, [PROFILES[3]], duration=2.0, torque_scale=0.5)  # the turning profile


def test_the_matched_plant_converges_to_the_rk4_model_at_first_order():
    params = dd.paper_table1()
    errors = []
    for timestep in (1e-3, 2.5e-4):
        rk4, matched = _turning(params, timestep), _turning(params, timestep, integrator="mujoco")
        errors.append(float(np.max(position_gap(rk4.pose, matched.pose))))
    assert 3.5 < errors[0] / errors[1] < 4.5, errors  # a quarter of the step, a quarter of the error
    assert errors[0] < 1e-3  # [m] over a 2 s spiral


def test_with_the_base_origin_away_from_p_it_follows_mujoco_and_not_without_the_offset():
    """A robot file whose base body's origin is 0.3 m behind and 0.1 m beside P: MuJoCo moves that
    origin along its velocity, and the matched plant, told where it is, follows it."""
    design = DiffDriveDesign(axle_position=(0.3, 0.1, 0.0))
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot(write_robot(design, f"{folder}/robot.xml"), wheels=design.names.wheels)
    assert origin_offset(robot) == pytest.approx((0.3, 0.1), abs=1e-12)
    result = validate(robot, duration=2.0)
    told = [row["position_gap_fraction"] for row in result.rows[MATCHED]]
    plant = dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=len(PROFILES), integrator="mujoco")
    untold = run_open_loop(plant, list(PROFILES), duration=2.0, torque_scale=result.torque_scale)
    untold = np.max(position_gap(untold.pose, result.mujoco.pose), axis=0) / [
        r["path_length_m"] for r in result.rows[MATCHED]
    ]
    assert max(told) <= 1e-4 and max(untold) > 3 * max(told), (told, untold)


@pytest.mark.parametrize(
    "options, fragment",
    [
        (dict(integrator="euler"), "unknown integrator 'euler'"),
        (
            dict(integrator="mujoco", coriolis="eq33"),
            "integrates the mechanics, whose Coriolis term is the derived one",
        ),
        (dict(integrator="mujoco", origin_offset=(0.1, float("nan"))), "origin_offset is (forward, left) [m]"),
        (dict(integrator="mujoco", origin_offset=(0.1,)), "two finite numbers"),
        (dict(integrator="mujoco", rolling_radius=0.2), "rolling_radius must be in (0, R = 0.05] m, got 0.2"),
        (dict(rolling_radius=0.049), "rolling_radius is a term of the matched plant"),
        (dict(origin_offset=(0.1, 0.0)), "origin_offset is a term of the matched plant"),
        (dict(integrator="mujoco", origin_offset="ahead"), "origin_offset is (forward, left) [m]"),
    ],
    ids=[
        "unknown",
        "eq33",
        "NaN offset",
        "short offset",
        "radius above R",
        "radius on RK4",
        "offset on RK4",
        "text offset",
    ],
)
def test_a_wrong_option_is_one_line(options, fragment):
    with pytest.raises(dd.DdmrError) as error:
        dd.AnalyticPlant(dd.paper_table1(), timestep=1e-3, **options)
    assert fragment in str(error.value) and "\n" not in str(error.value)
