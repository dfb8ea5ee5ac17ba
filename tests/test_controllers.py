import numpy as np
import pytest

from ddmr_mj.core.analytic import AnalyticPlant, coriolis_torque
from ddmr_mj.core.contract import Observation
from ddmr_mj.core.controllers import (
    INNER_LAWS,
    OUTER_LAWS,
    Cascade,
    CorrectedKinematicGFTSMC,
    InnerLawConfig,
    OuterLawConfig,
    PaperKinematicGFTSMC,
    WheelSpeedGFTSMC,
    WheelSpeedSMC,
    finite_reaching_time,
    posture_error,
    sig,
)
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import paper_table1
from ddmr_mj.core.references import sample_reference

PARAMS = paper_table1()


def _gains(config) -> dict:
    return dict(alpha=config.alpha, beta=config.beta, p=config.p, q=config.q)


def test_sig_is_the_signed_real_power():
    np.testing.assert_allclose(sig(np.array([-8.0, 0.0, 8.0]), 1 / 3), [-2.0, 0.0, 2.0])


@pytest.mark.parametrize(
    "make, message",
    [
        (
            lambda: OuterLawConfig(p=3, q=5),
            "outer p must exceed outer q for finite-time convergence, got p=3, q=5",
        ),
        (lambda: OuterLawConfig(p=4, q=3), "outer p must be a positive odd integer, got 4"),
        (lambda: OuterLawConfig(alpha=0.0), "outer alpha must be a positive number, got 0.0"),
        (lambda: OuterLawConfig(beta=-1.0), "outer beta must be a positive number, got -1.0"),
        (lambda: InnerLawConfig(q=2), "inner q must be a positive odd integer, got 2"),
        (lambda: InnerLawConfig(p=3, q=3), "inner p must exceed inner q"),
        (lambda: InnerLawConfig(eta=0.0), "smc eta must be a positive number, got 0.0"),
        (lambda: InnerLawConfig(coriolis="eq11"), "unknown Coriolis model 'eq11'; choose one of derived, eq10, eq33"),
        (lambda: OUTER_LAWS["gftsmc"], "unknown outer law 'gftsmc'; choose one of paper, corrected"),
        (lambda: INNER_LAWS["pid"], "unknown inner law 'pid'; choose one of gftsmc, smc"),
    ],
)
def test_gains_that_break_the_method_are_refused(make, message):
    with pytest.raises(DdmrError, match=message):
        make()


def test_posture_error_is_eq12():
    error = posture_error(np.array([[1.0, -1.0, 0.0]]), np.array([[2.0, 1.0, np.pi / 6]]))
    np.testing.assert_allclose(error, [[1.0, 2.0, np.pi / 6]])
    rotated = posture_error(np.array([[0.0, 0.0, np.pi / 2]]), np.array([[0.0, 1.0, np.pi / 2]]))
    np.testing.assert_allclose(rotated, [[1.0, 0.0, 0.0]], atol=1e-15)


def test_inner_gftsmc_is_eq34_solved_for_the_torques():
    """(34) with u1 = m1 tau_r - m2 tau_l, u2 = m2 tau_r - m1 tau_l and the derived Coriolis term."""
    rng = np.random.default_rng(3)
    controller = WheelSpeedGFTSMC(PARAMS)
    (m1, m2), _ = PARAMS.wheel_space_inertia
    for _ in range(20):
        speeds, reference, acceleration = rng.uniform(-40, 40, 2), rng.uniform(-40, 40, 2), rng.uniform(-100, 100, 2)
        error = reference - speeds
        commanded = acceleration + controller.alpha * error + controller.beta * sig(error, 3 / 5)
        c_r, c_l = coriolis_torque(PARAMS, speeds)
        u1 = (m1**2 - m2**2) * commanded[0] + m1 * c_r - m2 * c_l
        u2 = (m2**2 - m1**2) * commanded[1] + m2 * c_r - m1 * c_l
        expected = np.linalg.solve([[m1, -m2], [m2, -m1]], [u1, u2])
        np.testing.assert_allclose(
            controller(speeds[None], reference[None], acceleration[None])[0], expected, rtol=1e-12
        )


