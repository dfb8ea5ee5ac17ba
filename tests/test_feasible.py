"""The feasible cascades: limits that follow from Newton, bounds that hold, and the paper's starts as physics."""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.config import ExperimentConfig, FeasibleConfig
from ddmr_mj.core.feasible import BoundedWheelSpeedGFTSMC, BoundedWheelSpeedSMC, TractionLimits
from ddmr_mj.core.metrics import convergence_time
from ddmr_mj.mj.analysis import grip_torque, tyre_friction
from ddmr_mj.mj.settings import ModelSettings
from ddmr_mj.studies.circle import experiment_starts
from ddmr_mj.studies.feasible import SLIP_GRACE, run_feasible, traction_limits
from ddmr_mj.studies.robots import torque_limits

PARAMS = dd.paper_table1()


def test_limits_are_newtons_for_table1():
    """Equal torques tau on both wheels: 2 tau / R = (m + 2 I_w / R^2) a; opposite: 2 tau L / R = (I + 2 I_w L^2 / R^2) alpha."""
    limits = TractionLimits.from_robot(PARAMS, 1.0, [1.35, 1.35], 1.0, 9.81)
    m, inertia, wheel, radius, half_track = 7.0, 4.31, 0.01875, 0.05, 0.5  # Table 1: m_c + 2 m_w; I of Eq. (9)
    assert limits.max_acceleration == pytest.approx(2 * 1.0 / radius / (m + 2 * wheel / radius**2), rel=1e-12)
    assert limits.max_yaw_acceleration == pytest.approx(
        2 * 1.0 * half_track / radius / (inertia + 2 * wheel * half_track**2 / radius**2), rel=1e-12
    )
    # the driven wheels carry the lateral force: sum mu N / m, with N = grip / (mu R)
    assert limits.lateral_grip_acceleration == pytest.approx(2 * 1.35 / radius / m, rel=1e-12)


@pytest.mark.parametrize("law", [BoundedWheelSpeedGFTSMC, BoundedWheelSpeedSMC])
def test_bounded_inner_laws_never_exceed_the_limit(law):
    rng = np.random.default_rng(4)
    controller = law(PARAMS, 1.0, 1e-3)
    speeds, reference = rng.uniform(-80, 80, (500, 2)), rng.uniform(-80, 80, (500, 2))
    torque = controller(speeds, reference, rng.uniform(-200, 200, (500, 2)))
    assert np.max(np.abs(torque)) <= 1.0 + 1e-12
    small = controller(speeds[:5], speeds[:5] + 1e-3, np.zeros((5, 2)))  # near the reference: not saturated
    assert np.max(np.abs(small)) < 1.0


@pytest.fixture(scope="module")
def paper_starts_on_both_plants():
    config = ExperimentConfig(feasible=FeasibleConfig(laws=("gftsmc",)), start_on_reference=False)
    robot = dd.load_robot()
    motor = torque_limits(config, robot)["motor"]
    limited = dd.load_robot(settings=ModelSettings(torque_limit=motor))
    limits = traction_limits(robot, motor, grip_torque(robot), tyre_friction(robot))
    return config, limits, run_feasible(config, limited, limits, lambda reference: experiment_starts(config, reference))


@pytest.mark.slow
def test_feasible_gftsmc_reaches_the_circle_from_the_paper_starts_on_mujoco(paper_starts_on_both_plants):
    config, limits, result = paper_starts_on_both_plants
    mujoco = result.run(plant="mujoco", law="gftsmc").traces
    converged = convergence_time(mujoco.time, mujoco.error, position_tolerance=0.01, heading_tolerance=0.01)
    assert np.all(converged < config.feasible.duration), converged  # within 20 s, and stays to the end
    assert np.max(np.abs(mujoco.torque)) <= limits.motor_torque + 1e-12
    assert np.max(mujoco.slip[mujoco.time >= SLIP_GRACE]) < 0.05


def test_mujoco_and_analytic_paths_of_the_feasible_cascade_stay_within_a_centimetre(paper_starts_on_both_plants):
    _, _, result = paper_starts_on_both_plants
    mujoco, analytic = (result.run(plant=p, law="gftsmc").traces for p in ("mujoco", "analytic"))
    assert np.max(np.linalg.norm(mujoco.pose[:, :, :2] - analytic.pose[:, :, :2], axis=-1)) < 0.01


def test_grid_experiment_writes_its_picture_and_table(tmp_path):
    import json

    from experiments.grid import main

    flags = [
        "--distances",
        "1",
        "--bearings",
        "1",
        "--heading-errors",
        "0",
        "--feasible.duration",
        "0.5",
        "--converge-by",
        "0.5",
        "--references",
        "circle",
    ]
    main(["--out", str(tmp_path), "--no-progress", *flags])
    (run,) = tmp_path.iterdir()
    assert {"config.json", "grid.md", "grid.json", "grid_mujoco.png", "grid_analytic.png"} <= {
        p.name for p in run.iterdir()
    }
    rows = json.loads((run / "grid.json").read_text())["rows"]
    assert {(r["reference"], r["plant"]) for r in rows} == {("circle", "mujoco"), ("circle", "analytic")}
    assert all(r["max_abs_torque_Nm"] <= r["motor_limit_Nm"] + 1e-12 for r in rows)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-cw", "line", "figure8"])
