import numpy as np
import pytest

from ddmr_mj.core.analytic import AnalyticPlant, body_velocities, coriolis_torque
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import paper_table1

PARAMS = paper_table1()


def kinetic_energy(speeds):
    return 0.5 * np.einsum("...i,ij,...j->...", speeds, PARAMS.wheel_space_inertia, speeds)


def test_derived_coriolis_does_no_work_and_eq33_does():
    speeds = np.random.default_rng(1).uniform(-50, 50, (100, 2))
    assert np.max(np.abs(np.sum(speeds * coriolis_torque(PARAMS, speeds, "derived"), axis=-1))) < 1e-12
    assert np.max(np.abs(np.sum(speeds * coriolis_torque(PARAMS, speeds, "eq33"), axis=-1))) > 1.0


def test_torque_free_motion_conserves_energy():
    plant = AnalyticPlant(PARAMS, timestep=1e-3)
    plant.reset([0, 0, 0], [30.0, 10.0])
    start = kinetic_energy(plant.wheel_speeds)
    for _ in range(2000):
        plant.step([0.0, 0.0])
    assert kinetic_energy(plant.wheel_speeds) == pytest.approx(start, rel=1e-9)


def test_straight_line_acceleration_matches_newton():
    # (m + 2 I_w / R^2) dv/dt = (tau_r + tau_l) / R
    plant = AnalyticPlant(PARAMS, timestep=1e-3)
    plant.reset([0, 0, 0])
    for _ in range(1000):
        plant.step([0.5, 0.5])
    v, omega = body_velocities(PARAMS, plant.wheel_speeds[0])
    assert v == pytest.approx(1.0 / 0.05 / (7 + 2 * 0.01875 / 0.05**2), rel=1e-12)
    assert omega == pytest.approx(0.0, abs=1e-12)
    assert plant.pose[0, 0] == pytest.approx(0.5 * v * 1.0, rel=1e-9)


def test_rk4_converges_at_fourth_order():
    def final(h):
        plant = AnalyticPlant(PARAMS, timestep=h)
        plant.reset([0, 0, 0], [20.0, 5.0])
        for _ in range(int(round(1.0 / h))):
            plant.step([0.3, -0.1])
        return np.concatenate([plant.pose[0], plant.wheel_speeds[0]])

    exact = final(1e-4)
    ratio = np.linalg.norm(final(0.02) - exact) / np.linalg.norm(final(0.01) - exact)
    assert 12 < ratio < 20  # 2^4 = 16


def test_batch_equals_single_runs():
    torques = np.array([[0.3, 0.1], [-0.2, 0.4], [0.5, 0.5]])
    batch = AnalyticPlant(PARAMS, timestep=1e-3, batch_size=3)
    batch.reset([[0, 0, 0], [1, 1, 1], [2, 0, -1]])
    singles = [AnalyticPlant(PARAMS, timestep=1e-3) for _ in range(3)]
    for single, pose in zip(singles, [[0, 0, 0], [1, 1, 1], [2, 0, -1]]):
        single.reset(pose)
    for _ in range(200):
        batch.step(torques)
        for single, torque in zip(singles, torques):
            single.step(torque)
    for i, single in enumerate(singles):
        np.testing.assert_array_equal(batch.pose[i], single.pose[0])
        np.testing.assert_array_equal(batch.wheel_speeds[i], single.wheel_speeds[0])


def test_bad_plant_input():
    with pytest.raises(DdmrError, match="timestep must be a positive number of seconds, got 0"):
        AnalyticPlant(PARAMS, timestep=0)
    plant = AnalyticPlant(PARAMS, timestep=1e-3, batch_size=2)
    with pytest.raises(DdmrError, match=r"wheel_torque must have shape \(2, 2\) or \(2,\), got \(3,\)"):
        plant.step([1.0, 2.0, 3.0])
    with pytest.raises(DdmrError, match="unknown Coriolis model 'paper'"):
        AnalyticPlant(PARAMS, timestep=1e-3, coriolis="paper")


def test_a_run_that_blows_up_is_flagged_and_its_neighbours_go_on():
    plant = AnalyticPlant(PARAMS, timestep=1e-3, batch_size=2, coriolis="eq33")  # eq33 injects energy
    plant.reset([0, 0, 0], [[1e160, -1e160], [1.0, 2.0]])
    for _ in range(5):
        plant.step([[0.0, 0.0], [0.1, 0.1]])
    assert plant.diverged_at[0] == pytest.approx(1e-3) and np.isnan(plant.diverged_at[1])
    assert np.all(np.isnan(plant.pose[0])) and np.all(np.isfinite(plant.pose[1]))
