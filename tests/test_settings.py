"""Every ModelSettings field reaches what it claims to set, checked where MuJoCo uses it: data.contact and model.opt."""

import dataclasses

import mujoco
import numpy as np
import pytest

from ddmr_mj.core.motor import DCMotor
from ddmr_mj.mj.analysis import settled, wheel_contacts
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.mj.settings import ModelSettings


def _contacts(robot):
    """(wheel contacts, castor contacts) of the robot at rest, as MuJoCo resolved them."""
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.home_qpos
    mujoco.mj_forward(robot.model, data)
    wheel_geoms = {g for w in robot.wheels for g in w.collision_geoms}
    castor = robot.model.geom("castor").id
    contacts = list(data.contact[: data.ncon])
    wheels = [c for c in contacts if c.geom1 in wheel_geoms or c.geom2 in wheel_geoms]
    castors = [c for c in contacts if castor in (c.geom1, c.geom2)]
    assert len(wheels) >= 2 and castors
    return wheels, castors


def _check_wheel_friction(robot):
    wheels, _ = _contacts(robot)
    assert all(c.friction[0] == 0.5 for c in wheels)  # the floor's is 1: without priority MuJoCo would take 1


def _check_castor_friction(robot):
    _, castors = _contacts(robot)
    assert all(c.friction[0] == 0.5 and c.dim == 3 for c in castors)


def _check_solref(robot):
    for contact in sum(_contacts(robot), []):
        np.testing.assert_allclose(contact.solref, [0.004, 1.0])  # without priority: the mean with the floor's 0.02


def _check_solimp(robot):
    for contact in sum(_contacts(robot), []):
        np.testing.assert_allclose(contact.solimp[:3], [0.9, 0.95, 0.002])


def _check_cylinder(robot):
    for wheel in robot.wheels:
        (geom,) = wheel.collision_geoms
        assert robot.model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(robot.model.geom_size[geom, :2], [0.05, 0.02])
    assert robot.params.wheel_radius == pytest.approx(0.05)  # the radius is kept
    assert len(_contacts(robot)[0]) >= 2


def _check_imu_sensors(robot):
    """The encoders read the wheel joints' angles, the gyro the chassis's angular velocity in its own
    frame: on a base turned and tilted, the world-frame rate seen in the chassis's axes."""
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.home_qpos
    data.qpos[robot.model.jnt_qposadr[robot.right.joint_id]] = 0.7
    turned = np.array([np.cos(0.6), 0.2, 0.1, np.sin(0.6)])
    data.qpos[robot.base_qpos_address + 3 : robot.base_qpos_address + 7] = turned / np.linalg.norm(turned)
    data.qvel[robot.base_dof_address + 3 : robot.base_dof_address + 6] = [0.1, -0.2, 0.5]  # a free joint's: body frame
    mujoco.mj_forward(robot.model, data)
    assert data.sensor("ddmr_right_wheel_angle").data[0] == 0.7
    rotation = data.xmat[robot.base_body_id].reshape(3, 3)
    world = data.cvel[robot.base_body_id][:3]  # the body's angular velocity in the world frame
    np.testing.assert_allclose(data.sensor("ddmr_imu_gyro").data, rotation.T @ world, atol=1e-12)
    np.testing.assert_allclose(data.sensor("ddmr_imu_gyro").data, [0.1, -0.2, 0.5], atol=1e-12)
    assert np.abs(rotation - np.eye(3)).max() > 0.5  # the check above tells the frames apart


def _check_sphere(robot):
    for wheel in robot.wheels:
        assert robot.model.geom_type[wheel.collision_geoms[0]] == mujoco.mjtGeom.mjGEOM_SPHERE


