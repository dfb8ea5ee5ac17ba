"""Stacked runs (several cascades as one batch, each on its own rows) equal separate runs, bit for bit.

The circle experiment runs every law of one plant as one batch (:class:`StackedCascade`), and the
feasible cascades with bounded inner laws share one governor; these compare each block of such a
batch with the same cascade run alone on the same plant, on both plants.
"""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import FEASIBLE_LAWS, ReferenceFunction, TractionLimits, stacked_feasible
from ddmr_mj.core.references import sample_reference
from ddmr_mj.core.stacked import StackedCascade, split_traces
from ddmr_mj.mj.analysis import grip_torque, tyre_friction

STARTS = np.array([(1.0, -1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0), (2.0, 1.0, np.pi / 6, 1.0, 1.0)])
FIELDS = ("pose", "wheel_speeds", "torque", "torque_command", "error", "command", "wheel_reference", "slip")


def _plant(robot, name, batch):
    if name == "mujoco":
        return dd.MujocoPlant(robot, batch_size=batch)
    return dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=batch)


def _assert_same(alone, block):
    for name in FIELDS:
        a, b = getattr(alone, name), getattr(block, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.array_equal(a, b, equal_nan=True), name
    assert np.array_equal(alone.diverged_at, block.diverged_at, equal_nan=True)
    assert alone.diverged_reason == block.diverged_reason
    assert alone.warnings == block.warnings


@pytest.mark.parametrize("plant_name", ["analytic", "mujoco"])
def test_stacked_paper_cascades_equal_separate_runs(robot, plant_name):
    reference = sample_reference("circle", duration=0.5, timestep=robot.timestep)
    disturbance = np.random.default_rng(3).normal(0.0, 0.2, (len(reference.time), 2))
    pairs = [("paper", "gftsmc"), ("paper", "smc"), ("corrected", "gftsmc")]

    def cascade(outer, inner):
        return dd.Cascade.from_names(robot.params, outer=outer, inner=inner, period=robot.timestep)

    stacked = StackedCascade([cascade(*pair) for pair in pairs], [len(STARTS)] * len(pairs))
    mujoco = plant_name == "mujoco"
    options = dict(torque_limit=1.0, measure_contacts=mujoco)
    batch = dd.simulate(
        _plant(robot, plant_name, stacked.batch_size),
        stacked,
        reference,
        np.tile(STARTS, (3, 1)),
        disturbance,
        **options,
    )
    for pair, block in zip(pairs, split_traces(batch, stacked.sizes)):
        alone = dd.simulate(
            _plant(robot, plant_name, len(STARTS)), cascade(*pair), reference, STARTS, disturbance, **options
        )
        _assert_same(alone, block)


@pytest.mark.parametrize("plant_name", ["analytic", "mujoco"])
def test_feasible_laws_sharing_a_governor_equal_separate_runs(robot, plant_name):
    limits = TractionLimits.from_robot(robot.params, 1.0, grip_torque(robot), tyre_friction(robot))
    function = ReferenceFunction(
        sample_reference,
        "circle",
        speed=0.5,
        turn_rate=0.5,
        start=(2.0, 1.0, np.pi / 6),
        period=dd.REFERENCES["circle"].period,
    )
    reference = sample_reference("circle", duration=0.4, timestep=robot.timestep, speed=0.5, turn_rate=0.5)
    laws = ("kanayama", "gftsmc", "smc")
    stacked, order = stacked_feasible(laws, robot.params, limits, function, robot.timestep, len(STARTS))
    assert order == ["gftsmc", "smc", "kanayama"]  # the laws that share the governor first
    assert len(stacked.cascades) == 2
    mujoco = plant_name == "mujoco"
    options = dict(torque_limit=limits.motor_torque, measure_contacts=mujoco)
    batch = dd.simulate(
        _plant(robot, plant_name, stacked.batch_size), stacked, reference, np.tile(STARTS, (3, 1)), **options
    )
    for law, block in zip(order, split_traces(batch, [len(STARTS)] * len(order))):
        cascade = FEASIBLE_LAWS[law](robot.params, limits, function, robot.timestep)
        alone = dd.simulate(_plant(robot, plant_name, len(STARTS)), cascade, reference, STARTS, **options)
        _assert_same(alone, block)


def test_split_renumbers_warnings_and_divergences(robot):
    reference = sample_reference("circle", duration=0.05, timestep=robot.timestep)
    stacked = StackedCascade([dd.Cascade.from_names(robot.params, period=robot.timestep) for _ in range(2)], [1, 2])
    traces = dd.simulate(dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=3), stacked, reference)
    traces.warnings = ({"robot": 2, "warning": "mjWARN_BADQACC", "count": 1},)
    traces.diverged_at = np.array([np.nan, np.nan, 0.02])
    traces.diverged_reason = (None, None, "why")
    first, second = split_traces(traces, [1, 2])
    assert first.warnings == () and second.warnings == ({"robot": 1, "warning": "mjWARN_BADQACC", "count": 1},)
    assert np.isnan(first.diverged_at).all() and second.diverged_reason == (None, "why")
    assert second.pose.shape == (len(reference.time), 2, 3)
    with pytest.raises(DdmrError, match="do not make a batch of 3"):
        split_traces(traces, [1, 1])
    with pytest.raises(DdmrError, match="one positive row count per cascade"):
        StackedCascade([stacked], [0])
