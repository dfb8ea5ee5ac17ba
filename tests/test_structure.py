"""MuJoCo's joint-space dynamics, projected onto the wheels, equal the derived Lagrange model."""

import numpy as np
import pytest

from ddmr_mj.core.analytic import coriolis_torque
from ddmr_mj.mj.analysis import rolling_jacobian, wheel_space_dynamics
from ddmr_mj.mj.plant import MujocoPlant


def test_projected_inertia_and_coriolis_equal_the_derived_model(robot):
    rng = np.random.default_rng(7)
    for _ in range(25):
        pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi])
        speeds = rng.uniform(-60, 60, 2)
        inertia, coriolis = wheel_space_dynamics(robot, pose, speeds)
        np.testing.assert_allclose(inertia, robot.params.wheel_space_inertia, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(coriolis, coriolis_torque(robot.params, speeds, "derived"), rtol=1e-9, atol=1e-12)


def test_printed_coriolis_terms_are_not_what_mujoco_does(robot):
    speeds = np.array([35.0, 12.0])
    _, coriolis = wheel_space_dynamics(robot, np.array([0.3, -0.2, 1.1]), speeds)
    for printed in ("eq10", "eq33"):
        assert np.linalg.norm(coriolis_torque(robot.params, speeds, printed) - coriolis) > 0.5 * np.linalg.norm(
            coriolis
        )


def test_rolling_jacobian_velocities_do_not_slip_in_mujoco(robot):
    """qvel = G @ wheel speeds leaves every tyre's contact point at rest, as MuJoCo measures it."""
    plant = MujocoPlant(robot)
    pose, speeds = np.array([1.0, 2.0, -0.4]), np.array([10.0, -3.0])
    jacobian, _ = rolling_jacobian(robot, pose, speeds)
    plant.reset(pose)
    plant.datas[0].qvel[:] = jacobian @ speeds
    assert plant.wheel_slip().max() < 1e-12
    plant.datas[0].qvel[robot.right.dof] += 1.0  # a wheel spun by 1 rad/s slips by R * 1 rad/s
    assert plant.wheel_slip()[0, 0] == pytest.approx(robot.params.wheel_radius, rel=1e-9)
