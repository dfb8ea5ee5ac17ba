"""The sweep's running summary equals the same numbers computed from the full traces."""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core import closed_loop
from ddmr_mj.core.metrics import convergence_time, indices
from ddmr_mj.core.summary import INDEX_NAMES, SIGNALS, summarize
from ddmr_mj.mj.batch import RolloutPlant
from ddmr_mj.mj.settings import ModelSettings


def _starts(reference):
    """The paper's two starts and one on the reference, moving with it (the one that converges)."""
    on_reference = np.concatenate([reference.pose[0], reference.velocity[0]])
    return np.array([(1.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0), tuple(on_reference)])


def _offline(traces, grip_coefficient, load, slip_grace=0.1):
    time = traces.time
    error, wheel_error = traces.error, traces.wheel_speed_error
    signals = dict(
        theta=error[..., 2], x=error[..., 0], y=error[..., 1], right=wheel_error[..., 0], left=wheel_error[..., 1]
    )
    applied = traces.torque[:-1]
    hold = np.diff(time)[:, None]
    over = np.any(np.abs(applied) > grip_coefficient * load[:-1], axis=-1)
    late = time >= slip_grace
    return {
        "indices": {name: indices(time, value) for name, value in signals.items()},
        "converged_at": convergence_time(time, error, position_tolerance=0.01, heading_tolerance=0.01),
        "final_error": error[-1],
        "peak_torque": np.max(np.abs(applied), axis=(0, 2)),
        "time_over_grip": np.sum(over * hold, axis=0),
        "torque_variation": np.sum(np.abs(np.diff(applied, axis=0)), axis=(0, 2)),
        "torque_energy": np.sum(np.sum(applied**2, axis=-1) * hold, axis=0),
        "peak_slip": np.nanmax(traces.slip[late], axis=(0, 2)) if traces.slip is not None else None,
    }


def _compare(summary, expected):
    for signal in SIGNALS:
        for name in INDEX_NAMES:
            assert summary.indices[signal][name] == pytest.approx(
                expected["indices"][signal][name], rel=1e-12, abs=1e-15
            )
    for name in ("converged_at", "final_error", "peak_torque", "time_over_grip", "torque_variation", "torque_energy"):
        assert np.allclose(getattr(summary, name), expected[name], rtol=1e-12, atol=1e-12), name
    if expected["peak_slip"] is not None:
        assert np.allclose(summary.peak_slip, expected["peak_slip"], rtol=1e-12)


@pytest.mark.parametrize("duration", [6.0, 0.256], ids=["many chunks", "a last chunk of one sample"])
def test_summary_of_the_analytic_plant_equals_the_traces(duration):
    params = dd.paper_table1()
    reference = dd.sample_reference("circle", duration=duration, timestep=1e-3)
    disturbance = np.random.default_rng(3).normal(0, 0.02, (len(reference.time), 3, 2))
    runs = []
    for record in (dd.simulate, summarize):
        plant = dd.AnalyticPlant(params, timestep=1e-3, batch_size=3)
        cascade = dd.Cascade.from_names(params, period=1e-3)
        kwargs = (
            {}
            if record is dd.simulate
            else dict(grip_coefficient=np.full(2, 0.9 * params.wheel_radius), static_load=np.full(2, 30.0))
        )
        runs.append(record(plant, cascade, reference, _starts(reference), disturbance, torque_limit=2.0, **kwargs))
    traces, summary = runs
    expected = _offline(traces, 0.9 * params.wheel_radius, np.full(traces.torque.shape, 30.0))
    assert len(reference.time) % 128 == (1 if duration < 1 else 113)
    if duration > 1:
        assert np.isfinite(summary.converged_at).any() and np.isinf(summary.converged_at).sum() < 3
    assert summary.time_over_grip.max() > 0  # the limit is above the grip: the check is live
    _compare(summary, expected)


def test_summary_of_the_batched_mujoco_plant_equals_the_traces():
    robot = dd.load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))
    reference = dd.sample_reference("circle", duration=2.0, timestep=robot.timestep)
    runs = []
    for record in (dd.simulate, summarize):
        plant = RolloutPlant(robot, batch_size=3, nthread=0)
        cascade = dd.Cascade.from_names(robot.params, period=robot.timestep)
        kwargs = {} if record is dd.simulate else dict(grip_coefficient=np.full(2, 1.0 * robot.params.wheel_radius))
        runs.append(
            record(plant, cascade, reference, _starts(reference), torque_limit=1.0, measure_contacts=True, **kwargs)
        )
    traces, summary = runs
    expected = _offline(traces, 1.0 * robot.params.wheel_radius, traces.normal_force)
    assert summary.time_over_grip.max() > 0 and np.isfinite(summary.peak_slip).all()
    _compare(summary, expected)


