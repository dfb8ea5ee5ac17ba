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
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from mujoco import rollout

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.plant import BAD_TORQUE, MAX_VALUE, as_batch, mark_diverged, torque_input
from ddmr_mj.mj.native import StepGuard
from ddmr_mj.mj.plant import _INSTABILITY_WARNINGS, engine_error, instability
from ddmr_mj.mj.pose import axle_position, frame, place_robot, position_and_heading, unwrap_yaw
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.mj.settings import CONTACT_SENSORS, SENSOR_SIDES, contact_sensor_name
from ddmr_mj.mj.single import DONE, ENGINE_ERROR, REFUSED_TORQUE, run_steps

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CONTROL = mujoco.mjtState.mjSTATE_CTRL.value | mujoco.mjtState.mjSTATE_QFRC_APPLIED.value
_WARMSTART = mujoco.mjtDisableBit.mjDSBL_WARMSTART.value
_RESET = "MuJoCo found a bad number in the state and reset it (rollout does not say which)"
_NO_SNAPSHOTS = np.zeros((1, 1))  # run_each records none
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
        gears = self.model.actuator_gear[actuators, 0] * self.model.actuator_gainprm[actuators, 0]
        self._ctrl_columns = actuators
        self._gears = gears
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

    def run_each(self, controller, reference_pose, reference_velocity, disturbance, torque_limit, logs, sensor_logs) -> None:  # fmt: skip
        """Each robot's closed loop on its own MjData, compiled whole (:mod:`ddmr_mj.mj.single`), from
        the states of the last reset, on ``nthread`` threads: the numbers :meth:`step` gives a step at a
        time (a robot's own MjData carries what rollout hands over, the whole physics state; the warm
        start is off either way). A robot stops where MuJoCo resets it as unstable (dated and named as
        :class:`~ddmr_mj.mj.plant.MujocoPlant` does, from its warning) or its torque is not a number.

        Args:
            controller: a :class:`~ddmr_mj.core.single.CompiledController` for the batch, reset.
            reference_pose, reference_velocity: (T, 3) and (T, 2) reference samples.
            disturbance: (T, batch, 2) wheel torque added at each sample [N m].
            torque_limit: symmetric limit on the controller's torque [N m].
            logs: (batch, T, 18) arrays filled with :data:`~ddmr_mj.core.single.LOG_COLUMNS`.
            sensor_logs: (batch, T, nsensordata) NaN arrays, filled with each step's sensor data (the
                state the step started from; NaN at the last sample and from a robot's stop on).
        """
        controller.prepare(np.column_stack([self.pose, self.wheel_speeds]))
        steps, watched = logs.shape[1], np.array(_INSTABILITY_WARNINGS)
        dofs = tuple(int(w.dof) for w in self.robot.wheels)
        constants = (dofs, tuple(int(a) for a in self._ctrl_columns), tuple(self._signs.tolist()))
        constants += (tuple(self._gears.tolist()), self.robot.base_qpos_address, *frame(self.robot), self.timestep)
        begin, end = self._time, np.empty(self.batch_size)

        def run(i: int) -> None:
            model = self.models[i]
            data = mujoco.MjData(model)
            mujoco.mj_setState(model, data, self._state[i], _STATE)
            guard, arguments = StepGuard(model, data), controller.arguments(i)
            robot = (data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.warning.number) + constants
            state = np.array([*self._position[i], self._yaw[i], begin, 0.0])
            seen = np.zeros(len(watched), np.int32)
            k = 0
            while k < steps:
                k, event = run_steps(
                    k, steps, steps - 1, arguments, reference_pose, reference_velocity,
                    disturbance[:, i], float(torque_limit), logs[i], _NO_SNAPSHOTS, 0, robot, seen, state,
                    guard.arguments, data.sensordata, sensor_logs[i], watched,
                )  # fmt: skip
                if event == ENGINE_ERROR:
                    raise engine_error(self.robot, guard.error())
                if event == DONE:
                    break
                start = float(state[3])
                if event == REFUSED_TORQUE:
                    self.diverged_at[i], self.diverged_reason[i] = start + self.timestep, BAD_TORQUE
                else:  # an instability warning: MuJoCo reset the data
                    self.diverged_at[i], self.diverged_reason[i] = instability(data.warning.number, start, self.timestep)
                state[3], state[4] = start + self.timestep, 1.0
                sensor_logs[i, k:] = np.nan
                k += 1
            sensor_logs[i, -1] = np.nan
            if state[4]:  # as step() leaves a diverged robot: at its start
                self._state[i] = self._initial[i]
            else:
                mujoco.mj_getState(model, data, self._state[i], _STATE)
            self._position[i], self._yaw[i], end[i] = state[:2], state[2], state[3]

        if self.nthread > 1:
            with ThreadPoolExecutor(self.nthread) as pool:
                list(pool.map(run, range(self.batch_size)))
        else:
            for i in range(self.batch_size):
                run(i)
        controller.finish()
        self._time, self._measured = float(end[0]), False

    def torque_limit(self) -> np.ndarray:
        """Actuator torque limit of each wheel [N m] (inf if unlimited), shape (2,)."""
        limits = []
        for actuator, gear in zip(self._ctrl_columns, self._gears):
            if self.model.actuator_ctrllimited[actuator]:
                limits.append(float(np.max(np.abs(self.model.actuator_ctrlrange[actuator])) * abs(gear)))
            else:
                limits.append(math.inf)
        return np.array(limits)

    def snapshot(self) -> np.ndarray:
        """qpos of every robot of the batch, shape (batch, nq) (a diverged robot's: its start)."""
        return self._state[:, 1 : 1 + self._nq].copy()
