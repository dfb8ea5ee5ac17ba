"""The single-robot path (Python floats) gives the batch code's numbers bit for bit, for every law combination."""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.controllers import InnerLawConfig
from ddmr_mj.core.single import scalar_cascade


class _Opaque:
    """The same cascade behind a wrapper: simulate() cannot see its laws and runs the batch code."""

    def __init__(self, cascade):
        self.cascade = cascade

    def reset(self):
        self.cascade.reset()

    def __call__(self, *args):
        return self.cascade(*args)


@pytest.fixture(scope="module")
def robot():
    return dd.load_robot()


@pytest.mark.parametrize("coriolis", ["derived", "eq10", "eq33"])
@pytest.mark.parametrize("inner", ["gftsmc", "smc"])
@pytest.mark.parametrize("outer", ["paper", "corrected"])
def test_single_robot_path_equals_the_batch_code(robot, outer, inner, coriolis):
    reference = dd.sample_reference("circle", duration=1.5, timestep=robot.timestep)
    disturbance = np.random.default_rng(2).normal(0, 0.2, (len(reference.time), 2))
    runs = []
    for wrap in (lambda c: c, _Opaque):
        cascade = dd.Cascade.from_names(
            robot.params,
            outer=outer,
            inner=inner,
            period=robot.timestep,
            inner_config=InnerLawConfig(coriolis=coriolis),
        )
        assert (scalar_cascade(wrap(cascade)) is None) == (wrap is _Opaque)
        runs.append(
            dd.simulate(
                dd.MujocoPlant(robot), wrap(cascade), reference, [(1.0, -1.0, 0.3)], disturbance, torque_limit=1.0
            )
        )
    fast, batch = runs
    for name in (
        "pose",
        "wheel_speeds",
        "torque",
        "torque_command",
        "error",
        "command",
        "outer_surface",
        "wheel_reference",
    ):
        assert np.array_equal(getattr(fast, name), getattr(batch, name)), name
    assert np.array_equal(fast.diverged_at, batch.diverged_at, equal_nan=True)


def test_single_robot_path_with_contacts_and_snapshots(robot):
    reference = dd.sample_reference("circle", duration=0.3, timestep=robot.timestep)
    runs = [
        dd.simulate(dd.MujocoPlant(robot), wrap(dd.Cascade.from_names(robot.params, period=robot.timestep)), reference,
                    measure_contacts=True, snapshot_every=50)
        for wrap in (lambda c: c, _Opaque)
    ]  # fmt: skip
    for name in ("pose", "slip", "normal_force", "snapshots"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