def test_a_robots_summary_does_not_depend_on_its_batch():
    """Sums over time run sample by sample for each robot: the same numbers in a batch of 1 or of 7."""
    params = dd.paper_table1()
    reference = dd.sample_reference("circle", duration=1.0, timestep=1e-3)
    starts = np.array([(1.0, -1.0, 0.3 * i, 0.0, 0.0) for i in range(7)])
    disturbance = np.random.default_rng(5).normal(0, 0.2, (len(reference.time), 7, 2))

    def run(rows):
        plant = dd.AnalyticPlant(params, timestep=1e-3, batch_size=len(rows))
        return summarize(
            plant,
            dd.Cascade.from_names(params, period=1e-3),
            reference,
            starts[rows],
            disturbance[:, rows],
            grip_coefficient=np.full(2, 0.05),
            static_load=np.full(2, 30.0),
        )

    batch = run(np.arange(7))
    for i in (0, 3, 6):
        single = run(np.array([i]))
        for signal in SIGNALS:
            for name in INDEX_NAMES:
                assert single.indices[signal][name][0] == batch.indices[signal][name][i]
        for name in ("converged_at", "peak_torque", "time_over_grip", "torque_variation", "torque_energy"):
            assert getattr(single, name)[0] == getattr(batch, name)[i], name


@pytest.mark.parametrize("cascade_name, nthread", [("paper", 0), ("paper", 2), ("feasible", 2)])
def test_the_batched_mujoco_plants_compiled_loops_give_the_step_by_step_numbers(
    cascade_name, nthread, monkeypatch, opaque
):
    """RolloutPlant runs a cascade with a compiled controller robot by robot, each loop compiled whole
    (each_robot); behind a wrapper the same cascade steps the batch through mujoco.rollout. Every summary
    figure and trace is the same, bit for bit, for robots that run to the end, one whose torque MuJoCo
    refuses (a start 1e9 m away, under the paper's cascade) and one MuJoCo resets (1e9 N m on a wheel at
    step 300, in the third of the stretches the robots run between records); only the reason
    of the reset is worded apart (the compiled loop reads MuJoCo's warning, rollout hides it)."""
    from ddmr_mj.core.feasible import FEASIBLE_LAWS, ReferenceFunction, TractionLimits

    robot = dd.load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True, torque_limit=1.0))
    reference = dd.sample_reference("circle", duration=0.4, timestep=robot.timestep)
    starts = np.array([(1.0, -1.0, 0.3, 0.0, 0.0), (0.0, 0.2, 0.0, 0.0, 0.0), (1e9, 0.0, 0.0, 0.0, 0.0)] * 2)[:4]
    disturbance = np.random.default_rng(3).normal(0, 0.2, (len(reference.time), 4, 2))
    disturbance[300, 3, 0] = 1e9
    monkeypatch.setattr(closed_loop, "_STRETCH", 128)

    def cascade():
        if cascade_name == "paper":
            return dd.Cascade.from_names(robot.params, period=robot.timestep)
        limits = TractionLimits.from_robot(robot.params, 1.0, np.array([1.3, 1.3]), 1.0, 9.81)
        function = ReferenceFunction(dd.sample_reference, "circle", speed=1.0, turn_rate=1.0, start=(0.0, 0.0, 0.0),
                                     period=dd.REFERENCES["circle"].period, row=dd.REFERENCES["circle"].row)  # fmt: skip
        return FEASIBLE_LAWS["gftsmc"](robot.params, limits, function, robot.timestep)

    runs = [
        summarize(
            RolloutPlant(robot, batch_size=4, nthread=nthread),
            wrap(cascade()),
            reference,
            starts,
            disturbance,
            grip_coefficient=np.full(2, robot.params.wheel_radius),
            measure_contacts=True,
            record_traces=True,
        )  # fmt: skip
        for wrap in (lambda c: c, opaque)
    ]
    compiled, stepped = runs
    assert np.isnan(compiled.diverged_at[:2]).all() and np.isfinite(compiled.diverged_at[3])
    assert np.isfinite(compiled.diverged_at[2]) == (cascade_name == "paper")  # the feasible law's torque is bounded
    assert np.array_equal(compiled.diverged_at, stepped.diverged_at, equal_nan=True)
    assert compiled.diverged_reason[2] == stepped.diverged_reason[2]
    assert "mjWARN_BADQACC" in compiled.diverged_reason[3] and "reset" in stepped.diverged_reason[3]
    for name in ("final_error", "converged_at", "peak_torque", "time_over_grip", "peak_slip", "torque_variation", "torque_energy"):  # fmt: skip
        assert np.array_equal(getattr(compiled, name), getattr(stepped, name), equal_nan=True), name
    for signal in SIGNALS:
        for name in INDEX_NAMES:
            assert np.array_equal(compiled.indices[signal][name], stepped.indices[signal][name], equal_nan=True)
    for name in ("pose", "wheel_speeds", "torque", "torque_command", "error", "command", "wheel_reference", "slip", "normal_force"):  # fmt: skip
        assert np.array_equal(getattr(compiled.traces, name), getattr(stepped.traces, name), equal_nan=True), name
    assert np.isfinite(compiled.peak_slip[:2]).all() and compiled.time_over_grip[:2].max() > 0
