"""The batched MuJoCo plant (mujoco.rollout) gives, robot by robot, exactly the numbers of single runs.

As MuJoCo's own rollout tests compare rollout against a plain mj_step loop, these compare
:class:`RolloutPlant` against :class:`MujocoPlant` (a plain loop over MjData) on the same physics:
the robot loaded with the warm start disabled, which is what rollout runs.
"""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.batch import RolloutPlant
from ddmr_mj.mj.settings import ModelSettings

STARTS = np.array([(1.0, -1.0, 0.0), (0.0, 0.0, 0.0), (0.0, -0.5, 0.3), (0.5, 0.2, -1.0), (0.2, -0.9, 3.0)])


@pytest.fixture(scope="module")
def robot():
    return dd.load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))


def _run(robot, plant, starts, disturbance, duration=2.0):
    reference = dd.sample_reference("circle", duration=duration, timestep=robot.timestep)
    cascade = dd.Cascade.from_names(robot.params, period=plant.timestep)
    return dd.simulate(plant, cascade, reference, starts, disturbance, torque_limit=1.0, measure_contacts=True)


def _disturbance(robot, batch, duration=2.0, seed=0):
    steps = int(round(duration / robot.timestep)) + 1
    return np.random.default_rng(seed).normal(0.0, 0.2, (steps, batch, 2))


@pytest.mark.slow
@pytest.mark.parametrize("nthread", [0, 2])
def test_batch_equals_single_runs_bit_for_bit(robot, nthread):
    disturbance = _disturbance(robot, len(STARTS))
    batch = _run(robot, RolloutPlant(robot, batch_size=len(STARTS), nthread=nthread), STARTS, disturbance)
    assert np.isnan(batch.diverged_at).all()
    for i, start in enumerate(STARTS):
        single = _run(robot, dd.MujocoPlant(robot), start[None], disturbance[:, i : i + 1])
        for name in ("pose", "wheel_speeds", "torque", "torque_command", "error"):
            assert np.array_equal(getattr(single, name)[:, 0], getattr(batch, name)[:, i]), (i, name)
        # Contacts: the batch reads sensors of the state a step started from, the single plant
        # recomputes them; MujocoPlant's normal force is that of the step before (its last mj_forward).
        assert np.allclose(single.slip[:-1, 0], batch.slip[:-1, i], rtol=1e-9, atol=1e-12)
        assert np.allclose(single.normal_force[1:, 0], batch.normal_force[:-1, i], rtol=1e-9, atol=1e-9)
        assert np.isnan(batch.slip[-1, i]).all()


@pytest.mark.slow
def test_per_robot_models_equal_single_runs_of_each_model():
    slippery, grippy = (
        dd.load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True, wheel_friction=mu))
        for mu in (0.3, 1.2)
    )
    models = [slippery.model, grippy.model, slippery.model]
    disturbance = _disturbance(slippery, 3, seed=1)
    batch = _run(slippery, RolloutPlant(slippery, models=models, nthread=2), STARTS[:3], disturbance)
    for i, robot in enumerate((slippery, grippy, slippery)):
        single = _run(robot, dd.MujocoPlant(robot), STARTS[i : i + 1], disturbance[:, i : i + 1])
        assert np.array_equal(single.pose[:, 0], batch.pose[:, i]), i
    assert not np.array_equal(batch.pose[:, 0], batch.pose[:, 1])  # the friction took effect


def test_plant_copies_the_model_and_refuses_bad_batches(robot):
    warm = dd.load_robot()
    flags = warm.model.opt.disableflags
    RolloutPlant(warm, batch_size=2)
    assert warm.model.opt.disableflags == flags  # the caller's model is left warm-started
    with pytest.raises(DdmrError, match="sizes of the robot"):
        RolloutPlant(robot, models=[dd.load_robot("pioneer3dx").model])
    with pytest.raises(DdmrError, match="batch_size"):
        RolloutPlant(robot, batch_size=0)
    with pytest.raises(DdmrError, match="contact sensors"):
        RolloutPlant(warm).wheel_slip()


def test_a_robot_mujoco_resets_is_marked_diverged_and_reads_nan(robot):
    plant = RolloutPlant(robot, batch_size=2, nthread=0)
    plant.reset(np.zeros((2, 3)))
    plant.step(np.zeros((2, 2)))
    plant._state[1, 1 + robot.base_qpos_address] = np.nan  # an unstable state at t = dt: MuJoCo resets it
    plant.step(np.zeros((2, 2)))  # the state the step started from is not a result: dated dt
    assert np.isnan(plant.diverged_at[0]) and plant.diverged_at[1] == pytest.approx(plant.timestep)
    assert np.isfinite(plant.pose[0]).all() and np.isnan(plant.pose[1]).all()
    plant.step(np.zeros((2, 2)))  # it is stepped on from its start, silently, and still reads NaN
    assert np.isnan(plant.pose[1]).all() and plant.diverged_at[1] == pytest.approx(plant.timestep)


def test_a_reset_at_the_first_step_is_caught_and_both_plants_date_it_alike(robot):
    plants = [RolloutPlant(robot, batch_size=1, nthread=0), dd.MujocoPlant(robot)]
    for plant in plants:
        plant.reset(np.zeros((1, 3)))
    plants[0]._state[0, 1 + robot.base_qpos_address] = np.nan
    plants[1].datas[0].qpos[robot.base_qpos_address] = np.nan
    for _ in range(3):
        for plant in plants:
            plant.step(np.zeros((1, 2)))
    assert plants[0].diverged_at[0] == plants[1].diverged_at[0] == 0.0  # the start was the bad state
    assert plants[0].time == plants[1].time
