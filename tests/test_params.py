import dataclasses

import numpy as np
import pytest

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import RobotParams, paper_table1


def test_table1_derived_quantities_by_hand():
    params = paper_table1()
    # m = 6 + 2 * 0.5; I = 3 + 6 * 0.1^2 + 2 * 0.5 * 0.5^2 + 2 * 0.5
    assert params.total_mass == pytest.approx(7.0)
    assert params.yaw_inertia == pytest.approx(4.31)
    # R^2 / (4 L^2) = 0.0025; m L^2 = 1.75
    np.testing.assert_allclose(
        params.wheel_space_inertia,
        [[0.01875 + 0.0025 * 6.06, 0.0025 * -2.56], [0.0025 * -2.56, 0.01875 + 0.0025 * 6.06]],
    )
    assert params.coriolis_coefficient == pytest.approx(0.05**3 * 6 * 0.1 / 1.0)
    assert params.paper_coriolis_coefficient == pytest.approx(2 * params.coriolis_coefficient)


def test_kinematics_matrices_are_inverse():
    params = paper_table1()
    np.testing.assert_allclose(params.forward_kinematics @ params.inverse_kinematics, np.eye(2), atol=1e-15)
    v, omega = params.forward_kinematics @ [40.0, 20.0]
    assert v == pytest.approx(0.05 * 30)  # R (w_r + w_l) / 2
    assert omega == pytest.approx(0.05 * 20 / 1.0)  # R (w_r - w_l) / (2 L)


def test_derived_matrices_are_read_only():
    with pytest.raises(ValueError):
        paper_table1().wheel_space_inertia[0, 0] = 1.0


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(chassis_mass=0.0), "chassis_mass must be positive, got 0.0 kg"),
        (dict(wheel_mass=-1.0), "wheel_mass must be positive, got -1.0 kg"),
        (dict(chassis_yaw_inertia=0.0), "chassis_yaw_inertia must be positive"),
        (dict(wheel_axle_inertia=1.2), "wheel inertia breaks the triangle inequality"),
        (dict(wheel_diameter_inertia=-0.1), "wheel_diameter_inertia must be non-negative"),
        (dict(wheel_radius=0.0), "wheel_radius must be positive, got 0.0 m"),
        (dict(half_track=-0.5), "half_track must be positive"),
        (dict(com_offset=float("nan")), "com_offset must be a finite number"),
    ],
)
def test_non_physical_parameters_are_refused(change, message):
    with pytest.raises(DdmrError, match=message.replace("(", r"\(").replace(")", r"\)")):
        dataclasses.replace(paper_table1(), **change)


def test_negative_com_offset_is_allowed():
    assert RobotParams(**{**dataclasses.asdict(paper_table1()), "com_offset": -0.2}).com_offset == -0.2
