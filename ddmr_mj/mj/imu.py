"""The robot's own sensors in MuJoCo: each wheel's encoder and the chassis's gyro.

A robot loaded with ``ModelSettings(imu_sensors=True)`` carries a ``jointpos`` sensor on each wheel
joint and a ``gyro`` at a site in its chassis's frame (:func:`ddmr_mj.mj.settings._add_imu_sensors`).
The plants read them here, for :class:`~ddmr_mj.core.sensing.Sensors`, which adds the noise and
the quantisation (MuJoCo adds neither).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.mj.settings import IMU_SENSORS


def imu_addresses(robot: RobotModel) -> np.ndarray:
    """The sensordata addresses of the wheels' encoders and the three gyro axes (``imu_sensors``)."""
    try:
        right, left, gyro = (int(robot.model.sensor(name).adr[0]) for name in IMU_SENSORS)
    except KeyError:
        raise DdmrError(
            f"{robot.path.name} was loaded without its encoders and gyro (ModelSettings(imu_sensors=True)):"
            " a robot that senses needs them"
        ) from None
    return np.array([right, left, gyro, gyro + 1, gyro + 2])


def read_imu(model: mujoco.MjModel, data: mujoco.MjData, addresses: np.ndarray, out: np.ndarray) -> None:
    """MuJoCo's encoder and gyro readings of ``data``'s state into ``out`` (5,): its position and
    velocity stages and their sensors, as ``mj_step`` computes them first."""
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_sensorPos(model, data)
    mujoco.mj_fwdVelocity(model, data)
    mujoco.mj_sensorVel(model, data)
    out[:] = data.sensordata[addresses]


def imu_readings(robot: RobotModel, readings: np.ndarray, signs: np.ndarray, diverged_at: np.ndarray):
    """(wheel angles (B, 2) [rad], positive forward; yaw rate about the chassis's vertical (B,) [rad/s])
    from the (B, 5) readings of :func:`read_imu`; NaN for a diverged robot."""
    angles = readings[:, :2] * signs
    yaw_rate = readings[:, 2:] @ robot.up
    gone = ~np.isnan(diverged_at)
    angles[gone], yaw_rate[gone] = np.nan, np.nan
    return angles, yaw_rate