def test_feasible_gftsmc_converges_on_the_other_references_from_far_and_reversed(name):
    """A start 3 m away facing nearly backwards (theta_e = pi - 0.01), on MuJoCo, within 20 s."""
    from ddmr_mj.core.config import GridConfig
    from ddmr_mj.core.schema import with_overrides
    from ddmr_mj.studies.grid import grid_starts

    overrides = {"reference.name": name, "distances": "3", "bearings": "1", "heading_errors": "3.13"}
    config = with_overrides(GridConfig(), {**overrides, "feasible.duration": "20"})
    starts, _, _ = grid_starts(config)
    robot = dd.load_robot()
    motor = torque_limits(config, robot)["motor"]
    limited = dd.load_robot(settings=ModelSettings(torque_limit=motor))
    limits = traction_limits(robot, motor, grip_torque(robot), tyre_friction(robot))
    result = run_feasible(config, limited, limits, lambda reference: starts, plants=("mujoco",))
    mujoco = result.run(plant="mujoco", law="gftsmc").traces
    converged = convergence_time(mujoco.time, mujoco.error, position_tolerance=0.01, heading_tolerance=0.01)
    assert np.all(converged < config.feasible.duration), converged  # and stays to the end of the 20 s
    assert np.max(np.abs(mujoco.torque)) <= limits.motor_torque + 1e-12
    assert np.max(mujoco.slip[mujoco.time >= SLIP_GRACE]) < 0.05
    if name == "figure8":  # at 2 m/s its turn-rate changes need more yaw acceleration than the tyres give
        assert result.speed_factor < 1 and result.demand["peak_torque_Nm"] > result.demand["torque_budget_Nm"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle", "circle-cw", "line", "figure8"])
def test_feasible_gftsmc_converges_on_the_turtlebot_with_its_own_limits(name):
    """The same cascade, no retuning: point-contact tyres, the disturbance sized by the robot's inertia."""
    from ddmr_mj.core.config import GridConfig
    from ddmr_mj.core.schema import with_overrides
    from ddmr_mj.studies.grid import _settings, grid_starts

    overrides = {
        "robot.model": "turtlebot3_burger",
        "robot.wheels": "wheel_right_joint,wheel_left_joint",
        "robot.wheel_shape": "sphere",
        "reference.name": name,
        "reference.speed": "0.1",
        "reference.turn_rate": "1",
        "disturbance.scaling": "inertia",
        "distances": "3",
        "bearings": "1",
        "heading_errors": "3.13",
        "feasible.duration": "20",
    }
    config = with_overrides(GridConfig(), overrides)
    starts, _, _ = grid_starts(config)
    robot = dd.load_robot(config.robot.model, wheels=config.robot.wheels, settings=_settings(config))
    motor = torque_limits(config, robot)["motor"]
    limited = dd.load_robot(config.robot.model, wheels=config.robot.wheels, settings=_settings(config, motor))
    limits = traction_limits(robot, motor, grip_torque(robot), tyre_friction(robot))
    result = run_feasible(config, limited, limits, lambda reference: starts, plants=("mujoco",))
    assert result.disturbance_factor == pytest.approx(0.01436, rel=1e-3)  # M_11 / M_11 of Table 1
    mujoco = result.run(plant="mujoco", law="gftsmc").traces
    converged = convergence_time(mujoco.time, mujoco.error, position_tolerance=0.01, heading_tolerance=0.01)
    assert np.all(converged < config.feasible.duration), converged
    assert np.max(np.abs(mujoco.torque)) <= limits.motor_torque + 1e-12
    assert np.max(mujoco.slip[mujoco.time >= SLIP_GRACE]) < 0.05


def test_the_governor_starts_its_clock_at_the_first_observation():
    """A controller that acts ahead (``--predict``) first observes the robot at t = delay: the
    governor joins the reference where that pose is and keeps t, not 0, as its own time, so that a
    robot on the reference is seen with no lag. The same start at t = 0 is seen a delay behind."""
    from ddmr_mj.core.config import ReferenceConfig
    from ddmr_mj.core.contract import Observation
    from ddmr_mj.core.feasible.cascade import FEASIBLE_LAWS
    from ddmr_mj.studies.feasible import feasible_reference

    robot = dd.load_robot()
    limits = traction_limits(robot, 1.0, grip_torque(robot), tyre_friction(robot))
    function, _, samples = feasible_reference(ReferenceConfig(), limits, 1.0, robot.timestep)
    k = 20  # the robot on the reference at t = 20 ms, moving with it
    pose, velocity = samples.pose[k : k + 1], samples.velocity[k : k + 1]
    speeds = (robot.params.inverse_kinematics @ velocity[0])[None, :]
    lags = {}
    for time in (samples.time[k], 0.0):
        cascade = FEASIBLE_LAWS["gftsmc"](robot.params, limits, function, 0.01)
        cascade.reset()
        obs = Observation(float(time), pose, speeds, pose, velocity, np.zeros((1, 2)), 0.01)
        cascade(obs)
        governor = cascade.governor
        assert governor.time == pytest.approx(time + 0.01)
        lags[time] = float(governor.time - governor.sigma[0])  # [s] how far its clock is behind the time
    # the join is found on a grid of 1/720 of the period (4.4 ms here): on time to within it, or 20 ms ahead
    assert abs(lags[samples.time[k]]) < 0.0044 and lags[0.0] == pytest.approx(-samples.time[k], abs=0.0044)