def test_inner_gftsmc_reaches_zero_in_the_time_of_eq35():
    controller = WheelSpeedGFTSMC(PARAMS)
    plant = AnalyticPlant(PARAMS, timestep=1e-5)
    plant.reset([0, 0, 0])
    reference = np.array([[30.0, 12.0]])
    gains = _gains(InnerLawConfig())
    predicted = finite_reaching_time(30.0, **gains)
    tolerance = 1e-6  # Eq. (35) from the tolerance to zero is subtracted: that is what is measured
    predicted_to_tolerance = predicted - finite_reaching_time(tolerance, **gains)
    steps = int(1.2 * predicted / plant.timestep)
    errors = []
    for _ in range(steps):
        plant.step(controller(plant.wheel_speeds, reference, np.zeros((1, 2))))
        errors.append(reference[0, 0] - plant.wheel_speeds[0, 0])
    reached = plant.timestep * (np.argmax(np.abs(errors) < tolerance) + 1)
    assert reached == pytest.approx(predicted_to_tolerance, rel=2e-3)


def _unicycle(outer, reference, pose):
    """Ideal inner loop: the commanded (v, omega) is the robot's."""
    dt = reference.time[1] - reference.time[0]
    poses, errors = [], []
    pose = np.array([pose], dtype=float)
    for k in range(len(reference.time)):
        command = outer(pose, reference.pose[k][None], reference.velocity[k][None])
        errors.append(command.error[0])
        v, omega = command.velocity[0]
        pose = pose + dt * np.array([[v * np.cos(pose[0, 2]), v * np.sin(pose[0, 2]), omega]])
        poses.append(pose[0])
    return np.array(errors)


@pytest.mark.slow
def test_paper_outer_law_reaches_theta_error_zero_in_the_time_of_eq35():
    reference = sample_reference("circle", np.arange(0, 1.0, 1e-5))
    errors = _unicycle(PaperKinematicGFTSMC(), reference, (1.0, -1.0, 0.0))
    gains = _gains(OuterLawConfig())
    reached = 1e-5 * np.argmax(np.abs(errors[:, 2]) < 1e-7)
    assert reached == pytest.approx(
        finite_reaching_time(np.pi / 6, **gains) - finite_reaching_time(1e-7, **gains), rel=2e-3
    )


def test_paper_outer_law_tracks_the_ccw_circle_but_not_the_cw_one():
    time = np.arange(0, 6.0, 1e-3)
    ccw = _unicycle(PaperKinematicGFTSMC(), sample_reference("circle", time), (1.0, -1.0, 0.0))
    cw = _unicycle(PaperKinematicGFTSMC(), sample_reference("circle-cw", time), (1.0, -1.0, 0.0))
    assert np.abs(ccw[-1]).max() < 1e-2
    assert np.abs(cw[-1, :2]).max() > 100 * np.abs(cw[0, :2]).max()


@pytest.mark.parametrize("name", ["circle", "circle-cw", "line", "figure8"])
def test_corrected_outer_law_lyapunov_function_never_grows(name):
    outer = CorrectedKinematicGFTSMC()
    time = np.arange(0, 8.0, 1e-3)
    errors = _unicycle(outer, sample_reference(name, time), (1.0, -1.0, 0.0))
    lyapunov = 0.5 * (errors[:, 0] ** 2 + errors[:, 1] ** 2) + (1 - np.cos(errors[:, 2])) / outer.lateral_gain
    assert np.max(np.diff(lyapunov)) < 1e-6  # Euler step error only
    assert np.abs(errors[-1]).max() < 1e-2