def _check_contact_sensors(robot):
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.home_qpos
    for _ in range(300):  # settle onto the floor
        mujoco.mj_step(robot.model, data)
    mujoco.mj_forward(robot.model, data)
    touch = [data.sensor(f"ddmr_{side}_wheel_touch").data[0] for side in ("right", "left")]
    contacts = wheel_contacts(robot, data)
    np.testing.assert_allclose(touch, [c.normal_force for c in contacts], rtol=1e-9)
    assert min(touch) > 0
    data.qvel[robot.right.dof] = 2.0  # spin the right wheel in place: its body turns about the axle
    mujoco.mj_forward(robot.model, data)
    spin = data.sensor("ddmr_right_wheel_angvel").data  # world frame
    assert abs(np.linalg.norm(spin) - 2.0) < 1e-9
    centre = data.sensor("ddmr_right_wheel_linvel").data  # the axle's centre does not move
    assert np.linalg.norm(centre) < 1e-9


CASES = {
    "wheel_shape": (ModelSettings(wheel_shape="sphere"), _check_sphere),
    "wheel_half_width": (ModelSettings(wheel_shape="cylinder", wheel_half_width=0.02), _check_cylinder),
    "wheel_friction": (ModelSettings(wheel_friction=0.5), _check_wheel_friction),
    "castor_friction": (ModelSettings(castor_friction=0.5), _check_castor_friction),
    "solref": (ModelSettings(solref=(0.004, 1.0)), _check_solref),
    "solimp": (ModelSettings(solimp=(0.9, 0.95, 0.002)), _check_solimp),
    "noslip_iterations": (ModelSettings(noslip_iterations=4), lambda r: r.model.opt.noslip_iterations == 4),
    "timestep": (ModelSettings(timestep=0.0005), lambda r: r.model.opt.timestep == 0.0005),
    "integrator": (ModelSettings(integrator="rk4"), lambda r: r.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4),
    "torque_limit": (
        ModelSettings(torque_limit=1.5),
        lambda r: np.allclose(r.model.actuator_ctrlrange, 1.5 * np.array([-1, 1])),
    ),
    "warmstart": (
        ModelSettings(warmstart=False),
        lambda r: r.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART,
    ),
    "contact_sensors": (ModelSettings(contact_sensors=True), _check_contact_sensors),
    "imu_sensors": (ModelSettings(imu_sensors=True), _check_imu_sensors),
    "dc_motor": (
        ModelSettings(dc_motor=DCMotor.from_nominal(12.0, 1.4, 6.0, gear=3.0, supply_voltage=10.0)),
        lambda r: (
            np.all(r.model.actuator_gaintype == mujoco.mjtGain.mjGAIN_DCMOTOR)
            and np.allclose(np.abs(r.model.actuator_gear[:, 0]), 3.0)
            and np.allclose(r.model.actuator_ctrlrange, 10.0 * np.array([-1, 1]))
        ),
    ),
}


def test_every_field_has_a_case():
    assert set(CASES) == {f.name for f in dataclasses.fields(ModelSettings)}


@pytest.mark.parametrize("field", sorted(CASES))
def test_setting_reaches_the_model_and_the_contacts(field):
    settings, check = CASES[field]
    result = check(load_robot(settings=settings))
    assert result is None or result


def test_shipped_contacts_are_the_geoms_own():
    robot = load_robot()
    for contact in wheel_contacts(robot, settled(robot)):
        np.testing.assert_allclose(contact.solref, robot.model.geom_solref[robot.right.collision_geoms[0]])
        np.testing.assert_allclose(contact.solimp, robot.model.geom_solimp[robot.right.collision_geoms[0]])
        assert contact.normal_force > 0


def test_a_robot_without_priorities_gets_them_and_is_told(edited_scene):
    def edit(spec):
        for geom in spec.geoms:
            geom.priority = 0

    robot = load_robot(edited_scene(edit), settings=ModelSettings(wheel_friction=0.5))
    assert any("set contact priority 1 on geom 'right_wheel'" in change for change in robot.changes)
    assert any("geom 'castor'" in change for change in robot.changes)
    _check_wheel_friction(robot)
