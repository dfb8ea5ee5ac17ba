"""Other MJCF robots: every shipped robot passes its documented bar; bad robots get one-line errors."""

import pathlib
import re

import mujoco
import numpy as np
import pytest

from ddmr_mj.core.analytic import coriolis_torque
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.analysis import wheel_space_dynamics
from ddmr_mj.mj.loading import load_robot, models_dir, shipped_robots
from ddmr_mj.studies.validation import validate

SCENES = list(shipped_robots().values())


def _readme_settings(scene: pathlib.Path) -> tuple[tuple[str, str], dict[str, float]]:
    """The wheels and the per-profile agreement bars a robot's README documents."""
    text = (scene.parent / "README.md").read_text()
    wheels = re.search(r"<!-- wheels: (\S+),(\S+) -->", text)
    bars = dict(re.findall(r"<!-- bar (\w+): ([0-9.]+) % -->", text))
    return ((wheels.group(1), wheels.group(2)) if wheels else ("right_wheel", "left_wheel")), {
        k: float(v) / 100 for k, v in bars.items()
    }


def test_three_robots_are_shipped():
    assert len(SCENES) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.parent.name)
def test_open_loop_agreement_meets_the_documented_bar(scene):
    wheels, bars = _readme_settings(scene)
    robot = load_robot(scene, wheels=wheels)
    result = validate(robot)
    for profile, row in zip(result.profiles, result.rows[result.physics]):  # the robot's equations on RK4
        bar = bars.get(profile.name, 0.005)
        assert row["position_gap_fraction"] <= bar, (profile.name, row["position_gap_fraction"], bar)
    # the headline, the same equations on MuJoCo's own scheme: within 0.1 % of path on every profile
    assert result.headline == "matched"
    assert all(row["position_gap_fraction"] <= 0.001 for row in result.rows[result.headline]), result.rows["matched"]


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.parent.name)
def test_projected_dynamics_equal_the_extracted_model(scene):
    wheels, _ = _readme_settings(scene)
    robot = load_robot(scene, wheels=wheels)
    rng = np.random.default_rng(11)
    for _ in range(5):
        pose, speeds = rng.uniform(-2, 2, 3), rng.uniform(-30, 30, 2)
        inertia, coriolis = wheel_space_dynamics(robot, pose, speeds)
        np.testing.assert_allclose(inertia, robot.params.wheel_space_inertia, rtol=1e-9)
        np.testing.assert_allclose(coriolis, coriolis_torque(robot.params, speeds), rtol=1e-6, atol=1e-12)


def test_turtlebot_needs_only_wheels_and_gets_torque_motors():
    scene = models_dir() / "turtlebot3_burger" / "scene.xml"
    with pytest.raises(DdmrError, match="robot has no joint named 'right_wheel'; pass --wheels"):
        load_robot(scene)
    robot = load_robot(scene, wheels=("wheel_right_joint", "wheel_left_joint"))
    assert "removed velocity actuator 'wheel_right_velocity' on wheel joint 'wheel_right_joint'" in robot.changes
    assert robot.model.actuator(robot.right.actuator_id).name == "wheel_right_joint_torque"
    assert robot.params.com_offset < 0 and robot.axle_midpoint[2] == pytest.approx(0.023)
    # lidar and castor bodies are rigidly attached: their mass is the chassis'
    assert robot.params.chassis_mass == pytest.approx(0.82573504 + 0.114 + 0.005)
    assert any("18 mm wide cylinder" in a for a in robot.assumptions)


def test_pioneer_needs_no_flags_and_has_its_com_behind_the_axle():
    robot = load_robot("pioneer3dx")
    assert robot.changes == ()
    assert robot.params.com_offset == pytest.approx(-0.045)
    assert robot.params.wheel_armature == pytest.approx(0.0015)


def test_tendon_drive_like_stretch_is_replaced_by_motors(edited_scene):
    def edit(spec):
        for name in ("right_wheel", "left_wheel"):
            spec.delete(spec.actuator(name))
        for name, coefficient in (("forward", 1.0), ("turn", -1.0)):
            tendon = spec.add_tendon(name=name)
            tendon.wrap_joint("right_wheel", 1.0)
            tendon.wrap_joint("left_wheel", coefficient)
            actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
            actuator.set_to_velocity(kv=10)
        spec.delete(spec.key("home"))

    robot = load_robot(edited_scene(edit))
    assert "removed actuator 'forward' on tendon 'forward', which couples the wheels" in robot.changes
    assert "removed actuator 'turn' on tendon 'turn', which couples the wheels" in robot.changes
    assert robot.model.nu == 2
    row = validate(robot, duration=2.0).rows["derived"]
    assert max(r["position_gap_fraction"] for r in row) < 0.005


def test_bare_robot_file_gets_a_floor():
    robot = load_robot(models_dir() / "ddmr" / "ddmr.xml")
    assert robot.changes == ("the file has no floor: added a ground plane at z = 0",)


def _add_wheel(spec, name, pos, axis=(0, 1, 0)):
    base = spec.body("base")
    body = base.add_body(name=name, pos=list(pos))
    body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis))
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=0.1)
    motor = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    motor.set_to_motor()


def test_three_driven_wheels_are_refused(edited_scene):
    def edit(spec):
        _add_wheel(spec, "rear_wheel", (-0.3, 0.0, 0.0))
        spec.delete(spec.key("home"))
        spec.delete(spec.geom("castor"))

    with pytest.raises(
        DdmrError,
        match=r"robot has 3 driven wheels \('right_wheel', 'left_wheel', 'rear_wheel'\); a differential drive has exactly two",
    ):
        load_robot(edited_scene(edit))


def test_wheels_that_are_not_coaxial_are_refused(edited_scene):
    path = edited_scene(lambda spec: setattr(spec.body("left_wheel"), "pos", [0.1, 0.5, 0.0]))
    with pytest.raises(DdmrError, match="wheels are not coaxial: the line between the wheel hinges is not their axis"):
        load_robot(path)
    path = edited_scene(lambda spec: setattr(spec.joint("left_wheel"), "axis", [0.2, 1.0, 0.0]))
    with pytest.raises(DdmrError, match="wheels are not coaxial: the two wheel hinge axes are not parallel"):
        load_robot(path)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--model", "README.md"], "is not MJCF: malformed XML"),
        (["--model", "pyproject.toml"], "is not MJCF"),
        (["--wheels", "front,back"], "robot has no joint named 'front'"),
        (["--wheels", "onlyone"], "robot.wheels takes 2 values, got 1"),
    ],
)
def test_cli_errors_are_one_line_never_a_traceback(tmp_path, capsys, argv, message):
    from ddmr_mj.cli import run_main
    from experiments.validate import main

    try:
        code = run_main(main, ["--out", str(tmp_path), "--study", "false", *argv])
    except SystemExit as exit_:  # argparse's own usage errors
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(message in line for line in err) and not any("Traceback" in line for line in err)
    assert not any(tmp_path.iterdir())