def _observation(pose, speeds, reference_pose, reference_velocity) -> Observation:
    return Observation(0.0, pose, speeds, reference_pose, reference_velocity, np.zeros_like(reference_velocity), 1e-3)


def test_cascade_on_a_batch_equals_single_runs():
    rng = np.random.default_rng(5)
    poses, speeds = rng.uniform(-1, 1, (4, 3)), rng.uniform(-20, 20, (4, 2))
    reference_pose, reference_velocity = rng.uniform(-1, 1, (4, 3)), rng.uniform(0, 2, (4, 2))
    for inner in (WheelSpeedGFTSMC(PARAMS), WheelSpeedSMC(PARAMS)):
        batch = Cascade(PARAMS, PaperKinematicGFTSMC(), inner, period=1e-3)
        first = batch(_observation(poses, speeds, reference_pose, reference_velocity)).torque
        second = batch(_observation(poses + 0.01, speeds, reference_pose, reference_velocity)).torque
        for i in range(4):
            single = Cascade(PARAMS, PaperKinematicGFTSMC(), inner, period=1e-3)
            row = slice(i, i + 1)
            observed = _observation(poses[row], speeds[row], reference_pose[row], reference_velocity[row])
            np.testing.assert_array_equal(single(observed).torque[0], first[i])
            moved = _observation(poses[row] + 0.01, speeds[row], reference_pose[row], reference_velocity[row])
            np.testing.assert_array_equal(single(moved).torque[0], second[i])


@pytest.mark.parametrize("name", ["circle", "circle-cw", "line", "figure8"])
def test_references_at_arbitrary_times_equal_a_grid_from_zero(name):
    grid = sample_reference(name, duration=30.0, timestep=1e-3)
    times = np.array([17.321, 3.0, 0.0, 29.5])
    some = sample_reference(name, times)
    rows = np.round(times / 1e-3).astype(int)
    np.testing.assert_allclose(some.pose, grid.pose[rows], atol=1e-9)
    np.testing.assert_allclose(some.velocity, grid.velocity[rows], atol=1e-9)


def test_a_built_in_law_is_named_in_one_place_and_reaches_the_command_line(monkeypatch):
    """The registries are the tuples at the end of core/inner.py and core/outer.py: a law class added
    there (its own module, nothing else) is a law by name, runs in the paper cascade and is checked
    by the configuration; --inner's and --outer's help list the tuples' names."""
    import dataclasses

    from ddmr_mj.core import config, controllers, inner, outer
    from ddmr_mj.core.registry import Registry

    assert list(INNER_LAWS) == [law.name for law in inner.BUILT_IN_INNER_LAWS]
    assert list(OUTER_LAWS) == [law.name for law in outer.BUILT_IN_OUTER_LAWS]
    helps = {field.name: field.metadata.get("help", "") for field in dataclasses.fields(config.ExperimentConfig)}
    assert all(law.name in helps["inner_laws"] for law in inner.BUILT_IN_INNER_LAWS)
    assert all(law.name in helps["outer_laws"] for law in outer.BUILT_IN_OUTER_LAWS)

    class HalfSMC(WheelSpeedSMC):  # stands for a law added to core/inner.py's tuple
        name = "half-smc"

    laws = Registry("inner law", {law.name: law for law in (*inner.BUILT_IN_INNER_LAWS, HalfSMC)}, open_to="CLASS")
    monkeypatch.setattr(controllers, "INNER_LAWS", laws)
    monkeypatch.setattr(config, "INNER_LAWS", laws)
    assert isinstance(Cascade.from_names(PARAMS, inner="half-smc", period=1e-3).inner, HalfSMC)
    assert dataclasses.replace(config.ExperimentConfig(), inner_laws=("half-smc",)).inner_laws == ("half-smc",)
    with pytest.raises(DdmrError, match="unknown inner law 'quarter-smc'; choose one of gftsmc, smc, half-smc"):
        dataclasses.replace(config.ExperimentConfig(), inner_laws=("quarter-smc",))
