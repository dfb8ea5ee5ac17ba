"""The single-robot loop, compiled whole, gives the batch code's numbers bit for bit: every law combination,
contacts and snapshots, both ways a run stops, an engine error."""

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.controllers import InnerLawConfig
from ddmr_mj.core.single import compiled_controller


@pytest.mark.parametrize("coriolis", ["derived", "eq10", "eq33"])
@pytest.mark.parametrize("inner", ["gftsmc", "smc"])
@pytest.mark.parametrize("outer", ["paper", "corrected"])
def test_single_robot_path_equals_the_batch_code(robot, outer, inner, coriolis, opaque):
    reference = dd.sample_reference("circle", duration=1.5, timestep=robot.timestep)
    disturbance = np.random.default_rng(2).normal(0, 0.2, (len(reference.time), 2))
    runs = []
    for wrap in (lambda c: c, opaque):
        cascade = dd.Cascade.from_names(
            robot.params,
            outer=outer,
            inner=inner,
            period=robot.timestep,
            inner_config=InnerLawConfig(coriolis=coriolis),
        )
        assert (compiled_controller(wrap(cascade)) is None) == (wrap is opaque)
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


def test_single_robot_path_with_contacts_and_snapshots(robot, opaque):
    reference = dd.sample_reference("circle", duration=0.3, timestep=robot.timestep)
    runs = [
        dd.simulate(dd.MujocoPlant(robot), wrap(dd.Cascade.from_names(robot.params, period=robot.timestep)), reference,
                    measure_contacts=True, snapshot_every=50)
        for wrap in (lambda c: c, opaque)
    ]  # fmt: skip
    for name in ("pose", "slip", "normal_force", "snapshots"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name


def test_an_engine_error_in_the_compiled_loop_is_a_one_line_error_as_on_the_batch_path(tmp_path, opaque):
    """An arena too small for the solver: MuJoCo's mju_error inside the compiled loop's mj_step is caught
    (the process lives on) and reported with the message the Python bindings give on the batch path."""
    robot_file = (dd.load_robot().path.parent / "ddmr.xml").resolve()
    scene = tmp_path / "scene.xml"
    scene.write_text(
        f'<mujoco><include file="{robot_file}"/><size memory="4K"/>'
        '<worldbody><geom name="floor" size="0 0 0.05" type="plane"/></worldbody></mujoco>'
    )
    robot = dd.load_robot(scene)
    reference = dd.sample_reference("circle", duration=0.05, timestep=robot.timestep)
    messages = []
    for wrap in (lambda c: c, opaque):
        with pytest.raises(dd.DdmrError, match="stack overflow") as raised:
            dd.simulate(dd.MujocoPlant(robot), wrap(dd.Cascade.from_names(robot.params, period=robot.timestep)),
                        reference, [(1.0, 0.0, 1.5)])  # fmt: skip
        messages.append(str(raised.value))
    assert messages[0] == messages[1] and messages[0].startswith(f"MuJoCo stopped in a step of {scene}:")
    assert "\n" not in messages[0]


@pytest.mark.parametrize("case", ["torque MuJoCo refuses", "MuJoCo resets"])
def test_the_compiled_loop_stops_a_run_as_the_batch_code_does(robot, case, opaque):
    """The two ways a run leaves the compiled loop for Python mid-way: a start 1e9 m away makes the cascade
    command 3e11 N m at once (beyond what MuJoCo applies); a disturbance of 1e9 N m on one wheel at step 3
    gives an acceleration beyond MuJoCo's bound, and it warns and resets the data. Both paths stop at the
    same step for the same reason, record the same warnings, and log the same numbers after the stop."""
    reference = dd.sample_reference("circle", duration=0.05, timestep=robot.timestep)
    disturbance = np.zeros((len(reference.time), 2))
    start = [(1e9, 0.0, 0.0)] if case == "torque MuJoCo refuses" else [(1.0, -1.0, 0.3)]
    if case == "MuJoCo resets":
        disturbance[3, 0] = 1e9
    runs, warnings = [], []
    for wrap in (lambda c: c, opaque):
        plant = dd.MujocoPlant(robot)
        runs.append(dd.simulate(plant, wrap(dd.Cascade.from_names(robot.params, period=robot.timestep)), reference,
                                start, disturbance))  # fmt: skip
        warnings.append(plant.warnings)
    fast, batch = runs
    assert np.isfinite(fast.diverged_at[0]) and fast.diverged_reason == batch.diverged_reason
    assert np.array_equal(fast.diverged_at, batch.diverged_at)
    for name in ("pose", "wheel_speeds", "torque", "torque_command", "error", "command"):
        assert np.array_equal(getattr(fast, name), getattr(batch, name), equal_nan=True), name
    assert warnings[0] == warnings[1]
    assert (warnings[0] != []) == (case == "MuJoCo resets")
