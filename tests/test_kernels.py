"""The compiled row kernels: the arithmetic NumPy does, and a robot alone equals the same robot in a batch."""

import math

import numba
import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core import kernels
from ddmr_mj.core.controllers import INNER_LAWS, OUTER_LAWS, InnerLawConfig, OuterLawConfig, posture_error
from ddmr_mj.core.feasible import (
    BOUNDED_INNER_LAWS,
    FEASIBLE_LAWS,
    FeasibleGovernor,
    GovernorSettings,
    ReferenceFunction,
    TractionLimits,
)
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.single import compiled_controller
from ddmr_mj.core.stacked import StackedCascade

RNG = np.random.default_rng(7)
# ordinary values, tiny ones (the fractional powers near zero), large ones, and the special cases
VALUES = np.concatenate(
    [
        RNG.normal(0, 3, 4000),
        RNG.normal(0, 1e-4, 1000),
        RNG.uniform(-50, 50, 1000),
        [0.0, -0.0, np.nan, np.inf, -np.inf],
    ]
)


@kernels.kernel
def _elementwise(x, y):
    out = np.empty((9, len(x)))
    for i in range(len(x)):
        out[0, i] = math.sin(x[i])
        out[1, i] = math.cos(x[i])
        out[2, i] = math.exp(-abs(x[i]))
        out[3, i] = math.atan2(x[i], y[i])
        out[4, i] = math.hypot(x[i], y[i])
        out[5, i] = kernels.sig(x[i], 3 / 5)
        out[6, i] = kernels.minimum(x[i], y[i])
        out[7, i] = kernels.clip(x[i], -1.0, 1.0)
        out[8, i] = kernels.wrap_angle(x[i])
    return out


def test_the_kernels_functions_give_numpys_bits_on_this_machine():
    """The bit-identity of the batch code with what it replaced rests on this: if a NumPy build's
    float64 kernels differ from the C library's, this test names the function."""
    y = RNG.permutation(VALUES)
    out = _elementwise(VALUES, y)
    with np.errstate(invalid="ignore", over="ignore"):
        expected = {
            "sin": np.sin(VALUES),
            "cos": np.cos(VALUES),
            "exp": np.exp(-np.abs(VALUES)),
            "arctan2": np.arctan2(VALUES, y),
            "hypot": np.hypot(VALUES, y),
            "sig": np.sign(VALUES) * np.abs(VALUES) ** (3 / 5),
            "minimum": np.minimum(VALUES, y),
            "clip": np.clip(VALUES, -1.0, 1.0),
            "wrap_angle": wrap_angle(VALUES),
        }
    for row, (name, value) in zip(out, expected.items()):
        # np.array_equal with equal_nan treats 0.0 == -0.0: compare the bits of the numbers
        same = (row.view(np.int64) == value.view(np.int64)) | (np.isnan(row) & np.isnan(value))
        assert same.all(), f"{name} differs at {VALUES[~same][:3]}"


def _bits(value: float) -> int:
    return np.array(value).view(np.int64).item()


def test_minimum_maximum_and_clip_decide_ties_and_nan_as_numpy_does_on_arrays():
    """Ties between 0.0 and -0.0 and NaN bounds, where NumPy's loops make their own choices."""
    cases = [(0.0, -0.0), (-0.0, 0.0), (1.0, np.nan), (np.nan, 1.0)]
    for a, b in cases:
        assert _bits(kernels.minimum(a, b)) == _bits(np.minimum(np.full(8, a), b)[0]) or np.isnan(a) or np.isnan(b)
        assert _bits(kernels.maximum(a, b)) == _bits(np.maximum(np.full(8, a), b)[0]) or np.isnan(a) or np.isnan(b)
        assert np.isnan(kernels.minimum(a, b)) == np.isnan(np.minimum(a, b))
    for x, low, high in [(-0.0, 0.0, 1.0), (0.0, -0.0, 1.0), (-0.0, -1.0, 0.0), (0.0, -1.0, -0.0), (0.5, np.nan, 1.0),
                         (0.5, 0.0, np.nan), (np.nan, 0.0, 1.0), (2.0, -1.0, 1.0), (-2.0, -1.0, 1.0)]:  # fmt: skip
        expected = np.clip(np.full(8, x), low, high)[0]
        value = kernels.clip(x, low, high)
        assert (np.isnan(value) and np.isnan(expected)) or _bits(value) == _bits(expected), (x, low, high)


