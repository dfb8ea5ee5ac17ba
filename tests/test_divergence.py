"""Divergence is a result, not a crash: a run that blows up stops with its time, plant, reason and
last state, the runs beside it go on, and every MuJoCo warning is kept."""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plant import BAD_TORQUE
from ddmr_mj.core.traces import divergence, robot_warnings
from ddmr_mj.mj.batch import RolloutPlant
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.mj.settings import ModelSettings
from ddmr_mj.reports.incidents import incident_lines, incident_rows


@pytest.fixture(scope="module")
def robot():
    return dd.load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))


def _plants(robot):
    return {
        "analytic": dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=3),
        "mujoco": MujocoPlant(robot, batch_size=3),
        "rollout": RolloutPlant(robot, batch_size=3),
    }


@pytest.mark.parametrize("plant_name", ["analytic", "mujoco", "rollout"])
def test_a_bad_torque_stops_its_robot_and_no_other(robot, plant_name):
    plant = _plants(robot)[plant_name]
    plant.reset(np.zeros(3))
    plant.step(np.zeros(2))
    # NaN, and a finite torque MuJoCo would call bad (it would zero every control and go on)
    plant.step([[np.nan, 0.0], [0.0, 1e11], [0.05, 0.05]])
    dt = plant.timestep
    np.testing.assert_allclose(plant.diverged_at, [2 * dt, 2 * dt, np.nan])
    assert plant.diverged_reason == [BAD_TORQUE, BAD_TORQUE, None]
    for _ in range(5):
        plant.step([[0.05, 0.05]] * 3)
    assert np.isnan(plant.pose[:2]).all() and np.isfinite(plant.pose[2]).all()
    assert plant.wheel_speeds[2, 0] > 0  # the third robot drives on
    np.testing.assert_allclose(plant.diverged_at[:2], [2 * dt, 2 * dt])  # the time stays that of the stop


def test_the_single_robot_path_stops_on_a_bad_torque_too(robot):
    plant = MujocoPlant(robot)
    plant.reset(np.zeros(3))
    plant.single_step(0.0, 0.0, 0.0, 0.0)
    plant.single_step(float("inf"), 0.0, 0.0, 0.0)
    assert plant.diverged_at[0] == pytest.approx(2 * plant.timestep)
    assert plant.diverged_reason == [BAD_TORQUE]
    assert all(np.isnan(plant.single_state()))
    assert plant.warnings == []  # MuJoCo never saw the bad control


@pytest.mark.parametrize("plant_name", ["analytic", "mujoco"])
def test_a_closed_loop_that_blows_up_is_a_record_not_an_exception(robot, plant_name):
    """A start 1e9 m away makes the paper's cascade command 3e11 N m at once, beyond what MuJoCo applies."""
    plant = _plants(robot)[plant_name]
    reference = dd.sample_reference("circle", duration=0.05, timestep=plant.timestep)
    cascade = dd.Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=plant.timestep)
    starts = [[1e9, 0.0, 0.0], [1.0, -1.0, 0.0], [0.0, 0.0, 0.0]]
    traces = dd.simulate(plant, cascade, reference, starts)
    assert np.isnan(traces.diverged_at[1:]).all()
    assert np.isfinite(traces.pose[:, 1:]).all()  # the other runs went on to the end
    record = divergence(traces, 0, plant_name)
    assert record["plant"] == plant_name and record["reason"]
    k = int(np.searchsorted(traces.time, record["time_s"] - 0.5 * plant.timestep)) - 1
    assert record["last_time_s"] == traces.time[k] and record["last_pose"] == list(traces.pose[k, 0])
    assert np.isnan(traces.pose[k + 1 :, 0]).all()  # nothing after the stop passes for a result
    assert divergence(traces, 1, plant_name) is None


