"""A controller of yours that opts into the compiled loops (dd.RowController): the compiled loops
give the step-by-step path's numbers bit for bit, one MuJoCo robot and a batch; what is wrong with
one is a line."""

import numba
import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.row_controller import RowLoop
from ddmr_mj.core.single import compiled_controller
from ddmr_mj.core.summary import summarize
from ddmr_mj.mj.batch import RolloutPlant


@numba.njit(cache=True)
def kanayama_step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    """Kanayama's law on the wheel speeds with a P torque, a slowly growing gain held in ``memory``
    (so the step's state, the time and the reference's acceleration all reach the numbers)."""
    cos, sin = np.cos(theta), np.sin(theta)
    x_e = cos * (x_d - x) + sin * (y_d - y)
    y_e = -sin * (x_d - x) + cos * (y_d - y)
    theta_e = theta_d - theta
    v = v_d * np.cos(theta_e) + gains[0] * x_e + 0.01 * dv_d
    omega = omega_d + v_d * (gains[1] * y_e + gains[2] * np.sin(theta_e)) + 0.01 * domega_d
    memory[0] += 1e-4 * (1.0 + time)
    gain = gains[5] + memory[0]
    return gain * ((v + gains[4] * omega) / gains[3] - right), gain * ((v - gains[4] * omega) / gains[3] - left)


def kanayama(robot, compile_from=0):
    p = robot.params
    controller = dd.RowController(kanayama_step, [1.0, 10.0, 3.0, p.wheel_radius, p.half_track, 2.0], memory_size=1)
    controller.compile_from = compile_from  # 0: the compiled loops for these short runs too
    return controller


def test_one_robot_on_the_compiled_loop_gives_the_step_by_step_numbers(robot, opaque):
    reference = dd.sample_reference("circle", duration=1.0, timestep=robot.timestep)
    disturbance = np.random.default_rng(4).normal(0, 0.2, (len(reference.time), 2))
    runs, memories = [], []
    for wrap in (lambda c: c, opaque):
        controller = kanayama(robot)
        assert isinstance(compiled_controller(wrap(controller), 1, reference), RowLoop) == (wrap is not opaque)
        runs.append(dd.simulate(dd.MujocoPlant(robot), wrap(controller), reference, [(0.5, -0.5, 0.3)], disturbance,
                                torque_limit=1.0))  # fmt: skip
        memories.append(controller.memory.copy())
    fast, batch = runs
    for name in ("pose", "wheel_speeds", "torque", "torque_command", "error", "command", "wheel_reference"):
        assert np.array_equal(getattr(fast, name), getattr(batch, name), equal_nan=True), name
    assert np.array_equal(memories[0], memories[1]) and memories[0][0, 0] > 0.1  # the state was kept, and the same
    assert np.all(np.isnan(fast.command)) and np.all(np.isfinite(fast.error))  # as for any bare torque


def test_a_batch_on_the_compiled_loops_gives_the_step_by_step_numbers(robot, opaque):
    reference = dd.sample_reference("figure8", duration=0.6, timestep=robot.timestep)
    starts = [(0.3, 0.1, 0.0), (-0.2, 0.4, 1.0), (0.0, 0.0, 3.0)]
    results = [
        summarize(RolloutPlant(robot, batch_size=3, nthread=0), wrap(kanayama(robot)), reference, starts,
                  torque_limit=1.0, record_traces=True)
        for wrap in (lambda c: c, opaque)
    ]  # fmt: skip
    for name in ("pose", "wheel_speeds", "torque", "error"):
        assert np.array_equal(getattr(results[0].traces, name), getattr(results[1].traces, name)), name
    assert np.array_equal(results[0].final_error, results[1].final_error)
    assert np.array_equal(results[0].torque_variation, results[1].torque_variation)


def test_a_short_run_takes_the_step_by_step_path_and_a_long_one_the_compiled_loop(robot):
    reference = dd.sample_reference("circle", duration=1.0, timestep=robot.timestep)  # 1001 robot-steps
    assert compiled_controller(kanayama(robot, compile_from=None), 1, reference) is None  # below 20 000
    assert isinstance(compiled_controller(kanayama(robot, compile_from=None), 20, reference), RowLoop)
    assert isinstance(compiled_controller(kanayama(robot, compile_from=1001), 1, reference), RowLoop)


def test_rows_called_from_python_and_in_its_batch_kernel_give_the_same_bits(robot):
    """Up to PYTHON_ROWS rows __call__ calls the step row by row from Python, beyond in a compiled batch kernel."""
    from ddmr_mj.core.row_controller import PYTHON_ROWS

    rng = np.random.default_rng(7)
    rows = PYTHON_ROWS + 3
    obs = dd.Observation(0.4, rng.normal(size=(rows, 3)), rng.normal(size=(rows, 2)), rng.normal(size=(rows, 3)),
                         rng.normal(size=(rows, 2)), rng.normal(size=(rows, 2)), 0.001)  # fmt: skip
    together = kanayama(robot)(obs)
    alone = np.vstack([kanayama(robot)(obs.rows(slice(i, i + 1))) for i in range(rows)])
    assert np.array_equal(together, alone)


def test_the_analytic_plant_runs_it_step_by_step(robot):
    reference = dd.sample_reference("circle", duration=0.5, timestep=robot.timestep)
    plant = dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=2)
    traces = dd.simulate(plant, kanayama(robot), reference, [(0.2, 0.0, 0.0), (0.0, 0.3, 0.5)], torque_limit=1.0)
    assert traces.torque.shape == (len(reference.time), 2, 2) and np.all(np.isfinite(traces.pose))
    assert not np.array_equal(traces.torque[:, 0], traces.torque[:, 1])  # each row its own numbers


def not_compiled(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    return 0.0, 0.0


@numba.njit(cache=True)
def zero_step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    return 0.0, 0.0


class WrongMemory(dd.RowController):
    def initial_memory(self, batch):
        return np.zeros((batch, 3))


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda: dd.RowController(not_compiled), "step must be a numba.njit function, got function ('not_compiled')"),
        (lambda: dd.RowController(zero_step, [1.0, np.nan]), "gains must be numbers, not NaN, got [1.0, nan]"),
        (lambda: setattr(dd.RowController(zero_step), "compile_from", -1), "compile_from must be a whole number >= 0"),
        (lambda: setattr(dd.RowController(zero_step), "compile_from", "often"), "compile_from must be a whole number"),
        (lambda: dd.RowController(zero_step, ["fast"]), "gains must be numbers"),
        (lambda: dd.RowController(zero_step, memory_size=-1), "memory_size must be a whole number >= 0, got -1"),
        (lambda: dd.RowController(zero_step, memory_size=1.5), "memory_size must be a whole number >= 0, got 1.5"),
        (lambda: WrongMemory(zero_step, memory_size=1)(_observation()), "initial_memory(1) must be a (1, 1) array"),
    ],
    ids=[
        "not compiled",
        "NaN gain",
        "negative compile_from",
        "text compile_from",
        "text gain",
        "negative memory",
        "fractional memory",
        "wrong initial memory",
    ],
)
def test_what_is_wrong_with_a_row_controller_is_one_line(make, fragment):
    with pytest.raises(dd.DdmrError) as error:
        make()
    assert fragment in str(error.value) and "\n" not in str(error.value)


def _observation():
    from ddmr_mj.core.plugins import first_observation

    return first_observation(0.001)