def _alone_and_batched(law, *arrays):
    """``law`` on the whole batch, and on each row alone, stacked."""
    batch = law(*arrays)
    alone = [law(*(a[i : i + 1] for a in arrays)) for i in range(len(arrays[0]))]
    return batch, alone


def _rows(count, width, scale=1.0):
    rows = RNG.normal(0, scale, (count, width))
    rows[2] = np.nan  # a diverged robot's row
    return rows


def test_every_outer_law_gives_a_row_the_same_bits_alone_and_in_a_batch():
    pose, reference_pose, reference_velocity = _rows(6, 3), _rows(6, 3), _rows(6, 2)
    governor_law = _limits_and_reference(dd.load_robot())[2].law
    for law in [OUTER_LAWS[name](OuterLawConfig()) for name in OUTER_LAWS] + [governor_law]:
        batch, alone = _alone_and_batched(law, pose, reference_pose, reference_velocity)
        for field in ("velocity", "error", "surface"):
            together = getattr(batch, field)
            assert np.array_equal(together, np.concatenate([getattr(a, field) for a in alone]), equal_nan=True)


def test_every_inner_law_gives_a_row_the_same_bits_alone_and_in_a_batch(robot):
    speeds, references, accelerations = _rows(6, 2, 5.0), _rows(6, 2, 5.0), _rows(6, 2, 50.0)
    laws = [
        INNER_LAWS[name](robot.params, InnerLawConfig(coriolis=c)) for name in INNER_LAWS for c in ("derived", "eq33")
    ]
    laws += [BOUNDED_INNER_LAWS[name](robot.params, 1.0, robot.timestep) for name in BOUNDED_INNER_LAWS]
    for law in laws:
        batch, alone = _alone_and_batched(law, speeds, references, accelerations)
        assert np.array_equal(batch, np.concatenate(alone), equal_nan=True), law.name


def test_posture_error_of_a_batch_is_each_rows():
    pose, reference_pose = _rows(5, 3), _rows(5, 3)
    batch, alone = _alone_and_batched(posture_error, pose, reference_pose)
    assert np.array_equal(batch, np.concatenate(alone), equal_nan=True)


def _limits_and_reference(robot, name="circle", *, compiled=True):
    """(limits, the reference ``name`` as a function: sampled by the governor's kernels, or where not
    ``compiled`` through Python at every step, a governor without a planned join)."""
    limits = TractionLimits.from_robot(robot.params, 1.0, np.array([1.3, 1.3]), 1.0, 9.81)
    function = ReferenceFunction(
        dd.sample_reference,
        name,
        speed=1.0,
        turn_rate=1.0,
        start=(2.0, 1.0, 0.5),
        period=dd.REFERENCES[name].period,
        row=dd.REFERENCES[name].row if compiled else -1,
    )
    return limits, function, FeasibleGovernor(limits, function, robot.timestep, GovernorSettings(plan_candidates=0))


@pytest.mark.parametrize("name", ["circle", "line", "figure8"])
def test_the_governor_moves_as_it_does_when_python_samples_the_reference(robot, name):
    """Its compiled reference and planned join against the same reference sampled through
    :func:`ddmr_mj.sample_reference` at every step, the planned join stepped from Python."""
    pose, velocity = RNG.normal(0, 1, (3, 3)), RNG.normal(0, 0.2, (3, 2))
    runs = []
    for compiled in (True, False):
        limits, function, _ = _limits_and_reference(robot, name, compiled=compiled)
        governor = FeasibleGovernor(limits, function, robot.timestep)
        governor.start(pose, velocity)
        runs.append([np.concatenate(governor.step(), axis=1) for _ in range(300)])
    assert np.array_equal(runs[0], runs[1])


def test_the_join_planned_once_per_distinct_start_is_each_starts_own(robot):
    """A batch that repeats starts (a sweep's: a few starts under many disturbances) plans each
    distinct start once; row by row, its joins are those each start plans alone."""
    pose, velocity = RNG.normal(0, 1, (3, 3)), RNG.normal(0, 0.2, (3, 2))
    order = [0, 1, 0, 2, 1, 0]
    limits, function, _ = _limits_and_reference(robot, "circle")
    batch = FeasibleGovernor(limits, function, robot.timestep)
    batch.start(pose[order], velocity[order])
    alone = []
    for i in order:
        governor = FeasibleGovernor(limits, function, robot.timestep)
        governor.start(pose[i : i + 1], velocity[i : i + 1])
        alone.append(governor.sigma)
    assert len(set(np.concatenate(alone))) == 3  # three starts, three joins: a mix-up would show
    assert np.array_equal(batch.sigma, np.concatenate(alone))