def test_mujoco_instability_is_dated_explained_and_listed(robot):
    """A disturbance of 1e9 N m on one wheel gives an acceleration beyond MuJoCo's 1e10 bound: it resets."""
    plant = MujocoPlant(robot, batch_size=2)
    reference = dd.sample_reference("circle", duration=0.02, timestep=plant.timestep)

    def cascade(obs):  # a controller that returns the bare torque: none
        return np.zeros((2, 2))

    cascade.reset = lambda: None
    disturbance = np.zeros((len(reference.time), 2, 2))
    disturbance[0, 0, 0] = 1e9
    traces = dd.simulate(plant, cascade, reference, [[0.0, 0.0, 0.0]] * 2, disturbance)
    # the state the bad acceleration came from is still a result; the next one is not
    assert traces.diverged_at[0] == plant.timestep and np.isnan(traces.diverged_at[1])
    assert traces.diverged_reason[0].startswith("MuJoCo found a bad number in the state (mjWARN_BADQACC")
    assert divergence(traces, 0, "mujoco")["last_time_s"] == 0.0
    warnings = robot_warnings(traces, 0)
    assert [w["warning"] for w in warnings] == ["mjWARN_BADQACC"]
    assert warnings[0]["first_s"] == 0.0 and warnings[0]["count"] == 1
    assert robot_warnings(traces, 1) == [] and np.isfinite(traces.pose[:, 1]).all()

    lines = "\n".join(incident_lines(incident_rows({"law": "test"}, traces, "mujoco", [[0, 0, 0]] * 2)))
    assert "1 of 2 runs diverged" in lines and "mjWARN_BADQACC" in lines and "MuJoCo warned, in these runs" in lines


def test_a_start_beyond_mujocos_bound_is_bad_input(robot):
    plant = dd.AnalyticPlant(robot.params, timestep=robot.timestep)
    reference = dd.sample_reference("circle", duration=0.01, timestep=plant.timestep)
    cascade = dd.Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=plant.timestep)
    with pytest.raises(DdmrError, match="a start's numbers must be finite and within"):
        dd.simulate(plant, cascade, reference, [[1e11, 0.0, 0.0]])


@pytest.mark.parametrize("plant_name", ["mujoco", "rollout"])
def test_both_mujoco_plants_date_an_instability_alike(robot, plant_name):
    """A bad velocity at the start is dated at the start; a bad acceleration (a disturbance of 1e9 N m)
    one step later, since the state it came from is still a result."""
    plant = _plants(robot)[plant_name]
    plant.reset(np.zeros(3), [[1e11, 1e11], [0.0, 0.0], [0.0, 0.0]])
    plant.step(np.zeros(2), [[0.0, 0.0], [1e9, 0.0], [0.0, 0.0]])
    assert plant.diverged_at[0] == 0.0 and plant.diverged_at[1] == plant.timestep and np.isnan(plant.diverged_at[2])
    assert plant.diverged_reason[2] is None and all(plant.diverged_reason[:2])


def test_a_warning_log_keeps_its_counts_through_mujocos_reset(robot):
    """MuJoCo's reset zeroes every warning counter; the log adds what came before."""
    import mujoco

    plant = MujocoPlant(robot)
    plant.reset(np.zeros(3))
    data = plant.datas[0]
    plant.step(np.zeros(2))
    data.warning[int(mujoco.mjtWarning.mjWARN_CNSTRFULL)].number += 3  # as if MuJoCo had warned 3 times
    plant.step(np.zeros(2))
    data.qvel[:] = 1e11  # the next step finds a bad velocity and resets the data
    plant.step(np.zeros(2))
    (full, bad) = plant.warnings
    dt = plant.timestep
    assert (full["warning"], full["count"], full["first_s"], full["last_s"]) == ("mjWARN_CNSTRFULL", 3, dt, dt)
    assert (bad["warning"], bad["count"], bad["first_s"]) == ("mjWARN_BADQVEL", 1, 2 * dt)
    assert plant.diverged_at[0] == 2 * dt


def test_a_report_of_runs_without_incidents_says_so(robot):
    plant = dd.AnalyticPlant(robot.params, timestep=robot.timestep)
    reference = dd.sample_reference("circle", duration=0.01, timestep=plant.timestep)
    cascade = dd.Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=plant.timestep)
    traces = dd.simulate(plant, cascade, reference)
    lines = incident_lines(incident_rows({}, traces, "analytic", [[0, 0, 0]]))
    assert "None of the 1 runs diverged." in lines and "MuJoCo raised no warning in any run." in lines
