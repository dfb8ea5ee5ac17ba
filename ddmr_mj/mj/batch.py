"""Many MuJoCo robots stepped together by ``mujoco.rollout``, behind the :class:`~ddmr_mj.core.plant.Plant` interface.

``mujoco.rollout`` steps a batch of states on a pool of C++ threads with the GIL released; it is
open loop, so :class:`RolloutPlant` calls it once per control period (one physics step) with the
state it returned the period before. Two things do not survive that hand-over, and the plant
makes both explicit instead of hiding them:

* **Warm start.** ``rollout`` takes a warm start in but does not give one back, and starts every
  call from zero without one. The plant therefore runs MuJoCo with the warm start disabled
  (``mjDSBL_WARMSTART``, set on its own copies of the models): each step's constraint solve starts
  from the unconstrained acceleration. A :class:`~ddmr_mj.mj.plant.MujocoPlant` on a robot loaded
  with ``ModelSettings(warmstart=False)`` is the same physics, and gives, robot by robot, exactly
  the same numbers (``tests/test_batch.py``). The warm start changes only where the solver starts
  (converged to its tolerance either way), but a closed loop that slides and chatters can amplify
  that difference.
* **Warnings.** ``rollout`` clears ``data.warning`` at every call, on data shared by threads. A
  state that MuJoCo finds unstable (bad qpos, qvel or qacc) makes it reset the data, which resets
  the clock; the plant reads that reset off the returned time and marks the robot diverged, as
  :class:`~ddmr_mj.mj.plant.MujocoPlant` does from the warning.

Slip and normal force come from sensors that ``ModelSettings(contact_sensors=True)`` adds (the
wheel body's frame velocity and a touch sensor round each tyre): ``rollout`` records sensor data
at every step, while contacts and body velocities stay inside its threads. MuJoCo computes sensors
before it integrates, so after a step they describe the state the step started from, under the
torque of that step.

Each robot of a batch may have its own ``MjModel`` (same sizes: a robot whose masses, friction or
solver settings differ), which is how a sweep over plant parameters shares one batch.

A cascade with a compiled controller (:mod:`ddmr_mj.core.single`) needs no hand-over at all: each
robot then runs its own compiled loop on its own ``MjData`` (:class:`EachRobot`), with the same
numbers, its sensors logged after each step, and MuJoCo's instability warnings read as they come.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from mujoco import rollout

from ddmr_mj.core import kernels
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.plant import BAD_TORQUE, MAX_VALUE, as_batch, mark_diverged, refuse_voltage_drive, torque_input
from ddmr_mj.mj.adapter import is_dc_motor
from ddmr_mj.mj.imu import imu_addresses, imu_readings, read_imu
from ddmr_mj.mj.native import StepGuard
from ddmr_mj.mj.plant import INSTABILITY_WARNINGS, engine_error, instability
from ddmr_mj.mj.pose import axle_position, frame, place_robot, position_and_heading, unwrap_yaw
from ddmr_mj.mj.robot import RobotModel, input_per_ctrl, wheel_torque_limit
from ddmr_mj.mj.settings import CONTACT_SENSORS, SENSOR_SIDES, contact_sensor_name
from ddmr_mj.mj.single import DONE, ENGINE_ERROR, REFUSED_TORQUE, loop_for

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CONTROL = mujoco.mjtState.mjSTATE_CTRL.value | mujoco.mjtState.mjSTATE_QFRC_APPLIED.value
_WARMSTART = mujoco.mjtDisableBit.mjDSBL_WARMSTART.value
_RESET = "MuJoCo found a bad number in the state and reset it (rollout does not say which)"
_NO_SNAPSHOTS = np.zeros((1, 1))  # EachRobot records none
_CLOCK_START = 1000.0  # [s] MuJoCo's clock in the batch's states (the robots' physics do not read it)


def _cold_copy(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` with the solver's warm start disabled (the original is left as it is)."""
    cold = copy.copy(model)
    cold.opt.disableflags |= _WARMSTART
    return cold


