"""Overrides of an MJCF robot's physics settings, applied through ``mujoco.MjSpec`` before compiling.

Wheel and castor contact settings only take effect if they reach the contact: MuJoCo mixes the
parameters of two geoms in contact unless their ``priority`` differs (friction takes the larger,
``solref``/``solimp`` a ``solmix``-weighted mean). :func:`raise_contact_priority` therefore gives
every wheel and castor collision geom a priority above the floor's, so that their own friction,
``solref`` and ``solimp`` are the contact's; ``tests/test_settings.py`` checks each field of
:class:`ModelSettings` through ``data.contact``.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.plant import check_timestep
from ddmr_mj.core.registry import Registry

INTEGRATORS = Registry(
    "integrator",
    {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    },
)
WHEEL_SHAPES = Registry(
    "wheel shape", {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
)
_UP = np.array([0.0, 0.0, 1.0])


@dataclasses.dataclass(frozen=True)
class ModelSettings:
    """Overrides of the MJCF's physics settings; ``None`` keeps the file's value.

    Attributes:
        wheel_shape: wheel collision primitive, ``"sphere"`` (point contact) or ``"cylinder"``.
        wheel_half_width: half the tyre width of a cylinder wheel [m].
        wheel_friction: tyre-floor sliding friction coefficient [-].
        castor_friction: castor sliding friction [-]; a positive value gives the castor condim 3.
        solref: contact reference of wheels and castor: (timeconst [s], dampratio [-]), or MuJoCo's
            direct form (-stiffness [1/s^2], -damping [1/s]).
        solimp: contact impedance (dmin, dmax, width [m]) of wheels and castor.
        noslip_iterations: MuJoCo's post-solve no-slip iterations.
        timestep: physics step [s].
        integrator: ``"euler"``, ``"implicit"``, ``"implicitfast"`` or ``"rk4"``.
        torque_limit: wheel actuator limit [N m] (``ctrlrange`` and ``forcerange``); ``inf`` lifts it.
        warmstart: ``False`` disables the constraint solver's warm start (``mjDSBL_WARMSTART``), as
            the batched plant needs (:mod:`ddmr_mj.mj.batch`).
        contact_sensors: add per-wheel sensors of the wheel body's velocity and of the floor's
            normal force (:data:`CONTACT_SENSORS`), which the batched plant reads for slip and grip.
        imu_sensors: add the robot's own sensors (:data:`IMU_SENSORS`): a ``jointpos`` on each wheel
            joint (its encoder) and a ``gyro`` at a site on the chassis (the base body's frame).
        dc_motor: drive each wheel with MuJoCo's ``dcmotor`` actuator of this motor
            (:class:`~ddmr_mj.core.motor.DCMotor`) in place of its torque motor: the plants' input
            is then the motor voltage [V].
    """

    wheel_shape: str | None = None
    wheel_half_width: float = 0.015
    wheel_friction: float | None = None
    castor_friction: float | None = None
    solref: tuple[float, float] | None = None
    solimp: tuple[float, float, float] | None = None
    noslip_iterations: int | None = None
    timestep: float | None = None
    integrator: str | None = None
    torque_limit: float | None = None
    warmstart: bool | None = None
    contact_sensors: bool = False
    imu_sensors: bool = False
    dc_motor: DCMotor | None = None

    def __post_init__(self):
        if self.wheel_shape is not None:
            WHEEL_SHAPES.check(self.wheel_shape)
        if self.integrator is not None:
            INTEGRATORS.check(self.integrator)
        if self.timestep is not None:
            check_timestep(self.timestep)
        for name in ("wheel_half_width", "wheel_friction", "torque_limit"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise DdmrError(f"{name} must be positive, got {value}")
        if self.castor_friction is not None and self.castor_friction < 0:
            raise DdmrError(f"castor_friction must be non-negative, got {self.castor_friction}")
        if self.noslip_iterations is not None and self.noslip_iterations < 0:
            raise DdmrError(f"noslip_iterations must be non-negative, got {self.noslip_iterations}")
        if self.dc_motor is not None and not isinstance(self.dc_motor, DCMotor):
            raise DdmrError(f"dc_motor takes a DCMotor, got {self.dc_motor!r}")
        if self.dc_motor is not None and self.torque_limit is not None:
            raise DdmrError("a DC motor sets its own torque limit (its supply and saturation): drop torque_limit")


def apply_settings(spec: mujoco.MjSpec, settings: ModelSettings, wheels: tuple[str, str]) -> None:
    """Write ``settings`` into ``spec``: solver options, wheel and castor contacts, torque limits."""
    option = spec.option
    if settings.timestep is not None:
        option.timestep = settings.timestep
    if settings.integrator is not None:
        option.integrator = INTEGRATORS[settings.integrator]
    if settings.noslip_iterations is not None:
        option.noslip_iterations = settings.noslip_iterations
    wheel_geoms, castor_geoms = spec_contact_geoms(spec, wheels)
    for geom in wheel_geoms:
        if settings.wheel_shape is not None:
            _reshape_wheel(spec, geom, settings, wheels)
        if settings.wheel_friction is not None:
            geom.friction = [settings.wheel_friction, geom.friction[1], geom.friction[2]]
    for geom in wheel_geoms + castor_geoms:
        if settings.solref is not None:
            geom.solref = list(settings.solref)
        if settings.solimp is not None:
            geom.solimp = list(settings.solimp) + [0.5, 2][: 5 - len(settings.solimp)]
    if settings.castor_friction is not None:
        for geom in castor_geoms:
            geom.friction = [settings.castor_friction, 0.005, 0.0001]
            geom.condim = 3 if settings.castor_friction > 0 else 1
    if settings.warmstart is not None:
        flag = mujoco.mjtDisableBit.mjDSBL_WARMSTART.value
        option.disableflags = (option.disableflags | flag) if not settings.warmstart else (option.disableflags & ~flag)
    if settings.contact_sensors:
        _add_contact_sensors(spec, wheels, wheel_geoms)
    if settings.imu_sensors:
        _add_imu_sensors(spec, wheels)
    if settings.torque_limit is not None:
        for name in wheels:
            actuator = next((a for a in spec.actuators if a.target == name), None)
            if actuator is not None:
                _limit_actuator(actuator, settings.torque_limit)
    if settings.dc_motor is not None:
        for name in wheels:
            actuator = next((a for a in spec.actuators if a.target == name), None)
            if actuator is not None:
                _make_dc_motor(actuator, settings.dc_motor)


def _make_dc_motor(actuator, motor: DCMotor) -> None:
    """Turn a wheel's torque motor into MuJoCo's quasi-static ``dcmotor`` of ``motor`` (its input:
    volts, within the supply as ``ctrlrange``; its saturation, at the shaft, as ``saturation``)."""
    saturation = [motor.torque_saturation, 0.0, 0.0] if math.isfinite(motor.torque_saturation) else [0.0, 0.0, 0.0]
    actuator.set_to_dcmotor(
        motorconst=[motor.motor_constant, motor.motor_constant], resistance=motor.resistance, saturation=saturation
    )
    sign = 1.0 if actuator.gear[0] >= 0 else -1.0  # a motor on a hinge turned the other way keeps its sense
    actuator.gear = [sign * motor.gear, 0, 0, 0, 0, 0]
    if not math.isfinite(motor.torque_saturation):
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    if math.isfinite(motor.supply_voltage):
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [-motor.supply_voltage, motor.supply_voltage]
    else:
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


# Sensor names, per wheel side, that contact_sensors adds (the wheel body's frame velocity in the
# world frame, and the floor's normal force on the tyre).
CONTACT_SENSORS = ("linvel", "angvel", "touch")
SENSOR_SIDES = ("right", "left")


def contact_sensor_name(side: str, kind: str) -> str:
    return f"ddmr_{side}_wheel_{kind}"


def _add_contact_sensors(spec: mujoco.MjSpec, wheels: tuple[str, str], wheel_geoms) -> None:
    """Per wheel: framelinvel and frameangvel of its body frame, and a touch sensor on a site that
    holds the whole tyre (its contacts with anything, the floor in practice)."""
    for side, name in zip(SENSOR_SIDES, wheels):
        joint = spec.joint(name)
        body = joint.parent
        if not body.name:
            body.name = f"ddmr_{side}_wheel_body"
        tyres = [g for g in wheel_geoms if g.parent.name == body.name]
        reach = max(
            (float(np.linalg.norm(g.pos - joint.pos)) + float(np.linalg.norm(g.size[:2])) for g in tyres), default=0.5
        )
        site = body.add_site(
            name=f"ddmr_{side}_wheel_touch_site", pos=list(joint.pos), size=[1.5 * reach, 0, 0], group=5
        )
        site.type = mujoco.mjtGeom.mjGEOM_SPHERE
        for kind, sensor_type in (
            ("linvel", mujoco.mjtSensor.mjSENS_FRAMELINVEL),
            ("angvel", mujoco.mjtSensor.mjSENS_FRAMEANGVEL),
        ):
            spec.add_sensor(
                name=contact_sensor_name(side, kind),
                type=sensor_type,
                objtype=mujoco.mjtObj.mjOBJ_XBODY,
                objname=body.name,
            )
        spec.add_sensor(
            name=contact_sensor_name(side, "touch"),
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site.name,
        )


# The sensors imu_sensors adds: each wheel's encoder (by side) and the chassis's gyro.
IMU_SENSORS = ("ddmr_right_wheel_angle", "ddmr_left_wheel_angle", "ddmr_imu_gyro")


def _add_imu_sensors(spec: mujoco.MjSpec, wheels: tuple[str, str]) -> None:
    """A ``jointpos`` on each wheel joint and a ``gyro`` at a site in the frame of the free-jointed
    body that carries the wheels (a gyro reads the same rate anywhere on a rigid body)."""
    for name, joint in zip(IMU_SENSORS[:2], wheels):
        spec.add_sensor(
            name=name, type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint
        )
    body = spec.joint(wheels[0]).parent
    while body.name != "world" and not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in body.joints):
        body = body.parent
    if body.name == "world":
        raise DdmrError(f"the wheel joint {wheels[0]!r} is on no free-jointed body: there is no chassis for the IMU")
    site = body.add_site(name="ddmr_imu_site", size=[0.005, 0, 0], group=5)
    spec.add_sensor(
        name=IMU_SENSORS[2], type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=site.name
    )


def _reshape_wheel(spec: mujoco.MjSpec, geom, settings: ModelSettings, wheels: tuple[str, str]) -> None:
    radius = _spec_wheel_radius(geom)
    geom.type = WHEEL_SHAPES[settings.wheel_shape]
    if settings.wheel_shape == "cylinder":
        geom.size = [radius, settings.wheel_half_width, 0]
        joint = spec.joint(_joint_name_of_body(spec, geom.parent, wheels))
        geom.quat = _quat_z_to(np.asarray(joint.axis, dtype=float))
    else:
        geom.size = [radius, 0, 0]


def _limit_actuator(actuator, limit: float) -> None:
    """Wheel torque limit [N m] as ``ctrlrange`` and ``forcerange``; ``inf`` lifts both."""
    if np.isinf(limit):
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        return
    # The wheel torque is gear * force and force = gain * ctrl for a motor.
    gear = abs(actuator.gear[0]) or 1.0
    gain = abs(actuator.gainprm[0]) or 1.0
    actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.ctrlrange = [-limit / (gear * gain), limit / (gear * gain)]
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = [-limit / gear, limit / gear]


def _joint_name_of_body(spec: mujoco.MjSpec, body, wheels) -> str:
    for name in wheels:
        joint = spec.joint(name)
        if joint is not None and joint.parent.name == body.name:
            return name
    raise DdmrError(f"wheel geometry of body {body.name!r} belongs to none of the wheels {wheels}")


def _spec_is_collision(geom) -> bool:
    return bool(geom.contype or geom.conaffinity)


def spec_contact_geoms(spec: mujoco.MjSpec, wheels: tuple[str, str]):
    """(wheel collision geoms, other collision geoms of the robot) in the spec."""
    wheel_bodies = set()
    for name in wheels:
        joint = spec.joint(name)
        if joint is None:
            raise DdmrError(f"robot has no joint named {name!r}")
        wheel_bodies.add(joint.parent.name)
    wheel_geoms, castor_geoms = [], []
    for geom in spec.geoms:
        if not _spec_is_collision(geom) or geom.parent.name == "world":
            continue
        (wheel_geoms if geom.parent.name in wheel_bodies else castor_geoms).append(geom)
    return wheel_geoms, castor_geoms


def _spec_wheel_radius(geom) -> float:
    if geom.type in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        return float(geom.size[0])
    raise DdmrError(f"cannot reshape wheel geom {geom.name!r}: only sphere and cylinder wheels have a radius to keep")


def _quat_z_to(axis: np.ndarray) -> list[float]:
    """Unit quaternion (w, x, y, z) that turns +z onto ``axis``."""
    axis = axis / np.linalg.norm(axis)
    half = _UP + axis
    if np.linalg.norm(half) < 1e-9:
        return [0.0, 1.0, 0.0, 0.0]
    half /= np.linalg.norm(half)
    vector = np.cross(_UP, half)
    return [float(_UP @ half), *vector.tolist()]


def raise_contact_priority(spec: mujoco.MjSpec, wheels: tuple[str, str]) -> list[str]:
    """Give the robot's wheel and castor collision geoms a contact priority above every world geom's.

    Returns one sentence per geom whose priority changed (none for the shipped robots, whose
    files set it).
    """
    world_priority = max(
        (g.priority for g in spec.geoms if g.parent.name == "world" and _spec_is_collision(g)), default=0
    )
    changes = []
    wheel_geoms, castor_geoms = spec_contact_geoms(spec, wheels)
    for geom in wheel_geoms + castor_geoms:
        if geom.priority <= world_priority:
            geom.priority = world_priority + 1
            changes.append(
                f"set contact priority {world_priority + 1} on geom {geom.name or '(unnamed)'!r} of body "
                f"{geom.parent.name!r}, so that its friction, solref and solimp are the floor contact's"
            )
    return changes
