"""The shipped MJCF: Table 1 exactly, Menagerie's smoke test, and clear errors for bad robots."""

import dataclasses
import pathlib

import mujoco
import numpy as np
import pytest

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import paper_table1
from ddmr_mj.mj.loading import load_robot, models_dir, shipped_robots
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.mj.settings import ModelSettings


def test_mjcf_matches_table1():
    robot = load_robot()
    for field in dataclasses.fields(paper_table1()):
        assert getattr(robot.params, field.name) == pytest.approx(
            getattr(paper_table1(), field.name), rel=1e-12, abs=1e-15
        ), field.name
    assert robot.assumptions == ()


def test_names_the_project_relies_on():
    model = load_robot().model
    assert model.joint("base").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.body(model.joint("base").bodyid[0]).name == "base"
    for name in ("right_wheel", "left_wheel"):
        assert model.joint(name).type == mujoco.mjtJoint.mjJNT_HINGE
        assert model.actuator(name).trnid[0] == model.joint(name).id


def test_positive_torque_on_both_wheels_drives_forward():
    plant = MujocoPlant(load_robot())
    plant.reset([0.0, 0.0, 0.7])
    for _ in range(500):
        plant.step([0.3, 0.3])
    x, y, theta = plant.pose[0]
    assert np.hypot(x, y) > 0.05
    assert np.arctan2(y, x) == pytest.approx(0.7, abs=1e-3)
    assert np.all(plant.wheel_speeds > 0)


@pytest.mark.parametrize("scene", list(shipped_robots().values()), ids=lambda p: p.parent.name)
def test_scene_survives_random_controls_without_warnings(scene):
    """Menagerie's smoke test, on every shipped robot's scene as written."""
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange.T
    while data.time < 1.0:
        data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    assert all(data.warning[i].number == 0 for i in range(len(data.warning))), [w.number for w in data.warning]


def test_torque_limit_setting_sets_ctrlrange_and_forcerange():
    robot = load_robot(settings=ModelSettings(torque_limit=1.5))
    assert np.allclose(robot.model.actuator_ctrlrange, [[-1.5, 1.5], [-1.5, 1.5]])
    assert np.allclose(robot.model.actuator_forcerange, [[-1.5, 1.5], [-1.5, 1.5]])
    plant = MujocoPlant(robot)
    plant.reset([0, 0, 0])
    plant.step([100.0, -100.0])
    np.testing.assert_allclose(plant.applied_torque()[0], [1.5, -1.5])


def test_torque_limit_accounts_for_gear_and_gain(edited_scene):
    def edit(spec):
        spec.actuator("right_wheel").gear = [2, 0, 0, 0, 0, 0]
        spec.actuator("right_wheel").gainprm = [4] + [0] * 9

    robot = load_robot(edited_scene(edit), settings=ModelSettings(torque_limit=1.5))
    plant = MujocoPlant(robot)
    plant.reset([0, 0, 0])
    assert plant.torque_limit() == pytest.approx([1.5, 1.5])
    plant.step([0.5, 0.5])
    np.testing.assert_allclose(plant.applied_torque()[0], [0.5, 0.5])
    plant.step([100.0, -100.0])
    np.testing.assert_allclose(plant.applied_torque()[0], [1.5, -1.5])


