"""Where a MuJoCo robot is: P and its heading from qpos, and a robot placed at a pose.

Every plant and report reads the pose through :func:`pose_of_qpos`, so that they agree to the bit.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.kernels import kernel
from ddmr_mj.mj.robot import RobotModel


def place_robot(robot: RobotModel, model: mujoco.MjModel, data: mujoco.MjData, pose, wheel_speeds, velocity) -> None:
    """Reset ``data`` to the robot at rest height with P at ``pose`` (x [m], y [m], theta [rad]),
    wheel speeds (right, left) [rad/s], and the chassis moving at the rolling body velocity
    ``velocity`` (v [m/s], omega [rad/s]) those speeds imply; then ``mj_forward``."""
    mujoco.mj_resetData(model, data)
    data.qpos[:] = robot.home_qpos
    quat, rotation = robot.base_orientation(pose[2])
    offset = rotation @ robot.axle_midpoint
    q = robot.base_qpos_address
    data.qpos[q : q + 3] = [pose[0] - offset[0], pose[1] - offset[1], robot.base_height]
    data.qpos[q + 3 : q + 7] = quat
    linear, angular = velocity
    heading = np.array([np.cos(pose[2]), np.sin(pose[2]), 0.0])
    omega = np.array([0.0, 0.0, angular])
    base_velocity = linear * heading - np.cross(omega, offset)  # base origin, world frame
    dof = robot.base_dof_address
    data.qvel[dof : dof + 3] = base_velocity
    data.qvel[dof + 3 : dof + 6] = rotation.T @ omega  # free-joint angular velocity is in the base frame
    dofs = [w.dof for w in robot.wheels]
    data.qvel[dofs] = np.asarray(wheel_speeds) * [w.sign for w in robot.wheels]
    mujoco.mj_forward(model, data)


@kernel
def pose_of_qpos(qpos, q, midpoint, heading):
    """(x [m], y [m] of P, heading of f in (-pi, pi] [rad]) of one robot from its qpos: the base
    free joint at ``q``, the axle midpoint and forward axis in the base frame. Every plant and
    report reads the pose through this one formula, so that they agree to the bit."""
    x0, y0, w, qx, qy, qz = qpos[q], qpos[q + 1], qpos[q + 3], qpos[q + 4], qpos[q + 5], qpos[q + 6]
    # the first two rows of the rotation matrix of the unit quaternion (w, x, y, z)
    xx, xy, xz = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)
    yx, yy, yz = 2 * (qx * qy + w * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - w * qx)
    px = xx * midpoint[0] + xy * midpoint[1] + xz * midpoint[2]
    py = yx * midpoint[0] + yy * midpoint[1] + yz * midpoint[2]
    fx = xx * heading[0] + xy * heading[1] + xz * heading[2]
    fy = yx * heading[0] + yy * heading[1] + yz * heading[2]
    return x0 + px, y0 + py, math.atan2(fy, fx)


@kernel
def poses_of_qpos(qpos, q, midpoint, heading):
    out = np.empty((len(qpos), 3))
    for i in range(len(qpos)):
        out[i, 0], out[i, 1], out[i, 2] = pose_of_qpos(qpos[i], q, midpoint, heading)
    return out


def position_and_heading(robot: RobotModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((x, y) of P [m] (B, 2), heading of f in (-pi, pi] [rad] (B,)) from qpos (B, nq)."""
    poses = poses_of_qpos(kernels.rows_of(qpos), robot.base_qpos_address, *frame(robot))
    return poses[:, :2], poses[:, 2]


def axle_position(robot: RobotModel, qpos: np.ndarray) -> np.ndarray:
    """(x, y) of P [m], (B, 2), from qpos (B, nq)."""
    return position_and_heading(robot, qpos)[0]


def frame(robot: RobotModel) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(axle midpoint [m], forward axis) in the base frame, as floats for :func:`pose_of_qpos`."""
    return tuple(robot.axle_midpoint.tolist()), tuple(robot.heading.tolist())


def unwrap_yaw(previous: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """The unwrapped yaw [rad] nearest ``previous`` whose angle is ``heading``."""
    return previous + (heading - previous + np.pi) % (2 * np.pi) - np.pi