def _closed_forms(name, time, speed, turn_rate, start):
    """The shipped references written out in NumPy: an independent check of reference_row."""
    x0, y0, theta0 = start
    if name == "line":
        one = np.ones_like(time)
        pose = np.stack([x0 + speed * time * np.cos(theta0), y0 + speed * time * np.sin(theta0), theta0 * one], -1)
        return pose, np.stack([speed * one, 0 * one], -1)
    if name == "figure8":
        a = dd.core.references.FIGURE_EIGHT_AMPLITUDE
        w = speed / (a * np.sqrt(2.0))
        local = np.stack([a * np.sin(w * time), 0.5 * a * np.sin(2 * w * time)], -1)
        d1 = np.stack([a * w * np.cos(w * time), a * w * np.cos(2 * w * time)], -1)
        d2 = np.stack([-a * w**2 * np.sin(w * time), -4 * a * w**2 * np.sin(2 * w * time) / 2], -1)
        turn = theta0 - np.pi / 4
        xy = np.array([x0, y0]) + local @ np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]]).T
        # the heading unwrapped along a fine grid from t = 0, where it is pi/4 in the curve's frame
        grid = np.union1d(np.linspace(time.min(), time.max(), 400_001), [0.0])
        dense = np.unwrap(np.arctan2(np.cos(2 * w * grid), np.cos(w * grid)))
        dense += np.pi / 4 - dense[np.searchsorted(grid, 0.0)]
        heading = np.interp(time, grid, dense) + turn
        v = np.hypot(d1[:, 0], d1[:, 1])
        return np.column_stack([xy, heading]), np.stack([v, (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / v**2], -1)
    omega = turn_rate if name == "circle" else -turn_rate
    theta = theta0 + omega * time
    x = x0 + speed / omega * (np.sin(theta) - np.sin(theta0))
    y = y0 - speed / omega * (np.cos(theta) - np.cos(theta0))
    return np.stack([x, y, theta], -1), np.stack([speed + 0 * time, omega + 0 * time], -1)


@pytest.mark.parametrize("name", ["circle", "circle-cw", "line", "figure8"])
def test_each_shipped_reference_is_its_closed_form(name):
    time = np.concatenate([np.arange(20001) * 1e-3, RNG.uniform(-40, 40, 2000)])
    for speed, turn_rate, start in ((2.0, 2.0, (2.0, 1.0, np.pi / 6)), (0.37, 1.3, (0.3, -1.0, -2.0))):
        samples = dd.sample_reference(name, time, speed=speed, turn_rate=turn_rate, start=start)
        pose, velocity = _closed_forms(name, time, speed, turn_rate, start)
        np.testing.assert_allclose(samples.pose[:, :2], pose[:, :2], rtol=0, atol=1e-12)
        # the figure-eight's heading against one unwrapped along a grid: its branch, to the grid's accuracy
        np.testing.assert_allclose(samples.pose[:, 2], pose[:, 2], rtol=0, atol=1e-6 if name == "figure8" else 1e-12)
        np.testing.assert_allclose(samples.velocity, velocity, rtol=1e-13, atol=1e-13)
    assert dd.sample_reference(name, np.array([[0.0, 1.0]])).pose.shape == (1, 2, 3)  # the times' own shape


@pytest.mark.parametrize("compiled", [True, False])
def test_the_governor_moves_each_robot_alone_as_in_a_batch(robot, compiled):
    """The governor, its planned join included, for four starts at once and for each alone."""
    limits, function, _ = _limits_and_reference(robot, compiled=compiled)
    pose, velocity = RNG.normal(0, 1, (4, 3)), RNG.normal(0, 0.2, (4, 2))
    runs = []
    for rows in ([slice(0, 4)], [slice(i, i + 1) for i in range(4)]):
        steps = []
        for block in rows:
            governor = FeasibleGovernor(limits, function, robot.timestep)
            governor.start(pose[block], velocity[block])
            steps.append([np.concatenate(governor.step(), axis=1) for _ in range(300)])
        runs.append(np.concatenate([np.array(s) for s in steps], axis=1))
    assert np.array_equal(runs[0], runs[1])


def test_every_feasible_cascade_runs_a_robot_alone_as_in_a_batch(robot):
    limits, function, _ = _limits_and_reference(robot)
    reference = dd.sample_reference("circle", duration=0.5, timestep=robot.timestep, start=(2.0, 1.0, 0.5))
    starts = np.array([[1.0, 1.0, 0.0, 0.0, 0.0], [2.5, 0.5, 1.0, 0.1, 0.0], [2.0, 1.0, 0.5, 0.0, 0.0]])
    for name in FEASIBLE_LAWS:

        def run(rows, name=name):
            cascade = FEASIBLE_LAWS[name](robot.params, limits, function, robot.timestep)
            plant = dd.AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=len(starts[rows]))
            return dd.simulate(plant, cascade, reference, starts[rows], torque_limit=limits.motor_torque)

        batch = run(slice(0, 3))
        for i in range(3):
            alone = run(slice(i, i + 1))
            for field in ("pose", "torque_command", "error", "command", "wheel_reference"):
                assert np.array_equal(getattr(batch, field)[:, i], getattr(alone, field)[:, 0]), (name, field)


