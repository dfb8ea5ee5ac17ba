r"""Differential-drive robots built through ``mujoco.MjSpec`` from their physical parameters, and broken ones.

:class:`DiffDriveDesign` holds what the paper's model needs (the masses, inertias and geometry of
Table 1, in :class:`~ddmr_mj.core.params.RobotParams`'s symbols and SI units) and what it leaves
free: how the chassis mass is split between bodies and its inertia frame turned, where the base
frame sits, the castors, the tyre shape, the wheels' body frames and axis signs, how the wheels
are driven (torque motors, velocity or position servos, a Stretch-like tendon drive, nothing)
and every name. :func:`build_spec` makes the MJCF robot, :func:`robot_xml` its text, and
:attr:`DiffDriveDesign.params` the parameters a correct extraction must read back from it.
:func:`broken_robot_xml` makes the same robot with one of the :data:`DEFECTS` that make it no
differential drive (a missing wheel, non-coaxial wheels, a third driven wheel, a fixed base,
zero or negative masses...).

The layout follows the shipped ``models/ddmr/ddmr.xml``: a base body with a free joint, two wheel
bodies with hinge joints, frictionless ``condim 1`` castor spheres, tyres whose ``priority`` is
above the floor's and whose contact is stiff (``solref="-200000 -1000"``). Frames: the *robot
frame* has its origin at the axle midpoint P, x forward, y left, z up; the base body frame holds
P at ``axle_position`` and the robot frame turned by ``layout_yaw`` about its z axis. In the home
pose P stands ``wheel_radius`` above the floor (z = 0), so the tyres and castors touch it.

Pure functions of the design; only :func:`robot_xml` (with ``exact=True``) touches a process-wide
setting of MuJoCo's XML writer, for the duration of the call.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import math
import pathlib
import xml.etree.ElementTree as ElementTree

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import RobotParams

DRIVES = ("motor", "velocity", "position", "tendon", "none")
TYRES = ("sphere", "cylinder")
WHEEL_FRAMES = ("y", "z", "-z")  # which axis of the wheel body frame lies along the robot's +y (left)

# Contact parameters of the shipped robots (models/README.md): stiff, point-contact tyres and
# frictionless castors.
_SOLREF = (-200000.0, -1000.0)
_SOLIMP = (0.95, 0.99, 0.001)
_TYRE_FRICTION = (1.0, 0.005, 0.0001)


@dataclasses.dataclass(frozen=True)
class RobotNames:
    """Names of the generated robot's elements, MuJoCo Menagerie style.

    The wheel joints must be named (:func:`~ddmr_mj.mj.loading.load_robot` finds them by
    ``wheels=(right_wheel, left_wheel)``); an empty body, geom or free-joint name leaves that
    element unnamed, as some robot files do. Names of one kind of element must differ.
    """

    model: str = "ddmr_generated"
    base: str = "base"
    base_joint: str = "base"
    right_wheel: str = "right_wheel"  # hinge joint
    left_wheel: str = "left_wheel"  # hinge joint
    right_body: str = "right_wheel"
    left_body: str = "left_wheel"
    right_tyre: str = "right_wheel"
    left_tyre: str = "left_wheel"
    right_actuator: str = "right_wheel"
    left_actuator: str = "left_wheel"
    payload: str = "payload"
    castor: str = "castor"  # castor geoms are castor, castor_1, ...; their body (if any) castor_mount
    forward_tendon: str = "forward"
    turn_tendon: str = "turn"
    floor: str = "floor"

    @property
    def wheels(self) -> tuple[str, str]:
        """(right, left) wheel joint names, for ``load_robot(wheels=...)``."""
        return self.right_wheel, self.left_wheel

    def __post_init__(self):
        if not self.right_wheel or not self.left_wheel:
            raise DdmrError("generated robot: the wheel joints need names")
        groups = {
            "body": (self.base, self.right_body, self.left_body, self.payload, self.castor + "_mount"),
            "joint": (self.base_joint, self.right_wheel, self.left_wheel),
            "actuator": (self.right_actuator, self.left_actuator, self.forward_tendon, self.turn_tendon),
            "tendon": (self.forward_tendon, self.turn_tendon),
        }
        for kind, names in groups.items():
            named = [n for n in names if n]
            if len(set(named)) != len(named) or "world" in named:
                raise DdmrError(f"generated robot: {kind} names must be distinct and not 'world', got {names}")


@dataclasses.dataclass(frozen=True)
class DiffDriveDesign:
    """A two-wheel differential-drive robot with castors, in SI units.

    The paper's parameters (:attr:`params`):

    Attributes:
        chassis_mass: m_c, everything but the two driven wheels [kg].
        chassis_yaw_inertia: I_c, about the vertical through the chassis COM [kg m^2].
        com_offset: a, the chassis COM ahead of P along the heading [m]; negative behind the axle.
        wheel_mass: m_w, of each driven wheel [kg].
        wheel_axle_inertia: I_w, of each wheel about its axle [kg m^2].
        wheel_diameter_inertia: I_m, of each wheel about a diameter [kg m^2]; I_w <= 2 I_m.
        wheel_radius: R [m].
        half_track: L, half the distance between the wheel centres [m].
        wheel_armature: rotor inertia reflected to each wheel joint (``armature``) [kg m^2].

    What the paper's model leaves free:

    Attributes:
        com_height: the chassis COM above P [m].
        chassis_inertia_ratios: roll and pitch principal moments of each chassis body over its yaw
            principal moment [-]; with 1 they obey the triangle inequality (``|u - v| <= 1 <= u + v``).
        chassis_inertia_quat: orientation (w, x, y, z) of the chassis bodies' principal inertia
            axes in the robot frame; the moments are scaled so that the yaw inertia is I_c.
        payload_fraction: share of m_c [-] in a second body rigidly fixed to the base (a battery,
            a sensor head); 0 for none, 1 for a massless base body.
        payload_offset: the payload's COM from the chassis COM [m], robot frame; the base body's
            COM sits opposite so that the chassis COM stays at (a, 0, com_height).
        wheel_hub_fraction: share of each wheel's mass and inertia [-] in a hub body fixed to
            the wheel; 0 for none.
        castors: (x, y) of each castor's floor contact in the robot frame [m].
        castor_radius: [m].
        castor_body: castors on their own body rigidly fixed to the base, rather than on the base.
        tyre: ``"sphere"`` (point contact, the paper's) or ``"cylinder"`` (a line contact that scrubs).
        tyre_half_width: half the width of a cylinder tyre [m].
        tyre_friction: tyre-floor sliding friction [-].
        contact_priority: ``priority`` of the tyre and castor geoms (the loader raises it above the
            floor's where it is not).
        wheel_frames: (right, left) axis of each wheel body frame along the axle, one of
            :data:`WHEEL_FRAMES`.
        wheel_axis_signs: (right, left) +1 where the hinge axis points left, -1 where it points right.
        wheel_origin_offset: each wheel body's origin from its joint anchor, outward along the
            axle [m]; the joint, the wheel COM and the tyre stay at the anchor.
        wheel_damping: joint damping of each wheel [N m s/rad].
        wheel_frictionloss: joint friction loss of each wheel [N m].
        drives: (right, left), each one of :data:`DRIVES`; ``"tendon"`` on both is a Stretch-like
            drive (a ``forward`` and a ``turn`` tendon, each with a velocity servo).
        motor_gear: gear of a ``"motor"`` drive [-] (joint torque = gear x ctrl).
        motor_ctrl_limit: ``ctrlrange`` +- of a motor [ctrl units]; ``None`` leaves it unlimited.
        servo_gain: kv [N m s/rad] or kp [N m/rad] of a velocity or position servo.
        axle_position: P in the base body frame [m].
        layout_yaw: the robot frame's turn about the base frame's z axis [rad].
        home_yaw: the base body's yaw in the world in the home pose [rad].
        home_wheel_angles: (right, left) wheel joint angles in the ``home`` keyframe [rad].
        keyframe: write a ``home`` keyframe (otherwise ``qpos0`` is the home pose).
        floor: add a floor plane (otherwise the file is a bare robot, as Menagerie's robot files).
        timestep: [s].
        names: :class:`RobotNames`.
    """

    chassis_mass: float = 6.0
    chassis_yaw_inertia: float = 3.0
    com_offset: float = 0.1
    wheel_mass: float = 0.5
    wheel_axle_inertia: float = 0.01875
    wheel_diameter_inertia: float = 0.5
    wheel_radius: float = 0.05
    half_track: float = 0.5
    wheel_armature: float = 0.0
    com_height: float = 0.0
    chassis_inertia_ratios: tuple[float, float] = (0.5, 0.5)
    chassis_inertia_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    payload_fraction: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wheel_hub_fraction: float = 0.0
    castors: tuple[tuple[float, float], ...] = ((0.4, 0.0),)
    castor_radius: float = 0.025
    castor_body: bool = False
    tyre: str = "sphere"
    tyre_half_width: float = 0.015
    tyre_friction: float = 1.0
    contact_priority: int = 1
    wheel_frames: tuple[str, str] = ("y", "y")
    wheel_axis_signs: tuple[int, int] = (1, 1)
    wheel_origin_offset: float = 0.0
    wheel_damping: float = 0.0
    wheel_frictionloss: float = 0.0
    drives: tuple[str, str] = ("motor", "motor")
    motor_gear: float = 1.0
    motor_ctrl_limit: float | None = None
    servo_gain: float = 10.0
    axle_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    layout_yaw: float = 0.0
    home_yaw: float = 0.0
    home_wheel_angles: tuple[float, float] = (0.0, 0.0)
    keyframe: bool = True
    floor: bool = True
    timestep: float = 0.001
    names: RobotNames = RobotNames()

    def __post_init__(self):
        _ = self.params  # RobotParams checks the paper's parameters (one-line DdmrError)
        for drive in self.drives:
            if drive not in DRIVES:
                raise DdmrError(f"generated robot: drive must be one of {DRIVES}, got {drive!r}")
        if ("tendon" in self.drives) and self.drives != ("tendon", "tendon"):
            raise DdmrError("generated robot: a tendon drive couples both wheels: drives=('tendon', 'tendon')")
        if self.tyre not in TYRES:
            raise DdmrError(f"generated robot: tyre must be one of {TYRES}, got {self.tyre!r}")
        for frame in self.wheel_frames:
            if frame not in WHEEL_FRAMES:
                raise DdmrError(f"generated robot: wheel frame must be one of {WHEEL_FRAMES}, got {frame!r}")
        if any(s not in (1, -1) for s in self.wheel_axis_signs):
            raise DdmrError(f"generated robot: wheel axis signs must be +1 or -1, got {self.wheel_axis_signs}")
        if not 0 <= self.payload_fraction <= 1 or not 0 <= self.wheel_hub_fraction < 1:
            raise DdmrError("generated robot: payload_fraction must lie in [0, 1] and wheel_hub_fraction in [0, 1)")
        u, v = self.chassis_inertia_ratios
        if not (u > 0 and v > 0 and abs(u - v) <= 1 <= u + v):
            raise DdmrError(
                f"generated robot: chassis_inertia_ratios {self.chassis_inertia_ratios} break the triangle inequality"
            )
        if not 0 < self.castor_radius <= self.wheel_radius:
            raise DdmrError("generated robot: castor_radius must lie in (0, wheel_radius]")
        if self.payload_fraction not in (0.0, 1.0) and self._payload_yaw_term() >= self.chassis_yaw_inertia:
            raise DdmrError(
                "generated robot: the payload and base COMs lie too far apart for the chassis yaw inertia "
                f"({self._payload_yaw_term():.4g} >= {self.chassis_yaw_inertia:.4g} kg m^2)"
            )

    @property
    def params(self) -> RobotParams:
        """The parameters of the analytic model this robot has by construction."""
        return RobotParams(
            chassis_mass=self.chassis_mass,
            wheel_mass=self.wheel_mass,
            chassis_yaw_inertia=self.chassis_yaw_inertia,
            wheel_axle_inertia=self.wheel_axle_inertia,
            wheel_diameter_inertia=self.wheel_diameter_inertia,
            wheel_radius=self.wheel_radius,
            half_track=self.half_track,
            com_offset=self.com_offset,
            wheel_armature=self.wheel_armature,
        )

    def _payload_yaw_term(self) -> float:
        """Yaw inertia [kg m^2] of the payload and base point masses about the chassis COM."""
        f = self.payload_fraction
        if f in (0.0, 1.0):
            return 0.0
        dx, dy, _ = self.payload_offset
        return self.chassis_mass * f / (1 - f) * (dx * dx + dy * dy)


# --- rotations -----------------------------------------------------------------------------------


def _yaw(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _roll(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _quat(rotation: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat.tolist()


def _matrix(quat) -> np.ndarray:
    quat = np.asarray(quat, dtype=float)
    norm = np.linalg.norm(quat)
    if not norm > 0:
        raise DdmrError(f"generated robot: orientation quaternion {tuple(quat)} is zero")
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, quat / norm)
    return rotation.reshape(3, 3)


def _z_onto(axis: np.ndarray) -> list[float]:
    """Quaternion turning +z onto the unit vector ``axis``."""
    half = np.array([0.0, 0.0, 1.0]) + axis
    if np.linalg.norm(half) < 1e-9:
        return [0.0, 1.0, 0.0, 0.0]
    half /= np.linalg.norm(half)
    return [float(half[2]), *np.cross([0.0, 0.0, 1.0], half).tolist()]


_WHEEL_FRAME_ROTATION = {"y": np.eye(3), "z": _roll(-math.pi / 2), "-z": _roll(math.pi / 2)}


# --- the robot ------------------------------------------------------------------------------------


def build_spec(design: DiffDriveDesign) -> mujoco.MjSpec:
    """The MJCF robot of ``design`` as an uncompiled ``mujoco.MjSpec``."""
    return _Builder(design).build()


def broken_robot_xml(design: DiffDriveDesign, defect: str, *, size: float = 0.1, exact: bool = True) -> str:
    """MJCF text of ``design``'s robot with one of :data:`DEFECTS` (what ``size`` means is in it).

    The robot has no ``home`` keyframe where the defect changes its joints. Defects MuJoCo
    cannot compile (zero or negative masses) are written into the text of the valid robot.
    """
    if defect not in DEFECTS:
        raise DdmrError(f"unknown defect {defect!r}; defects: {', '.join(DEFECTS)}")
    if not size > 0:
        raise DdmrError(f"defect size must be positive, got {size}")
    if defect in _MASS_DEFECTS:
        return _mass_defect(robot_xml(build_spec(design), exact=exact), design, defect, size)
    builder = _Builder(dataclasses.replace(design, keyframe=False), defect=defect, size=size)
    return robot_xml(builder.build(), exact=exact)


def write_robot(design: DiffDriveDesign, path, *, defect: str | None = None, size: float = 0.1, exact: bool = True):
    """Write ``design``'s robot (with ``defect``, if given) to the MJCF file ``path``; returns the path."""
    path = pathlib.Path(path)
    text = (
        robot_xml(build_spec(design), exact=exact)
        if defect is None
        else broken_robot_xml(design, defect, size=size, exact=exact)
    )
    path.write_text(text)
    return path


class _Builder:
    """Adds the design's bodies, joints, geoms, actuators and keyframe to a new MjSpec."""

    def __init__(self, design: DiffDriveDesign, defect: str | None = None, size: float = 0.1):
        self.d, self.defect, self.size = design, defect, size
        self.layout = _yaw(design.layout_yaw)
        self.origin = np.asarray(design.axle_position, dtype=float)

    def in_base(self, point) -> list[float]:
        """Base-frame coordinates of a robot-frame point [m]."""
        return (self.origin + self.layout @ np.asarray(point, dtype=float)).tolist()

    def build(self) -> mujoco.MjSpec:
        d, names = self.d, self.d.names
        spec = mujoco.MjSpec()
        spec.modelname = names.model
        spec.compiler.degree = False
        spec.option.timestep = d.timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10
        if d.floor:
            spec.worldbody.add_geom(name=names.floor, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
        base_height = d.wheel_radius - float(self.origin[2])
        base = spec.worldbody.add_body(name=names.base, pos=[0.0, 0.0, base_height], quat=_quat(_yaw(d.home_yaw)))
        if self.defect == "planar_base":
            for axis, kind in (([1, 0, 0], "slide"), ([0, 1, 0], "slide"), ([0, 0, 1], "hinge")):
                base.add_joint(
                    name=f"{names.base_joint or 'base'}_{kind}_{axis.index(1)}",
                    type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE,
                    axis=axis,
                )
        elif self.defect != "fixed_base":
            base.add_freejoint(name=names.base_joint)
        self.chassis(spec, base)
        self.castors(spec, base)
        for side in ("right",) if self.defect == "missing_wheel" else ("right", "left"):
            parent = base
            if side == "left" and self.defect == "separate_free_bodies":  # a second free body, where the base is
                parent = spec.worldbody.add_body(name=f"{names.left_wheel}_carrier", pos=base.pos, quat=base.quat)
                parent.add_freejoint()
                _inertial(parent, 0.1 * d.chassis_mass, self.in_base([0.0, 0.0, 0.0]), [0.01, 0.01, 0.01])
            self.wheel(spec, parent, side)
        if self.defect == "third_driven_wheel":
            self.third_wheel(spec, base)
        self.drives(spec)
        if d.keyframe:
            self.keyframe(spec)
        return spec

    def chassis(self, spec, base) -> None:
        """The base body's inertial and, where the design has one, the payload body."""
        d = self.d
        com = np.array([d.com_offset, 0.0, d.com_height])
        f = d.payload_fraction
        principal = _matrix(d.chassis_inertia_quat)
        u, v = d.chassis_inertia_ratios
        moments = np.array([u, v, 1.0])
        yaw_per_unit = float(principal[2] @ (moments * principal[2]))  # e_z' Q diag Q' e_z
        frame = _quat(self.layout @ principal)
        spread = d._payload_yaw_term()
        parts = []  # (body, mass, com in the robot frame, yaw inertia about its own COM)
        if f < 1:
            offset = np.zeros(3) if f == 0 else -f / (1 - f) * np.asarray(d.payload_offset, dtype=float)
            parts.append((base, (1 - f) * d.chassis_mass, com + offset, (1 - f) * (d.chassis_yaw_inertia - spread)))
        else:  # massless base body: it carries no inertial at all
            _inertial(base, 0.0, self.in_base(com), [0.0, 0.0, 0.0])
        if f > 0:
            offset = np.asarray(d.payload_offset, dtype=float) if f < 1 else np.zeros(3)
            payload = base.add_body(name=d.names.payload, pos=self.in_base(com + offset), quat=_quat(self.layout))
            parts.append((payload, f * d.chassis_mass, None, f * (d.chassis_yaw_inertia - spread)))
            _visual(
                payload, mujoco.mjtGeom.mjGEOM_BOX, [0.3 * d.half_track] * 3, [0.0, 0.0, 0.0], rgba=[0.8, 0.5, 0.1, 1]
            )
        for body, mass, at, yaw in parts:
            position = self.in_base(at) if at is not None else [0.0, 0.0, 0.0]
            rotation = frame if at is not None else _quat(principal)
            _inertial(body, mass, position, (moments * yaw / yaw_per_unit).tolist(), quat=rotation)
        _visual(
            base,
            mujoco.mjtGeom.mjGEOM_BOX,
            [0.6 * d.half_track, 0.8 * d.half_track, 0.2 * d.wheel_radius],
            self.in_base([0.0, 0.0, 0.5 * d.wheel_radius]),
            quat=_quat(self.layout),
            rgba=[0.25, 0.35, 0.55, 1],
        )

    def castors(self, spec, base) -> None:
        d = self.d
        parent, frame = base, self.in_base
        if d.castor_body:
            parent = base.add_body(
                name=d.names.castor + "_mount" if d.names.castor else "", pos=self.in_base([0, 0, 0])
            )
            parent.quat = _quat(self.layout)
            frame = lambda point: list(point)  # noqa: E731
        for index, (x, y) in enumerate(d.castors):
            name = d.names.castor and (d.names.castor if index == 0 else f"{d.names.castor}_{index}")
            geom = parent.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[d.castor_radius, 0, 0],
                pos=frame([x, y, -d.wheel_radius + d.castor_radius]),
            )
            _contact(geom, d, condim=1, friction=(0.0, 0.0, 0.0))
            geom.density = 0.0

    def wheel(self, spec, parent, side: str) -> mujoco.MjsJoint:
        """One wheel body with its hinge, inertial, tyre and visual; returns its joint."""
        d, names = self.d, self.d.names
        index = 0 if side == "right" else 1
        lateral = -1.0 if side == "right" else 1.0
        anchor = np.array([0.0, lateral * d.half_track, 0.0])  # robot frame
        axis = np.array([0.0, float(d.wheel_axis_signs[index]), 0.0])
        if self.defect == "tilted_axle":  # both axes along the line to the raised left wheel
            axis = float(d.wheel_axis_signs[index]) * np.array([0.0, 2.0, self.size]) / math.hypot(2.0, self.size)
        if side == "left":
            anchor, axis = self.left_defect(anchor, axis)
        origin = anchor + np.array([0.0, lateral * d.wheel_origin_offset, 0.0])
        frame = _WHEEL_FRAME_ROTATION[d.wheel_frames[index]]
        local = lambda vector: (frame.T @ vector).tolist()  # robot-frame vector -> wheel body frame  # noqa: E731
        position, rotation = self.in_base(origin), self.layout @ frame
        if side == "left" and self.defect == "suspended_wheel":
            parent = parent.add_body(name=f"{names.left_wheel}_suspension", pos=position, quat=_quat(rotation))
            parent.add_joint(
                name=f"{names.left_wheel}_suspension", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=local([0, 0, 1])
            )
            _inertial(parent, 0.1 * d.wheel_mass, [0.0, 0.0, 0.0], [1e-4, 1e-4, 1e-4])
            position, rotation = [0.0, 0.0, 0.0], np.eye(3)
        body = parent.add_body(name=getattr(names, f"{side}_body"), pos=position, quat=_quat(rotation))
        if side == "left" and self.defect == "wheel_with_two_joints":
            body.add_joint(name=f"{names.left_wheel}_steer", type=mujoco.mjtJoint.mjJNT_HINGE, axis=local([0, 0, 1]))
        joint_at = local(anchor - origin)
        joint = body.add_joint(
            name=getattr(names, f"{side}_wheel"),
            type=mujoco.mjtJoint.mjJNT_SLIDE
            if (side == "left" and self.defect == "wheel_not_hinge")
            else mujoco.mjtJoint.mjJNT_HINGE,
            axis=local(axis),
            pos=joint_at,
            armature=d.wheel_armature,
            damping=d.wheel_damping,
            frictionloss=d.wheel_frictionloss,
        )
        tensor = frame.T @ np.diag([d.wheel_diameter_inertia, d.wheel_axle_inertia, d.wheel_diameter_inertia]) @ frame
        moments = np.diag(tensor).copy()
        hub = d.wheel_hub_fraction
        _inertial(body, (1 - hub) * d.wheel_mass, joint_at, ((1 - hub) * moments).tolist())
        if hub > 0:
            hub_body = body.add_body(name=body.name and f"{body.name}_hub", pos=joint_at)
            _inertial(hub_body, hub * d.wheel_mass, [0.0, 0.0, 0.0], (hub * moments).tolist())
        axle = np.asarray(local([0.0, 1.0, 0.0]))
        tyre = body.add_geom(name=getattr(names, f"{side}_tyre"), pos=joint_at)
        if d.tyre == "sphere":
            tyre.type, tyre.size = mujoco.mjtGeom.mjGEOM_SPHERE, [d.wheel_radius, 0, 0]
        else:
            tyre.type, tyre.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [d.wheel_radius, d.tyre_half_width, 0]
            tyre.quat = _z_onto(axle)
        _contact(tyre, d, condim=3, friction=(d.tyre_friction, *_TYRE_FRICTION[1:]))
        tyre.density = 0.0
        if side == "left" and self.defect == "wheel_without_collision":
            tyre.contype, tyre.conaffinity = 0, 0
        _visual(
            body,
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            [d.wheel_radius, 0.3 * d.wheel_radius, 0],
            joint_at,
            quat=_z_onto(axle),
            rgba=[0.1, 0.1, 0.1, 1],
        )
        return joint

    def left_defect(self, anchor, axis):
        """The left wheel's anchor and axis (robot frame) under a geometric defect."""
        d, size = self.d, self.size
        if self.defect == "non_coaxial_axes":  # axis turned by `size` rad about the heading
            axis = _roll(size) @ axis
        elif self.defect == "non_coaxial_offset":  # wheel `size` x L ahead of the axle
            anchor = anchor + np.array([size * d.half_track, 0.0, 0.0])
        elif self.defect == "tilted_axle":  # wheel raised by `size` x L
            anchor = anchor + np.array([0.0, 0.0, size * d.half_track])
        elif self.defect == "coincident_wheels":
            anchor = np.array([0.0, -d.half_track, 0.0])
        return anchor, axis

    def third_wheel(self, spec, base) -> None:
        """A third hinge wheel on the floor, with its own motor, at the first castor's place."""
        d = self.d
        x, y = d.castors[0] if d.castors else (d.half_track, 0.0)
        body = base.add_body(
            name=f"{d.names.right_wheel}_third", pos=self.in_base([x, y, 0.0]), quat=_quat(self.layout)
        )
        name = f"{d.names.right_wheel}_third"
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        _inertial(
            body,
            d.wheel_mass,
            [0.0, 0.0, 0.0],
            [d.wheel_diameter_inertia, d.wheel_axle_inertia, d.wheel_diameter_inertia],
        )
        tyre = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[d.wheel_radius, 0, 0])
        _contact(tyre, d, condim=3, friction=_TYRE_FRICTION)
        motor = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.set_to_motor()

    def drives(self, spec) -> None:
        d, names = self.d, self.d.names
        sides = ("right",) if self.defect == "missing_wheel" else ("right", "left")
        if d.drives == ("tendon", "tendon"):
            for tendon_name, left in ((names.forward_tendon, 1.0), (names.turn_tendon, -1.0)):
                if self.defect == "missing_wheel":
                    break
                tendon = spec.add_tendon(name=tendon_name)
                tendon.wrap_joint(names.right_wheel, 1.0)
                tendon.wrap_joint(names.left_wheel, left)
                actuator = spec.add_actuator(name=tendon_name, target=tendon_name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
                actuator.set_to_velocity(kv=d.servo_gain)
        else:
            for side in sides:
                drive = d.drives[0 if side == "right" else 1]
                if drive == "none":
                    continue
                joint = getattr(names, f"{side}_wheel")
                actuator = spec.add_actuator(
                    name=getattr(names, f"{side}_actuator"), target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT
                )
                if drive == "motor":
                    actuator.set_to_motor()
                    actuator.gear = [d.motor_gear, 0, 0, 0, 0, 0]
                    if d.motor_ctrl_limit is not None:
                        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                        actuator.ctrlrange = [-d.motor_ctrl_limit, d.motor_ctrl_limit]
                elif drive == "velocity":
                    actuator.set_to_velocity(kv=d.servo_gain)
                else:
                    actuator.set_to_position(kp=d.servo_gain)
        if self.defect == "two_motors":
            for index in (1, 2):
                spare = spec.add_actuator(
                    name=f"{names.left_wheel}_spare_motor_{index}",
                    target=names.left_wheel,
                    trntype=mujoco.mjtTrn.mjTRN_JOINT,
                )
                spare.set_to_motor()

    def keyframe(self, spec) -> None:
        """The ``home`` keyframe: qpos0 with the wheel angles, servos holding them."""
        d = self.d
        model = spec.compile()
        qpos = model.qpos0.copy()
        ctrl = np.zeros(model.nu)
        for side, angle in zip(("right", "left"), d.home_wheel_angles):
            joint = model.joint(getattr(d.names, f"{side}_wheel"))
            qpos[joint.qposadr[0]] = angle
            for actuator in range(model.nu):
                if (
                    model.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_JOINT
                    and model.actuator_trnid[actuator, 0] == joint.id
                    and model.actuator_biastype[actuator] == mujoco.mjtBias.mjBIAS_AFFINE
                    and model.actuator_biasprm[actuator, 1] != 0
                ):
                    ctrl[actuator] = angle  # a position servo holds the home angle
        spec.add_key(name="home", qpos=qpos.tolist(), ctrl=ctrl.tolist())


def _inertial(body, mass: float, position, moments, quat=None) -> None:
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = list(position)
    body.inertia = [float(m) for m in moments]
    if quat is not None:
        body.iquat = list(quat)


def _contact(geom, design: DiffDriveDesign, *, condim: int, friction) -> None:
    geom.condim = condim
    geom.friction = list(friction)
    geom.priority = design.contact_priority
    geom.solref = list(_SOLREF)
    geom.solimp = [*_SOLIMP, 0.5, 2.0]
    geom.group = 3


def _visual(body, kind, size, position, *, quat=None, rgba=(0.5, 0.5, 0.5, 1)) -> None:
    geom = body.add_geom(type=kind, size=list(size), pos=list(position), rgba=list(rgba), group=2)
    geom.contype, geom.conaffinity, geom.density = 0, 0, 0.0
    if quat is not None:
        geom.quat = list(quat)


# --- broken robots --------------------------------------------------------------------------------

DEFECTS: dict[str, str] = {
    "missing_wheel": "the left wheel joint is named differently (the loader is told the design's name)",
    "wheel_not_hinge": "the left wheel turns on a slide joint",
    "non_coaxial_axes": "the left hinge axis is turned by `size` rad about the heading",
    "non_coaxial_offset": "the left wheel sits `size` x L ahead of the right one",
    "tilted_axle": "the left wheel sits `size` x L above the right one (the axle is not horizontal)",
    "coincident_wheels": "both wheel hinges sit at the same point",
    "third_driven_wheel": "a third motor-driven wheel touches the floor at the first castor",
    "fixed_base": "the base has no joint: it is welded to the world",
    "planar_base": "the base moves on slide-slide-hinge joints instead of a free joint",
    "separate_free_bodies": "the left wheel hangs from a free body of its own",
    "wheel_without_collision": "the left tyre does not collide",
    "suspended_wheel": "the left wheel hangs from a slide joint (a suspension)",
    "wheel_with_two_joints": "the left wheel body also steers about the vertical",
    "two_motors": "the left wheel has two motors",
    "massless_chassis": "the chassis bodies have zero mass and inertia",
    "negative_chassis_mass": "the base body's mass is -`size` x m_c",
    "massless_wheel": "the left wheel (and hub) has zero mass and inertia",
    "negative_wheel_mass": "the left wheel body's mass is -`size` x m_w",
    "zero_wheel_inertia": "the left wheel body has mass but zero inertia",
    "negative_payload_mass": "a payload body fixed to the base has mass -`size` x m_c",
    "negative_hub_mass": "a hub body fixed to the left wheel has mass -`size` x m_w",
}
_MASS_DEFECTS = {name for name in DEFECTS if "mass" in name or "inertia" in name}


def _mass_defect(text: str, design: DiffDriveDesign, defect: str, size: float) -> str:
    """Write a mass defect into the MJCF text of the valid robot (MuJoCo would not compile the spec)."""
    root = ElementTree.fromstring(text)
    bodies = list(root.iter("body"))
    base = next(b for b in bodies if b.find("freejoint") is not None or _joint_types(b) & {"free"})
    left = next(b for b in bodies if any(j.get("name") == design.names.left_wheel for j in b.findall("joint")))
    wheel_bodies = {id(b) for b in bodies if any(j.get("name") in design.names.wheels for j in b.findall("joint"))}
    if defect == "massless_chassis":
        for body in [base] + [b for b in base.findall("body") if id(b) not in wheel_bodies]:
            _set_inertial(body, 0.0, [0.0, 0.0, 0.0])
    elif defect == "negative_chassis_mass":
        _set_inertial(base, -size * design.chassis_mass)
    elif defect == "massless_wheel":
        for body in [left, *left.findall("body")]:
            _set_inertial(body, 0.0, [0.0, 0.0, 0.0])
    elif defect == "negative_wheel_mass":
        _set_inertial(left, -size * design.wheel_mass)
    elif defect == "zero_wheel_inertia":
        for body in [left, *left.findall("body")]:
            _set_inertial(body, None, [0.0, 0.0, 0.0])
    elif defect == "negative_payload_mass":
        payload = ElementTree.SubElement(base, "body", {"name": f"{design.names.payload}_negative"})
        ElementTree.SubElement(
            payload,
            "inertial",
            {"pos": "0 0 0", "mass": repr(-size * design.chassis_mass), "diaginertia": "0.01 0.01 0.01"},
        )
    elif defect == "negative_hub_mass":
        hub = ElementTree.SubElement(left, "body", {"name": f"{design.names.left_wheel}_negative_hub"})
        ElementTree.SubElement(
            hub, "inertial", {"pos": "0 0 0", "mass": repr(-size * design.wheel_mass), "diaginertia": "1e-4 1e-4 1e-4"}
        )
    return ElementTree.tostring(root, encoding="unicode")


def _joint_types(body) -> set[str]:
    return {j.get("type", "hinge") for j in body.findall("joint")}


def _set_inertial(body, mass: float | None, moments=None) -> None:
    inertial = body.find("inertial")
    if inertial is None:
        inertial = ElementTree.SubElement(body, "inertial", {"pos": "0 0 0", "mass": "0", "diaginertia": "0 0 0"})
    if mass is not None:
        inertial.set("mass", repr(float(mass)))
    if moments is not None:
        inertial.attrib.pop("fullinertia", None)
        inertial.set("diaginertia", " ".join(repr(float(m)) for m in moments))


# --- writing --------------------------------------------------------------------------------------


def _precision_hook():
    """MuJoCo's (private) setter and getter of its XML writer's precision, or None where not exported."""
    try:
        library = next(pathlib.Path(mujoco.__file__).parent.glob("libmujoco.so*"), None) or next(
            pathlib.Path(mujoco.__file__).parent.glob("*mujoco*.dylib"), None
        )
        handle = ctypes.CDLL(str(library)) if library is not None else ctypes.CDLL(None)
        setter, getter = handle._mjPRIVATE__set_xml_precision, handle._mjPRIVATE__get_xml_precision
    except (OSError, AttributeError, TypeError):
        return None
    setter.argtypes, setter.restype, getter.restype = [ctypes.c_int], None, ctypes.c_int
    return setter, getter


_HOOK = _precision_hook()
EXACT_XML: bool = _HOOK is not None
"""Whether :func:`robot_xml` can write numbers exactly on this MuJoCo build."""


@contextlib.contextmanager
def _exact_numbers():
    if _HOOK is None:
        yield
        return
    setter, getter = _HOOK
    previous = getter()
    setter(0)  # shortest text that reads back as the same double (MuJoCo's ExactFloatPrecision)
    try:
        yield
    finally:
        setter(previous)


def robot_xml(spec: mujoco.MjSpec, *, exact: bool = True) -> str:
    """MJCF text of ``spec`` (MuJoCo compiles it to write it).

    MuJoCo's writer prints 6 significant digits, so a robot read back from its text differs from
    the spec by up to 5e-6 relative in every number, as a hand-written file would. ``exact=True``
    asks the writer, through the precision hook MuJoCo's own tests use, for the shortest text
    that reads back as the same double, where this build exports it (:data:`EXACT_XML`).
    """
    try:
        if not exact:
            return spec.to_xml()
        with _exact_numbers():
            return spec.to_xml()
    except Exception as error:  # MuJoCo raises ValueError with the compiler's message
        raise DdmrError(f"generated robot does not compile: {' '.join(str(error).split())}") from None
