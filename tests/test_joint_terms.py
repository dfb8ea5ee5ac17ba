"""The extended analytic model: each joint-level term of a robot file, alone, against MuJoCo.

Every robot here is the paper's, edited through ``mujoco.MjSpec`` so that exactly one term is on.
The bar is the paper robot's: open-loop gap within 0.5 % of the path on every profile, while the
ideal model (the term ignored) misses it, so each test shows the term matters and is covered.
"""

import math

import numpy as np
import pytest

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.joint_terms import WheelJointTerms, friction_impulse
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.studies.validation import EXTENDED, validate

BAR = 0.005
WHEELS = ("right_wheel", "left_wheel")


def _joints(spec):
    return [spec.joint(name) for name in WHEELS]


def _damping(spec):
    for joint in _joints(spec):
        joint.damping = [0.5, 0.0, 0.0]


def _frictionloss(spec):
    for joint in _joints(spec):
        joint.frictionloss = 0.3


def _gear_and_ctrlrange(spec):
    for actuator in spec.actuators:
        actuator.gear = [10, 0, 0, 0, 0, 0]
        actuator.ctrlrange, actuator.ctrllimited = [-0.02, 0.02], 1


def _forcerange(spec):
    for actuator in spec.actuators:
        actuator.gear = [4, 0, 0, 0, 0, 0]
        actuator.ctrllimited = 0
        actuator.forcerange, actuator.forcelimited = [-0.04, 0.03], 1


def _actuatorfrcrange(spec):
    for joint in _joints(spec):
        joint.actfrcrange, joint.actfrclimited = [-0.1, 0.15], 1


def _everything(spec):
    """Damping, friction loss and a geared, limited motor at once, sized so that the robot moves."""
    _damping(spec)
    for joint in _joints(spec):
        joint.frictionloss = 0.1
    for actuator in spec.actuators:
        actuator.gear = [10, 0, 0, 0, 0, 0]
        actuator.ctrlrange, actuator.ctrllimited = [-0.05, 0.05], 1


CASES = {
    "damping": (_damping, {"damping": (0.5, 0.5)}),
    "frictionloss": (_frictionloss, {"frictionloss": (0.3, 0.3)}),
    "gear and ctrlrange": (_gear_and_ctrlrange, {"torque_range": ((-0.2, 0.2), (-0.2, 0.2))}),
    "forcerange": (_forcerange, {"torque_range": ((-0.16, 0.12), (-0.16, 0.12))}),
    "actuatorfrcrange": (_actuatorfrcrange, {"torque_range": ((-0.1, 0.15), (-0.1, 0.15))}),
}


@pytest.mark.parametrize("case", CASES, ids=str)
def test_each_term_is_read_off_the_compiled_model(edited_scene, case):
    edit, expected = CASES[case]
    terms = load_robot(edited_scene(edit)).joint_terms
    for name, value in expected.items():
        np.testing.assert_allclose(np.array(getattr(terms, name), dtype=float), np.array(value), rtol=1e-12)


@pytest.mark.parametrize("case", [*CASES, "everything"], ids=str)
def test_extended_model_meets_the_bar_where_the_ideal_one_does_not(edited_scene, case):
    edit = _everything if case == "everything" else CASES[case][0]
    result = validate(load_robot(edited_scene(edit)), duration=3.0)
    assert result.headline == EXTENDED
    extended = [row["position_gap_fraction"] for row in result.rows[EXTENDED]]
    ideal = [row["position_gap_fraction"] for row in result.rows["derived"]]
    assert max(extended) <= BAR, (case, extended)
    assert max(ideal) > 10 * BAR, (case, ideal)


def test_a_wheel_whose_joint_axis_is_reversed_gets_its_range_mirrored(edited_scene):
    def edit(spec):
        _forcerange(spec)
        spec.joint("left_wheel").axis = [0.0, -1.0, 0.0]

    robot = load_robot(edited_scene(edit))
    assert robot.left.sign == -robot.right.sign
    (right_low, right_high), (left_low, left_high) = robot.joint_terms.torque_range
    assert (left_low, left_high) == pytest.approx((-right_high, -right_low))


def test_what_the_extended_model_cannot_represent_is_reported(edited_scene):
    def edit(spec):
        spec.joint("right_wheel").stiffness = [2.0, 0.0, 0.0]

    robot = load_robot(edited_scene(edit))
    assert any("stiffness 2 N m/rad (neither model covers it)" in a for a in robot.assumptions)
    covered = load_robot(edited_scene(_damping))
    assert any("damping 0.5 N m s/rad" in a and "the extended model covers it" in a for a in covered.assumptions)


def test_friction_impulse_obeys_coulombs_law():
    """Hard friction: a stuck wheel ends at rest with |p| <= h f; a sliding one takes p = h f sign(w+)."""
    rng = np.random.default_rng(3)
    raw = rng.normal(size=(2, 2))
    inverse_inertia = np.linalg.inv(raw @ raw.T + 0.3 * np.eye(2))
    limit = np.array([0.4, 0.7])
    velocity = rng.normal(scale=2.0, size=(500, 2))
    impulse = friction_impulse(np.zeros_like(velocity), velocity, inverse_inertia, limit)
    after = velocity - impulse @ inverse_inertia.T
    stuck = np.abs(impulse) < limit * (1 - 1e-9)
    assert np.all(np.abs(impulse) <= limit * (1 + 1e-9))
    assert np.all(np.abs(after[stuck]) < 1e-9)
    sliding = ~stuck
    assert np.all(impulse[sliding] * np.sign(after[sliding]) >= -1e-12)
    assert 0 < stuck.sum() < stuck.size  # both regimes were exercised


def test_joint_terms_refuse_bad_numbers():
    with pytest.raises(DdmrError, match="joint damping takes two finite non-negative numbers"):
        WheelJointTerms(damping=(-1.0, 0.0))
    with pytest.raises(DdmrError, match="torque_range takes two"):
        WheelJointTerms(torque_range=((1.0, 2.0), (-math.inf, math.inf)))
    with pytest.raises(DdmrError, match="unknown joint term 'gears'"):
        WheelJointTerms().only(["gears"])