class _OwnCall(OUTER_LAWS["paper"]):
    """A user's outer law that changes the call but not the row kernel it inherits."""

    def __call__(self, pose, reference_pose, reference_velocity):
        command = super().__call__(pose, reference_pose, reference_velocity)
        return type(command)(command.velocity * 0.5, command.error, command.surface)


@pytest.mark.parametrize("inner", ["gftsmc", "smc"])
def test_a_feasible_cascade_alone_runs_its_float_path_with_the_batch_codes_bits(robot, inner):
    """One MuJoCo robot takes the float path (one compiled call a step); the same cascade as a stack of
    one takes the batch code: every trace equal. A reference sampled in Python takes the batch path."""
    limits, function, _ = _limits_and_reference(robot)
    reference = dd.sample_reference("circle", duration=0.6, timestep=robot.timestep, start=(2.0, 1.0, 0.5))
    disturbance = RNG.normal(0, 0.2, (len(reference.time), 2))
    runs = []
    for stacked in (False, True):
        cascade = FEASIBLE_LAWS[inner](robot.params, limits, function, robot.timestep)
        assert compiled_controller(cascade) is not None
        runs.append(
            dd.simulate(
                dd.MujocoPlant(robot), StackedCascade([cascade], [1]) if stacked else cascade, reference, [(1.0, 0.5, 0.2)],
                disturbance, torque_limit=limits.motor_torque, measure_contacts=True,
            )
        )  # fmt: skip
    for field in ("pose", "wheel_speeds", "torque", "torque_command", "error", "command", "outer_surface", "wheel_reference", "slip", "normal_force"):  # fmt: skip
        assert np.array_equal(getattr(runs[0], field), getattr(runs[1], field)), field
    _, python_sampled, _ = _limits_and_reference(robot, compiled=False)
    assert compiled_controller(FEASIBLE_LAWS[inner](robot.params, limits, python_sampled, robot.timestep)) is None


class _OwnRows(OUTER_LAWS["paper"]):
    """A user's outer law that changes the batch kernel its call runs, not the row kernel it inherits."""

    _rows = staticmethod(lambda *args: OUTER_LAWS["paper"]._rows(*args) * 0.5)


def test_a_law_that_overrides_its_call_is_not_run_through_the_inherited_row_kernel(robot, monkeypatch):
    inner = INNER_LAWS["gftsmc"](robot.params)
    own = dd.Cascade(robot.params, _OwnCall(), inner, period=robot.timestep)
    own_rows = dd.Cascade(robot.params, _OwnRows(), inner, period=robot.timestep)
    shipped = dd.Cascade(robot.params, OUTER_LAWS["paper"](), inner, period=robot.timestep)
    assert compiled_controller(own) is None and compiled_controller(own_rows) is None
    assert compiled_controller(shipped) is not None
    monkeypatch.setattr(numba.config, "DISABLE_JIT", True)  # plain Python cannot call MuJoCo's C step
    assert compiled_controller(shipped) is None


def test_the_compiled_code_is_cached_by_the_package_sources_and_falls_back_where_it_cannot_be_written(
    monkeypatch, tmp_path
):
    folder = kernels._cache_dir()
    assert folder.name.startswith("numba-") and folder.parent.name == "__pycache__"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(kernels, "_writable", lambda root: root != folder.parent and kernels.os.access(tmp_path, 2))
    assert kernels._cache_dir() == tmp_path / "ddmr_mj" / folder.name  # the same name: the same sources
