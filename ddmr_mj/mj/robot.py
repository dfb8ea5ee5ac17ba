"""A compiled differential-drive robot: names resolved once, its geometry checked and its parameters read.

Geometry conventions (Fig. 1 of the paper): P is the midpoint of the two wheel-joint anchors; the
heading is the horizontal unit vector f with left = z x f, i.e. f = (p_left - p_right) x z / |.|;
a wheel's speed is positive when it drives the robot forward along f.

Each check that makes a robot a differential drive (two coaxial wheel hinges on a free base,
exactly two driven wheels, a torque motor on each) fails with a one-line :class:`DdmrError`
that names it. Use :func:`ddmr_mj.mj.loading.load_robot` to make a :class:`RobotModel`.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj import adapter
from ddmr_mj.mj.bodies import Wheel, ancestors, composite, subtree
from ddmr_mj.mj.extraction import read_joint_terms, read_params

_UP = np.array([0.0, 0.0, 1.0])


@dataclasses.dataclass(frozen=True)
class _Axle:
    """The wheel axle in the base frame, in the home pose."""

    anchors: dict  # side -> joint anchor [m]
    axes: dict  # side -> joint axis
    up: np.ndarray  # the vertical, in the base frame
    heading: np.ndarray  # the forward unit vector f
    midpoint: np.ndarray  # P [m]
    half_track: float  # L [m]


class RobotModel:
    """A compiled differential-drive robot with its names resolved and its parameters read.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        path: the MJCF file it was compiled from.
        base_body_id: the free-jointed body that carries both wheels.
        base_qpos_address, base_dof_address: where the base's free joint sits in qpos and qvel.
        right, left: the two :class:`Wheel`.
        params: the analytic model's parameters read from ``model``.
        joint_terms: the wheel joints' damping, friction loss and actuator torque range
            (:class:`~ddmr_mj.core.joint_terms.WheelJointTerms`), for the extended analytic model.
        axle_midpoint: P in the base frame [m], shape (3,).
        heading: the forward unit vector f in the base frame, shape (3,).
        up: the vertical of the home pose in the base frame, shape (3,) (the IMU's yaw axis).
        assumptions: the analytic model's assumptions this robot breaks, one sentence each.
        base_height: height of the base frame in the home pose [m].
        ground_height: floor level under the wheels in the home pose [m].
        com_height: height of the whole robot's COM above the floor in the home pose [m].
        changes: what the loader changed in the file to drive it, one sentence each.
        other_joints: how each joint other than the base and wheels is driven, one sentence each.
    """

    def __init__(
        self, model: mujoco.MjModel, path: pathlib.Path, wheels: tuple[str, str], *, changes: tuple[str, ...] = ()
    ):
        self.model, self.path, self.changes = model, path, changes
        joints = tuple(_find_hinge(model, name) for name in wheels)
        self.base_body_id = _free_base(model, *joints)
        base_joint = int(model.body_jntadr[self.base_body_id])
        self.base_qpos_address = int(model.jnt_qposadr[base_joint])
        self.base_dof_address = int(model.jnt_dofadr[base_joint])
        self.home_qpos = _home_qpos(model)
        data = mujoco.MjData(model)
        data.qpos[:] = self.home_qpos
        mujoco.mj_forward(model, data)
        self.base_height = float(self.home_qpos[self.base_qpos_address + 2])  # [m]
        base_rotation = data.xmat[self.base_body_id].reshape(3, 3)
        base_position = data.xpos[self.base_body_id].copy()
        axle = _axle(data, joints, base_rotation, base_position)
        self.heading, self.axle_midpoint, self.up = axle.heading, axle.midpoint, axle.up
        self.right, self.left = (
            _resolve_wheel(model, data, joint, name, axle, side)
            for joint, name, side in zip(joints, wheels, ("right", "left"))
        )
        self.ground_height = min(data.xanchor[w.joint_id][2] - w.radius for w in self.wheels)  # floor level [m]
        _refuse_extra_driven_wheels(self, data)
        self.other_joints = tuple(adapter.other_joints(model, base_joint, set(joints)))
        self.params, self.assumptions = read_params(
            model, data, self.base_body_id, self.wheels, self.heading, self.axle_midpoint,
            base_rotation, base_position, axle.half_track,
        )  # fmt: skip
        self.joint_terms, uncovered = read_joint_terms(model, self.wheels)
        self.assumptions += uncovered
        robot_com = composite(model, data, subtree(model, self.base_body_id))[1]
        self.com_height = float(robot_com[2] - self.ground_height)  # [m] above the floor

    @property
    def wheels(self) -> tuple[Wheel, Wheel]:
        return self.right, self.left

    @property
    def timestep(self) -> float:
        """Physics step [s]."""
        return float(self.model.opt.timestep)

    def base_orientation(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """(quaternion, 3x3 rotation) of the base when the robot's heading is ``theta`` [rad].

        The home pose turned about the vertical, so a base frame that is not level at home keeps
        its tilt.
        """
        q = self.base_qpos_address
        home = self.home_qpos[q + 3 : q + 7]
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, home)
        heading = rotation.reshape(3, 3) @ self.heading
        turn = _yaw_quat(theta - float(np.arctan2(heading[1], heading[0])))
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, turn, home)
        mujoco.mju_quat2Mat(rotation, quat)
        return quat, rotation.reshape(3, 3)


def _axle(data: mujoco.MjData, joints, base_rotation, base_position) -> _Axle:
    """The axle in the base frame; refuses wheels that are not coaxial or an axle that is not level."""
    anchors, axes = {}, {}
    for side, joint_id in zip(("right", "left"), joints):
        anchors[side] = base_rotation.T @ (data.xanchor[joint_id] - base_position)
        axes[side] = base_rotation.T @ data.xaxis[joint_id]
    if abs(axes["right"] @ axes["left"]) < 1 - 1e-6:
        raise DdmrError("wheels are not coaxial: the two wheel hinge axes are not parallel")
    axle = anchors["left"] - anchors["right"]
    track = np.linalg.norm(axle)
    if track < 1e-6:
        raise DdmrError("wheels are not coaxial: both wheel hinges sit at the same point")
    if np.linalg.norm(np.cross(axle / track, axes["right"])) > 1e-3:
        raise DdmrError("wheels are not coaxial: the line between the wheel hinges is not their axis")
    up = base_rotation.T @ _UP
    if abs(axle @ up) > 1e-6 * max(track, 1):
        raise DdmrError("wheels are not coaxial in the home pose: the axle is not horizontal")
    heading = np.cross(axle, up)
    midpoint = 0.5 * (anchors["left"] + anchors["right"])
    return _Axle(anchors, axes, up, heading / np.linalg.norm(heading), midpoint, 0.5 * float(track))


def _resolve_wheel(
    model: mujoco.MjModel, data: mujoco.MjData, joint_id: int, name: str, axle: _Axle, side: str
) -> Wheel:
    forward = np.cross(axle.axes[side], axle.up)
    body_id = int(model.jnt_bodyid[joint_id])
    geoms = _collision_geoms(model, body_id)
    if not geoms:
        raise DdmrError(f"wheel {name!r} has no collision geometry")
    return Wheel(
        joint_name=name,
        joint_id=joint_id,
        body_id=body_id,
        dof=int(model.jnt_dofadr[joint_id]),
        actuator_id=_wheel_motor(model, joint_id, name),
        sign=1.0 if forward @ axle.heading > 0 else -1.0,
        collision_geoms=geoms,
        radius=_wheel_radius(model, data, geoms, data.xanchor[joint_id]),
    )


def _find_hinge(model: mujoco.MjModel, name: str) -> int:
    joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if joint_id < 0:
        raise DdmrError(f"robot has no joint named {name!r}")
    if model.jnt_type[joint_id] != mujoco.mjtJoint.mjJNT_HINGE:
        raise DdmrError(f"wheel joint {name!r} is not a hinge")
    return joint_id


def _free_base(model: mujoco.MjModel, right_joint: int, left_joint: int) -> int:
    """The body with a free joint that carries both wheels."""
    chains = [ancestors(model, int(model.jnt_bodyid[j])) for j in (right_joint, left_joint)]
    for chain in chains:
        for body_id in chain:
            if model.body_jntnum[body_id] and model.jnt_type[model.body_jntadr[body_id]] == mujoco.mjtJoint.mjJNT_FREE:
                break
        else:
            raise DdmrError("robot has no free base: no free joint above the wheels")
    bases = [
        next(
            b
            for b in chain
            if model.body_jntnum[b] and model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_FREE
        )
        for chain in chains
    ]
    if bases[0] != bases[1]:
        raise DdmrError("the two wheels hang from different free bodies")
    base = bases[0]
    for joint_id in (right_joint, left_joint):
        wheel_body = int(model.jnt_bodyid[joint_id])
        if model.body_jntnum[wheel_body] != 1:
            raise DdmrError(f"wheel body {model.body(wheel_body).name!r} has more than its hinge joint")
        for body_id in ancestors(model, int(model.body_parentid[wheel_body])):
            if body_id == base:
                break
            if model.body_jntnum[body_id]:
                raise DdmrError(f"wheel body {model.body(wheel_body).name!r} is not rigidly mounted on the base")
    return base


def _home_qpos(model: mujoco.MjModel) -> np.ndarray:
    key_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    return model.key_qpos[key_id].copy() if key_id >= 0 else model.qpos0.copy()


def _collision_geoms(model: mujoco.MjModel, body_id: int) -> tuple[int, ...]:
    return tuple(
        int(g)
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == body_id and (model.geom_contype[g] or model.geom_conaffinity[g])
    )


def _wheel_radius(model, data, geoms, anchor) -> float:
    """Distance from the wheel axle to the lowest point of its collision geometry [m]."""
    lowest = min(_lowest_point(model, data, g) for g in geoms)
    return float(anchor[2] - lowest)


def _lowest_point(model, data, geom_id) -> float:
    center = data.geom_xpos[geom_id]
    rotation = data.geom_xmat[geom_id].reshape(3, 3)
    size = model.geom_size[geom_id]
    down = rotation.T @ -_UP  # the downward direction in the geom frame
    kind = model.geom_type[geom_id]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        depth = size[0]
    elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        depth = np.linalg.norm(size * down)
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        depth = size[0] * np.linalg.norm(down[:2]) + size[1] * abs(down[2])
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        depth = size[0] + size[1] * abs(down[2])
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom_id]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = model.mesh_vert[start : start + count]
        depth = float(np.max(vertices @ down))
    else:
        raise DdmrError(f"wheel collision geom {model.geom(geom_id).name!r} has a shape with no radius")
    return float(center[2] - depth)


def input_per_ctrl(model: mujoco.MjModel, actuator_id: int) -> float:
    """What one unit of a wheel actuator's control is in the plants' input: N m of wheel torque
    for a motor (gear x gain), one volt for a ``dcmotor``."""
    if adapter.is_dc_motor(model, actuator_id):
        return 1.0 if model.actuator_gear[actuator_id, 0] >= 0 else -1.0
    return float(model.actuator_gear[actuator_id, 0] * model.actuator_gainprm[actuator_id, 0])


def wheel_torque_limit(model: mujoco.MjModel, actuator_id: int) -> float:
    """The most wheel torque [N m] the actuator gives at rest (inf if unlimited): ``ctrlrange``
    times gear x gain for a motor; for a ``dcmotor`` g K V_max / R, within g times its saturation."""
    gear = abs(float(model.actuator_gear[actuator_id, 0]))
    limited = bool(model.actuator_ctrllimited[actuator_id])
    most = float(np.max(np.abs(model.actuator_ctrlrange[actuator_id]))) if limited else math.inf
    if not adapter.is_dc_motor(model, actuator_id):
        return most * abs(input_per_ctrl(model, actuator_id)) if limited else math.inf
    resistance, constant = (float(v) for v in model.actuator_gainprm[actuator_id, :2])
    torque = gear * constant / resistance * most
    if model.actuator_forcelimited[actuator_id]:
        torque = min(torque, gear * float(np.max(np.abs(model.actuator_forcerange[actuator_id]))))
    return torque


def _wheel_motor(model: mujoco.MjModel, joint_id: int, name: str) -> int:
    for actuator_id in range(model.nu):
        if (
            model.actuator_trntype[actuator_id] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[actuator_id, 0] == joint_id
        ):
            is_motor = (
                model.actuator_gaintype[actuator_id] == mujoco.mjtGain.mjGAIN_FIXED
                and model.actuator_biastype[actuator_id] == mujoco.mjtBias.mjBIAS_NONE
                and model.actuator_dyntype[actuator_id] == mujoco.mjtDyn.mjDYN_NONE
            )
            if not is_motor and not adapter.is_dc_motor(model, actuator_id):
                raise DdmrError(f"actuator on wheel joint {name!r} is not a torque (motor) actuator")
            return actuator_id
    raise DdmrError(f"robot has no motor actuator on wheel joint {name!r}")


def _refuse_extra_driven_wheels(robot: RobotModel, data: mujoco.MjData) -> None:
    """A differential drive has two driven wheels: refuse any other actuated hinge that touches the floor."""
    model = robot.model
    ground = robot.ground_height
    wheel_joints = {w.joint_id for w in robot.wheels}
    actuated = set().union(*(adapter.actuated_joints(model, a) for a in range(model.nu))) if model.nu else set()
    driven = []
    for joint in actuated - wheel_joints:
        if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        geoms = _collision_geoms(model, int(model.jnt_bodyid[joint]))
        if geoms and min(_lowest_point(model, data, g) for g in geoms) < ground + 2e-3:
            driven.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint))
    if driven:
        names = ", ".join(repr(n) for n in [w.joint_name for w in robot.wheels] + sorted(driven))
        raise DdmrError(f"robot has {2 + len(driven)} driven wheels ({names}); a differential drive has exactly two")


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