class RolloutPlant:
    """A batch of MuJoCo robots stepped by ``mujoco.rollout`` on ``nthread`` threads.

    Args:
        robot: the compiled robot (its names and geometry; its model is copied, never changed).
        batch_size: number of robots; ignored where ``models`` is given.
        models: one ``MjModel`` per robot, compiled from the same robot file (so that the names
            and sizes of ``robot`` apply), for batches whose plants differ; default ``robot.model``
            for every robot.
        nthread: threads of the rollout pool; default every core (``os.cpu_count()``); 0 or 1
            steps on the calling thread.
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        batch_size: int = 1,
        models: Sequence[mujoco.MjModel] | None = None,
        nthread: int | None = None,
    ):
        if models is None:
            if not isinstance(batch_size, int) or batch_size < 1:
                raise DdmrError(f"batch_size must be a positive integer, got {batch_size!r}")
            shared = _cold_copy(robot.model)
            self.models = [shared] * batch_size
        else:
            if not models:
                raise DdmrError("models must hold at least one MjModel")
            self.models = [_cold_copy(m) for m in models]

            def sizes(m):
                return mujoco.mj_stateSize(m, _STATE), m.nq, m.nu, m.nv, m.na, m.nbody, m.ngeom, m.nsensordata

            for i, m in enumerate(self.models):
                if sizes(m) != sizes(robot.model):
                    raise DdmrError(f"models[{i}] does not have the sizes of the robot {robot.path.name}")
        nthread = os.cpu_count() or 1 if nthread is None else nthread
        if not isinstance(nthread, int) or nthread < 0:
            raise DdmrError(f"nthread must be a non-negative integer, got {nthread!r}")
        self.robot = robot
        self.model = self.models[0]
        self.params = robot.params
        self.timestep = float(self.model.opt.timestep)
        for m in self.models:
            if m.opt.timestep != self.timestep:
                raise DdmrError("every model of a batch must have the same timestep")
        self.batch_size = len(self.models)
        self.nthread = nthread
        self._pool = rollout.Rollout(nthread=nthread)
        self._datas = [mujoco.MjData(self.model) for _ in range(max(nthread, 1))]
        nstate, nv, nu = mujoco.mj_stateSize(self.model, _STATE), self.model.nv, self.model.nu
        self._nq = self.model.nq
        self._state = np.zeros((self.batch_size, nstate))
        self._next = np.zeros((self.batch_size, 1, nstate))
        self._sensors = np.zeros((self.batch_size, 1, self.model.nsensordata))
        self._control = np.zeros((self.batch_size, 1, nu + nv))
        actuators = np.array([w.actuator_id for w in robot.wheels])
        self._signs = np.array([w.sign for w in robot.wheels])
        gears = np.array([input_per_ctrl(self.model, int(a)) for a in actuators])  # input per ctrl
        self._ctrl_columns = actuators
        self._gears = gears
        self.input_kind = "voltage" if any(is_dc_motor(self.model, int(a)) for a in actuators) else "torque"
        self._force_columns = nu + np.array([w.dof for w in robot.wheels])
        self._qvel_columns = 1 + self._nq + np.array([w.dof for w in robot.wheels])
        self._radius = np.array([w.radius for w in robot.wheels])
        self._sensor_address = self._find_sensors()
        self._yaw = np.zeros(self.batch_size)
        self._position = np.zeros((self.batch_size, 2))
        self.diverged_at = np.full(self.batch_size, np.nan)
        self.diverged_reason: list[str | None] = [None] * self.batch_size
        self._time = 0.0
        self._measured = False  # sensor data describe the state the last step started from

    measures_after_step = True  # wheel_slip and wheel_normal_force describe the state before the last step

    def _find_sensors(self) -> dict[str, np.ndarray] | None:
        try:
            return {
                kind: np.array([self.model.sensor(contact_sensor_name(side, kind)).adr[0] for side in SENSOR_SIDES])
                for kind in CONTACT_SENSORS
            }
        except KeyError:
            return None

    def close(self) -> None:
        """Stop the thread pool (also done when the plant is garbage-collected)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    @property
    def time(self) -> float:
        """Simulated time [s] (accumulated step by step, as MujocoPlant's)."""
        return self._time

    @property
    def pose(self) -> np.ndarray:
        """(x [m], y [m], theta [rad], unwrapped) of P, shape (batch, 3)."""
        pose = np.empty((self.batch_size, 3))
        pose[:, :2] = self._position
        pose[:, 2] = self._yaw
        pose[~np.isnan(self.diverged_at)] = np.nan
        return pose

    @property
    def wheel_speeds(self) -> np.ndarray:
        """(right, left) wheel speeds [rad/s], positive forward, shape (batch, 2)."""
        speeds = self._state[:, self._qvel_columns] * self._signs
        speeds[~np.isnan(self.diverged_at)] = np.nan
        return speeds

    def reset(self, pose, wheel_speeds=None) -> None:
        """As :meth:`ddmr_mj.mj.plant.MujocoPlant.reset`: P at ``pose``, rolling at the given wheel speeds."""
        poses = as_batch(pose, self.batch_size, 3, "pose")
        speeds = as_batch(np.zeros(2) if wheel_speeds is None else wheel_speeds, self.batch_size, 2, "wheel_speeds")
        velocities = apply_2x2(self.params.forward_kinematics, speeds)
        scratch = {}  # one MjData per distinct model
        for i, model in enumerate(self.models):
            if id(model) not in scratch:
                scratch[id(model)] = mujoco.MjData(model)
            data = scratch[id(model)]
            place_robot(self.robot, model, data, poses[i], speeds[i], velocities[i])
            mujoco.mj_getState(model, data, self._state[i], _STATE)
        self._state[:, 0] = _CLOCK_START  # MuJoCo's clock; a reset restarts it at 0, which shows at once
        self._initial = self._state.copy()
        self._yaw[:] = poses[:, 2]
        self._position = axle_position(self.robot, self._state[:, 1 : 1 + self._nq])
        self.diverged_at[:] = np.nan
        self.diverged_reason = [None] * self.batch_size
        self._time = 0.0
        self._measured = False

    def step(self, wheel_torque, disturbance_torque=None) -> None:
        """One physics step of every robot under wheel torque [N m] plus disturbance, as
        :meth:`ddmr_mj.mj.plant.MujocoPlant.step`: a robot MuJoCo resets as unstable stops there."""
        torque, bad_torque = torque_input(wheel_torque, self.diverged_at, "wheel_torque")
        self._control[:, 0, self._ctrl_columns] = torque * self._signs / self._gears  # MujocoPlant's order
        if disturbance_torque is not None:
            disturbance = as_batch(disturbance_torque, self.batch_size, 2, "disturbance_torque")
            self._control[:, 0, self._force_columns] = disturbance * self._signs
        else:
            self._control[:, 0, self._force_columns] = 0.0
        try:
            self._rollout()
        except mujoco.FatalError as error:
            raise engine_error(self.robot, error) from None
        # MuJoCo's clock went from state time t to t + dt, unless it reset the data (clock at 0, then
        # a step: dt); the clock starts at _CLOCK_START, so that a reset shows at the first step too.
        reset = ~(self._next[:, 0, 0] > self._state[:, 0] + 0.5 * self.timestep)
        if reset.any():  # MuJoCo checks the state a step starts from: a bad one is not a result
            state = self._state[:, 1 : 1 + self._nq + self.model.nv]
            bad_start = reset & ~np.all(np.abs(state) <= MAX_VALUE, axis=1)
            mark_diverged(self.diverged_at, self.diverged_reason, bad_start, self._time, _RESET)
        self._time += self.timestep
        if bad_torque is not None:
            mark_diverged(self.diverged_at, self.diverged_reason, bad_torque, self._time, BAD_TORQUE)
        if reset.any():  # a bad acceleration, from a state that still was a result
            mark_diverged(self.diverged_at, self.diverged_reason, reset, self._time, _RESET)
        live = np.isnan(self.diverged_at)
        # A diverged robot is stepped on from its start state (cheap, and silent: its own last state
        # would make MuJoCo warn and reset again every step); its outputs read NaN.
        if not live.all():
            self._next[~live, 0] = self._initial[~live]
        self._state[:] = self._next[:, 0]
        if live.all():
            self._position, heading = position_and_heading(self.robot, self._state[:, 1 : 1 + self._nq])
            self._yaw = unwrap_yaw(self._yaw, heading)
        else:
            self._position[live], heading = position_and_heading(self.robot, self._state[live, 1 : 1 + self._nq])
            self._yaw[live] = unwrap_yaw(self._yaw[live], heading)
        self._measured = True

    def _rollout(self) -> None:
        self._pool.rollout(
            self.models,
            self._datas,
            self._state,
            self._control,
            control_spec=_CONTROL,
            skip_checks=True,
            nstep=1,
            initial_warmstart=None,
            state=self._next,
            sensordata=self._sensors,
            chunk_size=None,
        )

    def _require_sensors(self) -> dict[str, np.ndarray]:
        if self._sensor_address is None:
            raise DdmrError("this robot has no contact sensors: load it with ModelSettings(contact_sensors=True)")
        return self._sensor_address

    def wheel_slip(self) -> np.ndarray:
        """Horizontal speed of each tyre's material point below its axle [m/s], (batch, 2), at the
        state the last step started from (NaN before the first step)."""
        self._require_sensors()
        slip = self.contacts_of(self._sensors[:, 0])[0] if self._measured else np.full((self.batch_size, 2), np.nan)
        slip[~np.isnan(self.diverged_at)] = np.nan
        return slip

    def wheel_normal_force(self) -> np.ndarray:
        """Floor normal force on each wheel [N], (batch, 2), at the state the last step started from."""
        self._require_sensors()
        force = self.contacts_of(self._sensors[:, 0])[1] if self._measured else np.full((self.batch_size, 2), np.nan)
        force[~np.isnan(self.diverged_at)] = np.nan
        return force

    def contacts_of(self, sensors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tyre slip [m/s], normal force [N]), (..., 2) each, from sensor data (..., nsensordata):
        the slip of the material point below the axle, v + w x (0, 0, -R), and the touch sensor."""
        address = self._require_sensors()
        slip = np.empty(sensors.shape[:-1] + (2,))
        for j in range(2):
            v = sensors[..., address["linvel"][j] + np.arange(3)]
            w = sensors[..., address["angvel"][j] + np.arange(3)]
            slip[..., j] = np.hypot(v[..., 0] - self._radius[j] * w[..., 1], v[..., 1] + self._radius[j] * w[..., 0])
        return slip, sensors[..., address["touch"]]

    def each_robot(self, controller, reference_pose, reference_velocity, disturbance, torque_limit) -> EachRobot:
        """Each robot's closed loop on its own MjData, compiled whole (:class:`EachRobot`), from the
        states of the last reset; ``controller`` (a :class:`~ddmr_mj.core.single.CompiledController`
        for the batch, reset), ``reference_pose``, ``reference_velocity`` (T, 3) and (T, 2),
        ``disturbance`` (T, batch, 2) [N m], ``torque_limit`` [N m] as for :meth:`step`."""
        refuse_voltage_drive(self)
        return EachRobot(self, controller, reference_pose, reference_velocity, disturbance, torque_limit)

    def torque_limit(self) -> np.ndarray:
        """Actuator torque limit of each wheel at rest [N m] (inf if unlimited), shape (2,)."""
        return np.array([wheel_torque_limit(self.model, int(a)) for a in self._ctrl_columns])

    def sensor_readings(self) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`ddmr_mj.mj.plant.MujocoPlant.sensor_readings`, each robot's state set into a scratch ``MjData``."""
        addresses = imu_addresses(self.robot)
        readings = np.empty((self.batch_size, 5))
        data = self._datas[0]
        for i, model in enumerate(self.models):
            mujoco.mj_setState(model, data, self._state[i], _STATE)
            read_imu(model, data, addresses, readings[i])
        return imu_readings(self.robot, readings, self._signs, self.diverged_at)

    def snapshot(self) -> np.ndarray:
        """qpos of every robot of the batch, shape (batch, nq) (a diverged robot's: its start)."""
        return self._state[:, 1 : 1 + self._nq].copy()