def _write(tmp_path, text, name="robot.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_robot_loaded_again_is_its_own_copy_and_an_edited_include_is_compiled_afresh(tmp_path):
    """load_robot remembers what it compiled, keyed by the files the compile read: each load gets
    its own model, and an edit of the included robot file (same scene file) is seen at once."""
    import shutil

    shutil.copytree(models_dir() / "ddmr", tmp_path / "ddmr")
    scene = tmp_path / "ddmr" / "scene.xml"
    first, second = load_robot(scene), load_robot(scene)
    assert first.model is not second.model
    first.model.body_mass[:] = 99.0
    assert load_robot(scene).params.chassis_mass == pytest.approx(paper_table1().chassis_mass)
    robot_file = tmp_path / "ddmr" / "ddmr.xml"
    text = robot_file.read_text()
    assert text.count('mass="6"') == 1  # the chassis' 6 kg of Table 1
    robot_file.write_text(text.replace('mass="6"', 'mass="7.5"'))
    assert load_robot(scene).params.chassis_mass == pytest.approx(7.5)


def test_missing_file(tmp_path):
    with pytest.raises(DdmrError, match="MJCF file not found: .*nope.xml"):
        load_robot(tmp_path / "nope.xml")


def test_malformed_xml(tmp_path):
    with pytest.raises(DdmrError, match="is not MJCF: malformed XML"):
        load_robot(_write(tmp_path, "<mujoco><worldbody></mujoco>"))


def test_not_mjcf(tmp_path):
    with pytest.raises(DdmrError, match="its root element is <robot>, not <mujoco>"):
        load_robot(_write(tmp_path, "<robot name='urdf'/>"))


def test_mjcf_that_does_not_compile(tmp_path):
    with pytest.raises(DdmrError, match="does not compile"):
        load_robot(_write(tmp_path, "<mujoco><worldbody><geom type='sphere'/></worldbody></mujoco>"))


def test_missing_wheel_joint():
    with pytest.raises(
        DdmrError,
        match=r"robot has no joint named 'front_wheel'; pass --wheels RIGHT_JOINT,LEFT_JOINT \(hinge joints: right_wheel, left_wheel\)",
    ):
        load_robot(wheels=("front_wheel", "left_wheel"))


def test_missing_wheel_actuator_is_added_and_said(edited_scene):
    path = edited_scene(lambda spec: spec.delete(spec.actuator("left_wheel")))
    robot = load_robot(path)
    assert robot.changes == ("added motor 'left_wheel_torque' (N m at the wheel) on wheel joint 'left_wheel'",)
    assert robot.model.actuator(robot.left.actuator_id).name == "left_wheel_torque"


def test_robot_without_free_base(edited_scene):
    path = edited_scene(lambda spec: (spec.delete(spec.joint("base")), spec.delete(spec.key("home"))))
    with pytest.raises(DdmrError, match="robot has no free base"):
        load_robot(path)


def test_models_folder_has_robot_and_readme():
    for name, scene in shipped_robots().items():
        assert (scene.parent / f"{name}.xml").is_file() and (scene.parent / "README.md").is_file(), name
    assert (models_dir() / "README.md").is_file()


def test_mujoco_batch_equals_single_runs():
    """A batch of N robots gives, robot by robot, exactly the numbers of N single runs."""
    robot = load_robot()
    rng = np.random.default_rng(2)
    poses, speeds = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], (4, 3)), rng.uniform(-10, 10, (4, 2))
    torques = rng.uniform(-0.5, 0.5, (50, 4, 2))
    batch = MujocoPlant(robot, batch_size=4)
    batch.reset(poses, speeds)
    for torque in torques:
        batch.step(torque, 0.1 * torque)
    for i in range(4):
        single = MujocoPlant(robot)
        single.reset(poses[i], speeds[i])
        for torque in torques:
            single.step(torque[i], 0.1 * torque[i])
        np.testing.assert_array_equal(single.pose[0], batch.pose[i])
        np.testing.assert_array_equal(single.wheel_speeds[0], batch.wheel_speeds[i])
        np.testing.assert_array_equal(single.snapshot()[0], batch.snapshot()[i])


def test_the_remembered_compile_is_keyed_by_every_file_it_reads(tmp_path):
    """An asset named in the main file is looked for in an asset folder an included file sets; a
    cube texture's six files and a file attached as a model count too."""
    import xml.etree.ElementTree as ElementTree

    from ddmr_mj.mj.loading import _file_stamps

    (tmp_path / "meshes").mkdir()
    for name in ("meshes/wheel.obj", "meshes/right.png", "sub.xml", "inner.xml"):
        (tmp_path / name).write_text("<mujoco/>" if name.endswith(".xml") else "v 0 0 0\n")
    (tmp_path / "sub.xml").write_text('<mujoco><include file="inner.xml"/></mujoco>')
    (tmp_path / "robot.xml").write_text('<mujoco><compiler meshdir="meshes" texturedir="meshes"/></mujoco>')
    main = tmp_path / "scene.xml"
    main.write_text(
        '<mujoco><include file="robot.xml"/><asset><mesh file="wheel.obj"/>'
        '<texture type="cube" fileright="right.png"/><model name="s" file="sub.xml"/></asset></mujoco>'
    )
    stamped = {pathlib.Path(name).name for name, _, _ in _file_stamps(main, ElementTree.parse(main).getroot())}
    assert stamped == {"scene.xml", "robot.xml", "sub.xml", "inner.xml", "wheel.obj", "right.png"}
