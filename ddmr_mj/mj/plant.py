"""A batch of MuJoCo robots behind the :class:`~ddmr_mj.core.plant.Plant` interface.

Each robot of the batch has its own ``MjData`` on the shared ``MjModel``; the plant reads the
pose of P and the wheel speeds off them in the conventions of :mod:`ddmr_mj.mj.robot`, and
measures what the analytic model cannot (tyre slip, normal forces, applied torque).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.closed_loop import PROGRESS_EVERY
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.plant import BAD_TORQUE, MAX_VALUE, as_batch, mark_diverged, refuse_voltage_drive, torque_input
from ddmr_mj.mj.adapter import is_dc_motor
from ddmr_mj.mj.imu import imu_addresses, imu_readings, read_imu
from ddmr_mj.mj.native import StepGuard
from ddmr_mj.mj.pose import axle_position, frame, place_robot, pose_of_qpos, poses_of_qpos, unwrap_yaw
from ddmr_mj.mj.robot import RobotModel, input_per_ctrl, wheel_torque_limit
from ddmr_mj.mj.single import DONE, ENGINE_ERROR, REFUSED_TORQUE, WARNED, loop_for

INSTABILITY_WARNINGS = tuple(
    int(w)
    for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)
)
WARNING_NAMES = tuple(  # by counter index: mjWARN_INERTIA, ..., mjWARN_BADCTRL
    name
    for name, _ in sorted(mujoco.mjtWarning.__members__.items(), key=lambda item: int(item[1]))
    if name != "mjNWARNING"
)
_NO_WARNINGS = np.zeros(len(WARNING_NAMES), dtype=np.int32).tobytes()
_ALL_WARNINGS = np.arange(len(WARNING_NAMES))  # run_single returns to Python on any warning


def unstable(warning_counts: np.ndarray) -> bool:
    """Whether MuJoCo flagged (and reset) an unstable state: its bad qpos, qvel or qacc counters."""
    bad_qpos, bad_qvel, bad_qacc = INSTABILITY_WARNINGS
    return bool(warning_counts[bad_qpos] or warning_counts[bad_qvel] or warning_counts[bad_qacc])


def instability(warning_counts: np.ndarray, start: float, timestep: float) -> tuple[float, str]:
    """(diverged_at [s], reason) for a data MuJoCo reset in the step from time ``start`` [s].

    MuJoCo checks qpos and qvel of the state the step starts from: that state is not a result, and
    the run diverged at ``start``. A bad acceleration is found from a state that still is one: the
    run diverged at ``start + timestep``.
    """
    names = [WARNING_NAMES[w] for w in INSTABILITY_WARNINGS if warning_counts[w]]
    bad_qpos, bad_qvel, _ = INSTABILITY_WARNINGS
    at = start if warning_counts[bad_qpos] or warning_counts[bad_qvel] else start + timestep
    return at, f"MuJoCo found a bad number in the state ({', '.join(names)}) and reset it"


def engine_error(robot: RobotModel, error: Exception | str) -> DdmrError:
    """The one-line error for a MuJoCo engine error in a step (an arena too small for the contacts, ...)."""
    return DdmrError(f"MuJoCo stopped in a step of {robot.path}: {' '.join(str(error).split())}")


class MujocoPlant:
    """A batch of MuJoCo robots behind the :class:`~ddmr_mj.core.plant.Plant` interface.

    Args:
        robot: the compiled robot.
        batch_size: number of independent ``MjData``.
    """

    def __init__(self, robot: RobotModel, *, batch_size: int = 1):
        if not isinstance(batch_size, int) or batch_size < 1:
            raise DdmrError(f"batch_size must be a positive integer, got {batch_size!r}")
        self.robot = robot
        self.model = robot.model
        self.params = robot.params
        self.timestep = robot.timestep
        self.batch_size = batch_size
        self.datas = [mujoco.MjData(self.model) for _ in range(batch_size)]
        self._warnings = [data.warning.number for data in self.datas]  # live views of the warning counters
        data = self.datas[0]
        self._views = (data.qpos, data.qvel, data.ctrl, data.qfrc_applied)  # live views, read once
        self._dofs = np.array([w.dof for w in robot.wheels])
        self._actuators = np.array([w.actuator_id for w in robot.wheels])
        self._signs = np.array([w.sign for w in robot.wheels])
        self._gears = np.array([input_per_ctrl(self.model, a) for a in self._actuators])  # input per ctrl
        self.input_kind = "voltage" if any(is_dc_motor(self.model, int(a)) for a in self._actuators) else "torque"
        # the same as floats, for single_state / single_step
        self._sign_list, self._gear_list = self._signs.tolist(), self._gears.tolist()
        self._actuator_list, self._dof_list = self._actuators.tolist(), self._dofs.tolist()
        self._frame = frame(robot)
        self._ctrl = [data.ctrl for data in self.datas]  # live views, read once
        self._applied = [data.qfrc_applied for data in self.datas]
        self._yaw = np.zeros(batch_size)
        self._single_yaw, self._single_pose = 0.0, None  # robot 0 in floats (single_state, single_step)
        self._guard = None  # the compiled loop's mj_step of data 0 (run_single), made on first use
        self._single_robot = (  # what run_single's kernel reads of robot 0 (live views and constants)
            data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.warning.number,
            tuple(self._dof_list), tuple(self._actuator_list), tuple(self._sign_list), tuple(self._gear_list),
            robot.base_qpos_address, *self._frame, self.timestep,
        )  # fmt: skip
        self._velocity, self._wrench = np.zeros(6), np.zeros(6)
        self._geom_to_wheel = {g: j for j, w in enumerate(robot.wheels) for g in w.collision_geoms}
        self.diverged_at = np.full(batch_size, np.nan)  # [s] first sample that is not a result (Plant)
        self.diverged_reason: list[str | None] = [None] * batch_size
        self._warning_log: dict[tuple[int, int], dict] = {}  # (robot, warning) -> its record
        self._warning_bytes = [_NO_WARNINGS] * batch_size  # the counters as last seen, to compare cheaply
        self._time = 0.0
        self._positions = axle_position(robot, self._qpos())  # (x, y) of P as of the last reset or step

    @property
    def time(self) -> float:
        """Simulated time [s] (each MjData's own clock restarts if MuJoCo resets it)."""
        return self._time

    def _qpos(self) -> np.ndarray:
        return np.array([data.qpos for data in self.datas])

    @property
    def pose(self) -> np.ndarray:
        """(x [m], y [m], theta [rad], unwrapped) of P, shape (batch, 3)."""
        pose = np.empty((self.batch_size, 3))
        pose[:, :2] = self._positions
        pose[:, 2] = self._yaw
        pose[~np.isnan(self.diverged_at)] = np.nan
        return pose

    @property
    def wheel_speeds(self) -> np.ndarray:
        """(right, left) wheel speeds [rad/s], positive forward, shape (batch, 2)."""
        speeds = np.array([data.qvel[self._dofs] for data in self.datas]) * self._signs
        speeds[~np.isnan(self.diverged_at)] = np.nan
        return speeds

    def reset(self, pose, wheel_speeds=None) -> None:
        """Put every robot at rest-height with P at ``pose`` and the given wheel speeds.

        The chassis gets the rigid-body velocity that rolling without slip implies.
        """
        poses = as_batch(pose, self.batch_size, 3, "pose")
        speeds = as_batch(np.zeros(2) if wheel_speeds is None else wheel_speeds, self.batch_size, 2, "wheel_speeds")
        velocities = apply_2x2(self.params.forward_kinematics, speeds)  # exact whatever the batch size
        for i, data in enumerate(self.datas):
            place_robot(self.robot, self.model, data, poses[i], speeds[i], velocities[i])
            self._yaw[i] = poses[i, 2]
        self._positions = axle_position(self.robot, self._qpos())
        self._single_yaw, self._single_pose = float(self._yaw[0]), None
        self.diverged_at[:] = np.nan
        self.diverged_reason = [None] * self.batch_size
        self._warning_log = {}
        self._warning_bytes = [_NO_WARNINGS] * self.batch_size
        self._time = 0.0

    @property
    def warnings(self) -> list[dict]:
        """Every MuJoCo warning since the reset, one record per robot and kind: ``robot``, ``warning``
        (``mjWARN_...``), ``first_s`` and ``last_s`` (the step times [s] it was raised first and last)
        and ``count`` (how many times)."""
        return [dict(entry) for _, entry in sorted(self._warning_log.items())]

    def _check_warnings(self, i: int) -> None:
        """Record the warnings robot ``i`` got in the step just taken; stop it if MuJoCo reset it.

        A warning is dated at the step's start, the state MuJoCo checked (as its own message does).
        MuJoCo's reset zeroes the counters before it counts the instability, so a counter that went
        down means a reset: the counts are then new since it.
        """
        counts = self._warnings[i]
        seen = np.frombuffer(self._warning_bytes[i], dtype=counts.dtype)
        if np.any(counts < seen):
            seen = np.zeros_like(seen)
        start = self._time  # the step's start: step() advances the clock after its checks
        for w in np.flatnonzero(counts > seen):
            entry = self._warning_log.setdefault(
                (i, w), {"robot": i, "warning": WARNING_NAMES[w], "first_s": start, "count": 0}
            )
            entry["last_s"] = start
            entry["count"] += int(counts[w] - seen[w])
        self._warning_bytes[i] = counts.tobytes()
        if unstable(counts):  # MuJoCo reset this data (only live robots are stepped)
            self.diverged_at[i], self.diverged_reason[i] = instability(counts, start, self.timestep)

    def step(self, wheel_torque, disturbance_torque=None) -> None:
        """One physics step under wheel torque [N m] (clipped by ``ctrlrange``) plus disturbance.

        A robot that diverges stops there (:class:`~ddmr_mj.core.plant.Plant`): MuJoCo flagged its
        state as unstable, or its torque is not a number MuJoCo would apply (MuJoCo would zero
        every control for the step and go on). Every MuJoCo warning is recorded in :attr:`warnings`.
        """
        live = np.isnan(self.diverged_at)
        torque, bad_torque = torque_input(wheel_torque, self.diverged_at, "wheel_torque")
        if bad_torque is not None:
            mark_diverged(self.diverged_at, self.diverged_reason, bad_torque, self._time + self.timestep, BAD_TORQUE)
            live &= ~bad_torque
        disturbance = None
        if disturbance_torque is not None:
            disturbance = as_batch(disturbance_torque, self.batch_size, 2, "disturbance_torque")
        ctrl_values = (torque * self._signs / self._gears).tolist()
        forces = None if disturbance is None else (disturbance * self._signs).tolist()
        (actuator_r, actuator_l), (dof_r, dof_l) = self._actuator_list, self._dof_list
        for i, data in enumerate(self.datas):
            if not live[i]:
                continue
            ctrl, applied = self._ctrl[i], self._applied[i]
            ctrl[actuator_r], ctrl[actuator_l] = ctrl_values[i]
            if forces is None:
                applied[dof_r] = applied[dof_l] = 0.0
            else:
                applied[dof_r], applied[dof_l] = forces[i]
            try:
                mujoco.mj_step(self.model, data)
            except mujoco.FatalError as error:
                raise engine_error(self.robot, error) from None
            if self._warnings[i].tobytes() != self._warning_bytes[i]:
                self._check_warnings(i)
        self._time += self.timestep
        self._update_poses()
        self._single_yaw, self._single_pose = float(self._yaw[0]), None

    def _update_poses(self) -> None:
        """(x, y) of P and the unwrapped yaw of every robot from the state just reached (live robots' yaw only)."""
        poses = poses_of_qpos(self._qpos(), self.robot.base_qpos_address, *self._frame)
        live = np.isnan(self.diverged_at)
        self._yaw[live] = unwrap_yaw(self._yaw[live], poses[live, 2])
        self._positions = poses[:, :2]

    def single_state(self) -> tuple[float, float, float, float, float]:
        """(x [m], y [m], theta [rad], right, left [rad/s]) of a batch of one, as floats: the numbers
        of :attr:`pose` and :attr:`wheel_speeds`, without arrays (:mod:`ddmr_mj.core.single`)."""
        if self.diverged_at[0] == self.diverged_at[0]:
            return (math.nan,) * 5
        if self._single_pose is None:
            self._single_pose = self._pose_of_one()[0]
        qvel, (dr, dl), (sr, sl) = self._views[1], self._dof_list, self._sign_list
        x, y = self._single_pose
        return x, y, self._single_yaw, float(qvel[dr]) * sr, float(qvel[dl]) * sl

    def _pose_of_one(self) -> tuple[tuple[float, float], float]:
        """((x, y) of P, heading angle) of robot 0 from its qpos, in floats: :func:`position_and_heading`'s arithmetic."""
        x, y, heading = pose_of_qpos(self._views[0], self.robot.base_qpos_address, *self._frame)
        return (x, y), heading

    def single_step(self, right: float, left: float, disturbance_right: float, disturbance_left: float) -> None:
        """:meth:`step` for a batch of one, from floats."""
        if self.diverged_at[0] == self.diverged_at[0]:
            self._time += self.timestep
            return
        if not (abs(right) <= MAX_VALUE and abs(left) <= MAX_VALUE):  # NaN fails <= too
            self._time += self.timestep
            self.diverged_at[0], self.diverged_reason[0] = self._time, BAD_TORQUE
            return
        _, _, ctrl, force = self._views
        (sr, sl), (gr, gl) = self._sign_list, self._gear_list
        (ar, al), (dr, dl) = self._actuator_list, self._dof_list
        ctrl[ar], ctrl[al] = right * sr / gr, left * sl / gl
        force[dr], force[dl] = disturbance_right * sr, disturbance_left * sl
        try:
            mujoco.mj_step(self.model, self.datas[0])
        except mujoco.FatalError as error:
            raise engine_error(self.robot, error) from None
        self._finish_single_step()

    def _finish_single_step(self) -> None:
        """What :meth:`single_step` does after ``mj_step``: the warnings, the pose, the clock."""
        if self._warnings[0].tobytes() != self._warning_bytes[0]:  # rare: MuJoCo warned
            self._check_warnings(0)
            if self.diverged_at[0] == self.diverged_at[0]:  # and reset the data
                self._time += self.timestep
                return
        self._single_pose, heading = self._pose_of_one()
        yaw = self._single_yaw
        self._single_yaw = yaw + (heading - yaw + np.pi) % (2 * np.pi) - np.pi
        self._yaw[0] = self._single_yaw
        self._time += self.timestep

    def run_single(self, controller, reference_pose, reference_velocity, disturbance, torque_limit, log, *, snapshots=None, snapshot_every=0, contacts=None, progress=None):  # fmt: skip
        """The closed loop of a batch of one, compiled whole (:mod:`ddmr_mj.mj.single`), from the
        state of the last reset: the numbers of ``single_state``, ``controller`` and ``single_step``
        a step at a time.

        Args:
            controller: a :class:`~ddmr_mj.core.single.CompiledController`, reset.
            reference_pose, reference_velocity: (T, 3) and (T, 2) reference samples.
            disturbance: (T, 2) wheel torque added at each sample [N m].
            torque_limit: symmetric limit on the controller's torque [N m].
            log: (T, 18) array filled with :data:`~ddmr_mj.core.single.LOG_COLUMNS`.
            snapshots: (T // snapshot_every + 1, nq) array for qpos every ``snapshot_every`` steps.
            contacts: (slip, normal force) (T, 1, 2) arrays, filled before each step.
            progress: called with the number of steps done since the last call, every 500 steps.
        """
        refuse_voltage_drive(self)
        if self._guard is None:
            self._guard = StepGuard(self.model, self.datas[0])
        steps, chunk = len(log), 1 if contacts is not None else PROGRESS_EVERY
        reference_pose, reference_velocity, disturbance = map(
            kernels.rows_of, (reference_pose, reference_velocity, disturbance)
        )
        snapshots = np.zeros((1, self.model.nq)) if snapshots is None else snapshots
        state, no_sensors = np.empty(5), np.empty((0, self.model.nsensordata))
        controller.prepare(np.array([self.single_state()]))
        arguments, run_steps = controller.arguments(0), loop_for(controller)
        k = reported = 0
        try:
            while k < steps:
                if contacts is not None:
                    contacts[0][k], contacts[1][k] = self.wheel_slip(), self.wheel_normal_force()
                if self._single_pose is None:
                    self._single_pose = self._pose_of_one()[0]
                diverged = self.diverged_at[0] == self.diverged_at[0]
                state[:] = (*self._single_pose, self._single_yaw, self._time, diverged)
                seen = np.frombuffer(self._warning_bytes[0], dtype=np.int32).copy()  # writable: one kernel signature
                stop = min(steps, (k // chunk + 1) * chunk)
                k, event = run_steps(
                    k, stop, steps - 1, 0, arguments, reference_pose, reference_velocity, disturbance,
                    float(torque_limit), log, snapshots, snapshot_every, self._single_robot, seen, state,
                    self._guard.arguments, self.datas[0].sensordata, no_sensors, _ALL_WARNINGS,
                )  # fmt: skip
                x, y, yaw, self._time = state[:4].tolist()
                self._single_pose, self._single_yaw, self._yaw[0] = (x, y), yaw, yaw
                if event == ENGINE_ERROR:
                    raise engine_error(self.robot, self._guard.error())
                if event == WARNED:
                    self._finish_single_step()
                elif event == REFUSED_TORQUE:
                    self.single_step(float(log[k, 16]), float(log[k, 17]), *disturbance[k].tolist())
                k += event != DONE
                if progress and (k % PROGRESS_EVERY == 0 or k == steps) and k > reported:
                    progress(k - reported)
                    reported = k
        finally:  # the controller's state handed back, also when the run stops with an exception
            controller.finish()

    def sensor_readings(self) -> tuple[np.ndarray, np.ndarray]:
        """(wheel angles (batch, 2) [rad], positive forward; the chassis's yaw rate (batch,) [rad/s])
        of the current state, read from MuJoCo's ``jointpos`` and ``gyro`` sensors (the robot loaded
        with ``imu_sensors``): the position and velocity stages are computed for them (the step
        computes the same again: the run is unchanged)."""
        addresses = imu_addresses(self.robot)
        readings = np.empty((self.batch_size, 5))
        for i, data in enumerate(self.datas):
            read_imu(self.model, data, addresses, readings[i])
        return imu_readings(self.robot, readings, self._signs, self.diverged_at)

    def snapshot(self) -> np.ndarray:
        """qpos of every robot of the batch, shape (batch, nq): enough to render a frame."""
        return np.array([data.qpos.copy() for data in self.datas])

    def applied_torque(self) -> np.ndarray:
        """Wheel torque the actuators delivered in the last step [N m], shape (batch, 2)."""
        gear = self.model.actuator_gear[self._actuators, 0]  # joint torque = gear * actuator force
        return np.array([data.actuator_force[self._actuators] * gear * self._signs for data in self.datas])

    def wheel_slip(self) -> np.ndarray:
        """Speed of each tyre's material point at the ground below its axle [m/s], shape (batch, 2).

        Zero under the analytic model's rolling constraint; its forward part is wheel spin or
        skid, its lateral part side slip.
        """
        slip = np.empty((self.batch_size, 2))
        model, velocity, body = self.model, self._velocity, mujoco.mjtObj.mjOBJ_XBODY
        wheels = [(wheel.body_id, wheel.radius) for wheel in self.robot.wheels]
        for i, data in enumerate(self.datas):
            mujoco.mj_kinematics(model, data)  # bring xpos and cvel up to the stepped state
            mujoco.mj_comPos(model, data)
            mujoco.mj_comVel(model, data)
            for j, (body_id, radius) in enumerate(wheels):
                mujoco.mj_objectVelocity(model, data, body, body_id, velocity, 0)
                # material point straight below the axle: v + w x (0, 0, -R), horizontal part
                wx, wy, _, vx, vy, _ = velocity.tolist()
                slip[i, j] = math.hypot(vx - radius * wy, vy + radius * wx)
        slip[~np.isnan(self.diverged_at)] = np.nan
        return slip

    def wheel_normal_force(self) -> np.ndarray:
        """Floor normal force on each wheel [N], shape (batch, 2)."""
        force = np.zeros((self.batch_size, 2))
        model, wrench, geom_to_wheel = self.model, self._wrench, self._geom_to_wheel
        for i, data in enumerate(self.datas):
            for c, pair in enumerate(data.contact.geom.tolist()):
                for geom in pair:
                    if geom in geom_to_wheel:
                        mujoco.mj_contactForce(model, data, c, wrench)
                        force[i, geom_to_wheel[geom]] += wrench[0]
        force[~np.isnan(self.diverged_at)] = np.nan
        return force

    def torque_limit(self) -> np.ndarray:
        """Actuator torque limit of each wheel at rest [N m] (inf if unlimited), shape (2,)."""
        return np.array([wheel_torque_limit(self.model, int(a)) for a in self._actuators])