class EachRobot:
    """The robots of a :class:`RolloutPlant` each run by their own compiled loop (:mod:`ddmr_mj.mj.single`)
    on their own MjData, a stretch of steps at a time (:meth:`run`), on the plant's ``nthread`` threads.

    The numbers are those :meth:`RolloutPlant.step` gives a step at a time: a robot's own MjData
    carries what rollout hands over (the whole physics state; the warm start is off either way),
    ``tests/test_summary.py``. A robot stops where MuJoCo resets it as unstable (dated and named as
    :class:`~ddmr_mj.mj.plant.MujocoPlant` does, from its warning) or its torque is not a number.
    """

    def __init__(self, plant: RolloutPlant, controller, reference_pose, reference_velocity, disturbance, torque_limit):
        self.plant, self.controller = plant, controller
        # Each robot's disturbance (T, 2) as its own C-ordered array: the kernels' one layout (kernels.rows_of).
        per_robot = tuple(kernels.rows_of(np.ascontiguousarray(disturbance[:, i])) for i in range(disturbance.shape[1]))
        self._inputs = (
            kernels.rows_of(reference_pose),
            kernels.rows_of(reference_velocity),
            per_robot,
            float(torque_limit),
        )
        self.steps, self._run_steps = len(reference_pose), loop_for(controller)
        controller.prepare(np.column_stack([plant.pose, plant.wheel_speeds]))
        self._watched = np.array(INSTABILITY_WARNINGS)
        constants = (tuple(int(w.dof) for w in plant.robot.wheels), tuple(int(a) for a in plant._ctrl_columns))
        constants += (tuple(plant._signs.tolist()), tuple(plant._gears.tolist()), plant.robot.base_qpos_address)
        constants += (*frame(plant.robot), plant.timestep)
        self._robots = []
        for i, model in enumerate(plant.models):
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, plant._state[i], _STATE)
            robot = (data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.warning.number) + constants
            state = np.array([*plant._position[i], plant._yaw[i], plant._time, 0.0])  # x, y, yaw, time, diverged
            self._robots.append((model, data, StepGuard(model, data), controller.arguments(i), robot, state))

    def run(self, begin: int, end: int, logs: np.ndarray, sensor_logs: np.ndarray) -> None:
        """Steps ``begin`` to ``end`` of every robot: ``logs`` (batch, end - begin, 18) get
        :data:`~ddmr_mj.core.single.LOG_COLUMNS`, ``sensor_logs`` (batch, end - begin, nsensordata)
        each step's sensor data (the state the step started from; NaN at the last sample and from a
        robot's stop on)."""
        if self.plant.nthread > 1:
            with ThreadPoolExecutor(self.plant.nthread) as pool:
                list(pool.map(lambda i: self._run(i, begin, end, logs[i], sensor_logs[i]), range(len(self._robots))))
        else:
            for i in range(len(self._robots)):
                self._run(i, begin, end, logs[i], sensor_logs[i])

    def _run(self, i: int, begin: int, end: int, log: np.ndarray, sensors: np.ndarray) -> None:
        plant, (reference_pose, reference_velocity, disturbance, limit) = self.plant, self._inputs
        model, data, guard, arguments, robot, state = self._robots[i]
        seen, k = np.zeros(len(self._watched), np.int32), begin
        sensors[:] = np.nan  # what no step measures stays NaN: the last sample, and from a stop on
        while k < end:
            k, event = self._run_steps(
                k, end, self.steps - 1, begin, arguments, reference_pose, reference_velocity, disturbance[i],
                limit, log, _NO_SNAPSHOTS, 0, robot, seen, state, guard.arguments, data.sensordata, sensors,
                self._watched,
            )  # fmt: skip
            if event == ENGINE_ERROR:
                raise engine_error(plant.robot, guard.error())
            if event == DONE:
                break
            start = float(state[3])
            if event == REFUSED_TORQUE:
                plant.diverged_at[i], plant.diverged_reason[i] = start + plant.timestep, BAD_TORQUE
            else:  # an instability warning: MuJoCo reset the data
                plant.diverged_at[i], plant.diverged_reason[i] = instability(data.warning.number, start, plant.timestep)
            state[3], state[4] = start + plant.timestep, 1.0
            sensors[k - begin] = np.nan  # the step that stopped it measured a reset state, or none
            k += 1

    def finish(self) -> None:
        """Hand the robots' last states back to the plant (a diverged robot's: its start, as :meth:`RolloutPlant.step` leaves it)."""
        plant = self.plant
        for i, (model, data, _, _, _, state) in enumerate(self._robots):
            if state[4]:
                plant._state[i] = plant._initial[i]
            else:
                mujoco.mj_getState(model, data, plant._state[i], _STATE)
            plant._position[i], plant._yaw[i] = state[:2], state[2]
        plant._time, plant._measured = float(self._robots[0][5][3]), False
        self.controller.finish()
