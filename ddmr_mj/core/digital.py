"""The closed loop as a robot runs it: a controller at its own rate, late, on what its sensors say.

An ideal run hands the controller the true pose and wheel speeds at every physics step and applies
its torque at once (:func:`ddmr_mj.core.closed_loop.run_closed_loop`). A :class:`DigitalDrive`
changes that, the same way on every plant:

* **rate**: the controller runs every ``control_period`` [s] (a whole number of physics steps);
  its output is held between runs (sample and hold);
* **delay**: the output computed from the measurement at t is applied from the first physics step
  at or after t + ``delay``; with ``predict``, the controller computes it for that moment: its
  estimate carried forward by the delay along the arc of the measured wheel speeds, against the
  reference of that moment (a predictor for the known delay);
* **sensors and estimate**: the controller sees an estimate (:mod:`ddmr_mj.core.estimation`) of
  its encoders, gyro and external pose (:mod:`ddmr_mj.core.sensing`), never the truth;
* **motor**: where the wheels take volts (a DC motor, :class:`~ddmr_mj.core.motor.DCMotor`), the
  torque command, limited, becomes a voltage within the supply, its back-EMF compensated at the
  controller's wheel-speed reference where it gives one, else at the measured wheel speed
  (:meth:`DigitalLoop.plant_input`).

The traces record the truth: the pose, the wheel speeds, the torque the wheels get and the posture
error (12) of the true pose against the reference; the estimate beside them.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.contract import ControlStep, Observation, control_step
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.estimation import ESTIMATORS, arc_step, make_estimator
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.outer import OuterCommand, posture_error
from ddmr_mj.core.params import apply_2x2
from ddmr_mj.core.sensing import Sensors, SensorSpec, child

TRUTH = "truth"  # the estimator that is none: the controller sees the true state, sampled
# Where a DC motor's voltage compensates its back-EMF: at the wheel-speed reference the controller
# gives (at the measured speed where it gives none), or always at the measured speed.
BACK_EMF = ("reference", "measured")


@dataclasses.dataclass(frozen=True)
class DigitalDrive:
    """How the robot's loop runs: rate, delay, what it senses and how it drives its wheels.

    Attributes:
        control_period: the controller's period [s]; none: every physics step.
        delay: from a measurement to the output it produces [s].
        sensors: what the robot senses (:class:`~ddmr_mj.core.sensing.SensorSpec`).
        estimator: one of :data:`~ddmr_mj.core.estimation.ESTIMATORS`, or ``"truth"``: the true
            pose and wheel speeds, sampled (the sensors are then unused).
        motor: each wheel's DC motor where the plant's wheels take volts; none: torque.
        seed: the sensors' seed (one run's numbers; the same for both plants).
        predict: the controller acts on its pose predicted to when its output lands (``delay``
            later, along the arc of the measured wheel speeds) and on the reference of that moment.
        back_emf: where the motor's voltage compensates its back-EMF (:data:`BACK_EMF`,
            :meth:`DigitalLoop.plant_input`).
        tyre_contact: the floor contact (solref, solimp) of tyres and castor as built, which the
            MuJoCo robot takes (:func:`~ddmr_mj.mj.as_built.settings_for_drive`); none: the file's.
    """

    control_period: float | None = None
    delay: float = 0.0
    sensors: SensorSpec = SensorSpec()
    estimator: str = TRUTH
    motor: DCMotor | None = None
    seed: int = 0
    predict: bool = False
    back_emf: str = "reference"
    tyre_contact: tuple | None = None

    def __post_init__(self):
        period = self.control_period
        if period is not None and not (isinstance(period, (int, float)) and 0 < period < math.inf):
            raise DdmrError(f"control period must be a positive number of seconds, got {period!r}")
        if not (isinstance(self.delay, (int, float)) and 0 <= self.delay < math.inf):
            raise DdmrError(f"delay must be a finite number of seconds >= 0, got {self.delay!r}")
        if self.estimator not in (TRUTH, *ESTIMATORS):
            raise DdmrError(f"unknown estimator {self.estimator!r}; choose one of {', '.join((TRUTH, *ESTIMATORS))}")
        if not isinstance(self.predict, bool):
            raise DdmrError(f"predict takes true or false, got {self.predict!r}")
        if self.predict and self.delay == 0:
            raise DdmrError(
                "--predict carries the estimate over the loop's delay, and this loop has none: give --delay"
            )
        if self.back_emf not in BACK_EMF:
            raise DdmrError(f"unknown back-EMF compensation {self.back_emf!r}; choose one of {', '.join(BACK_EMF)}")
        if self.motor is not None and not isinstance(self.motor, DCMotor):
            raise DdmrError(f"motor takes a DCMotor, got {self.motor!r}")
        spec = self.sensors
        if (
            self.estimator == "ekf"
            and spec.pose_rate is not None
            and not (spec.pose_sigma > 0 and spec.pose_heading_sigma > 0)
        ):
            raise DdmrError("the EKF fuses an external pose by its noise: give it a pose sigma and heading sigma > 0")  # fmt: skip

    @property
    def ideal(self) -> bool:
        """Whether the loop is the ideal one (every step, on time, on the truth, torque in)."""
        return (
            self.control_period is None and self.delay == 0 and self.estimator == TRUTH and self.motor is None
            and self.tyre_contact is None
        )  # fmt: skip

    @property
    def senses(self) -> bool:
        return self.estimator != TRUTH

    def wheel_speed_resolution(self, timestep: float) -> float:
        """One encoder count per control period [rad/s] (per physics step ``timestep`` [s] where
        the loop runs every step): how far a wheel speed taken as the count difference over the
        period may be from the true mean speed; 0 where the loop reads the truth or counts exactly."""
        if not self.senses:
            return 0.0
        return self.sensors.tick / (timestep if self.control_period is None else self.control_period)


def control_period(drive: DigitalDrive | None, timestep: float) -> float:
    """The controller's period [s] under ``drive``: its own, or (none, or none given) the physics step."""
    return timestep if drive is None or drive.control_period is None else drive.control_period


def steps_of(duration: float, timestep: float, what: str) -> int:
    """``duration`` [s] as a whole number of physics steps of ``timestep`` [s] (one line if it is not)."""
    steps = round(duration / timestep)
    if steps < 1 or abs(steps * timestep - duration) > 1e-9 * max(duration, timestep):
        raise DdmrError(f"{what} must be a whole number of physics steps of {timestep:g} s, got {duration:g} s")
    return int(steps)


def start_seeds(seed: int, starts: int, rows: int) -> list[np.random.SeedSequence]:
    """One sensor seed per row of a batch whose rows go through ``starts`` starts in turn (a stack of
    laws, each on every start): row i takes start i mod ``starts``'s, so that every law on one start
    sees the same sensors, whatever else the batch holds."""
    root = np.random.SeedSequence(seed)
    return [child(root, i % starts) for i in range(rows)]


def check_timing(drive: DigitalDrive, timestep: float, duration: float) -> tuple[int, int, int | None]:
    """(physics steps a control period, steps of delay, steps between external poses or none) of
    ``drive`` on a physics step ``timestep`` [s] over a run of ``duration`` [s]; one-line errors for a
    period that is not a whole number of steps, or a delay longer than the run."""
    every = 1 if drive.control_period is None else steps_of(drive.control_period, timestep, "control period")
    if drive.delay > duration:
        raise DdmrError(f"delay {drive.delay:g} s is longer than the run ({duration:g} s)")
    pose_every = None
    if drive.senses and drive.sensors.pose_rate is not None:
        pose_every = steps_of(1 / drive.sensors.pose_rate, timestep, "the external pose's period")
    return every, math.ceil(drive.delay / timestep - 1e-9), pose_every


class DigitalLoop:
    """One run of ``drive`` on ``plant``: which steps the controller runs, what it sees, what the wheels get."""

    def __init__(self, drive: DigitalDrive, plant, steps: int, seeds=None):
        self.drive, self.plant = drive, plant
        timestep = float(plant.timestep)
        self.every, self.delay_steps, self.pose_every = check_timing(drive, timestep, (steps - 1) * timestep)
        self.period = self.every * timestep
        self.lead_steps = self.delay_steps if drive.predict else 0  # how far ahead the controller acts
        kind = getattr(plant, "input_kind", "torque")
        if kind == "voltage" and drive.motor is None:
            raise DdmrError("this robot's wheels take volts (a DC motor): give the drive its motor")
        if kind == "torque" and drive.motor is not None:
            raise DdmrError("the drive has a DC motor but the plant's wheels take torques: load the robot with it")
        spec, batch = drive.sensors, plant.batch_size
        seeds = np.random.SeedSequence(drive.seed) if seeds is None else seeds  # or one per robot
        self.sensors = Sensors(spec, batch, self.period, seeds) if drive.senses else None
        params = plant.params
        self.estimator = (
            make_estimator(drive.estimator, params.wheel_radius, params.half_track, spec, self.period)
            if drive.senses
            else None
        )
        self.latency_steps = math.ceil(spec.pose_latency / timestep - 1e-9)

    def reset(self, start_pose: np.ndarray) -> None:
        self._poses = collections.deque()  # external poses in flight: (arrival step, PoseSample)
        self._start = np.array(start_pose, dtype=float)
        if self.sensors is not None:
            self.sensors.reset()

    def observe(self, k: int, time: float, true_pose, true_speeds, reference, acts_at: float | None = None):
        """(the controller's observation at sample ``k``, at ``time`` [s], the pose estimate (B, 3),
        the sensors' true readings: the wheel angles (B, 2) [rad] and yaw rate (B,) [rad/s] before
        quantisation and noise, or none where the loop does not sense); ``reference``: (pose,
        velocity, acceleration) of every robot at the moment ``acts_at`` [s] the controller acts
        for (default ``time``; with ``predict``, ``delay`` later)."""
        readings = None
        if self.sensors is None:
            pose, speeds = true_pose, true_speeds
        else:
            angles, yaw_rate = readings = self.plant.sensor_readings()
            encoder_angles, speeds = self.sensors.encoders(angles)
            rate = self.sensors.gyro(yaw_rate)
            if k == 0:  # the start is known: the estimate starts there, the speeds are the start's
                self.estimator.reset(self._start, encoder_angles)
                speeds = true_speeds
            else:
                self.estimator.update(time, encoder_angles, rate, self.period)
            arrived = []
            while self._poses and self._poses[0][0] <= k:
                arrived.append(self._poses.popleft()[1])
            self.estimator.fuse(arrived)
            pose = self.estimator.pose
        seen = pose if not self.lead_steps else self.predicted(pose, speeds)
        observation = Observation(float(time if acts_at is None else acts_at), seen, speeds, *reference, self.period)
        return observation, pose, readings

    def predicted(self, pose: np.ndarray, speeds: np.ndarray) -> np.ndarray:
        """``pose`` (B, 3) carried forward by the delay, along the arc of the wheel ``speeds`` (B, 2) [rad/s]."""
        lead = self.lead_steps * float(self.plant.timestep)
        velocity = apply_2x2(self.plant.params.forward_kinematics, speeds)
        return arc_step(pose, velocity[:, 0] * lead, velocity[:, 1] * lead)

    def sample_external_pose(self, k: int, time: float, true_pose: np.ndarray) -> None:
        """Take the external pose at physics step ``k`` where it is due (it arrives ``latency`` later)."""
        if self.pose_every is not None and k % self.pose_every == 0:
            self._poses.append((k + self.latency_steps, self.sensors.external_pose(time, true_pose)))

    def plant_input(self, torque, speeds, wheel_reference=None, limit: float = math.inf) -> np.ndarray:
        """What the plant takes for the limited ``torque`` [N m] (B, 2): it, or the motor's volts.

        The volts give ``torque`` at the measured ``speeds`` [rad/s] (back-EMF compensated). With
        ``back_emf`` "reference" and a controller's ``wheel_reference`` [rad/s] (a row of NaN: none),
        they compensate the back-EMF at the reference instead, within ``limit`` [N m] at the
        measured speed: torque + b_m (w_ref - w_meas), clipped. A wheel at its reference then gets
        the torque asked for, and off it the motor's own damping b_m pulls it back without the
        loop's delay; compensated at a measurement a period or more old, the damping acts on that
        measurement's error instead (on the TurtleBot, 0.23 N m s/rad against a 0.116 N m limit).
        """
        motor = self.drive.motor
        if motor is None:
            return torque
        if self.drive.back_emf == "reference" and wheel_reference is not None:
            pull = motor.back_emf_damping * (np.asarray(wheel_reference, dtype=float) - speeds)
            given = np.isfinite(pull).all(axis=1, keepdims=True)
            torque = np.where(given, np.clip(torque + np.where(given, pull, 0.0), -limit, limit), torque)
        return motor.voltage_for(torque, speeds)

    def wheel_torque(self, plant_input: np.ndarray, true_speeds: np.ndarray) -> np.ndarray:
        """The torque the wheels get [N m] (a motor's at the true speeds)."""
        return plant_input if self.drive.motor is None else self.drive.motor.wheel_torque(plant_input, true_speeds)


def run_digital_loop(plant, cascade, reference, starts, disturbance, torque_limit: float, drive: DigitalDrive,
                     record: Callable, record_estimate: Callable | None, record_contacts=None, progress=None,
                     seeds=None) -> None:  # fmt: skip
    """:func:`~ddmr_mj.core.closed_loop.run_closed_loop` under ``drive``: ``record`` gets the true
    pose, speeds and posture error at every physics step, the held command and torque;
    ``record_estimate(k, pose, readings)`` the estimate of the last sample (what the controller saw, or
    with ``predict`` the pose it carried forward from) and the sensors' true
    readings it was made from (:meth:`DigitalLoop.observe`). ``seeds``: one
    :class:`numpy.random.SeedSequence` per robot for its sensors (default: children of ``drive.seed``)."""
    from ddmr_mj.core.closed_loop import step_plant  # the ideal loop's own step (imported here: no cycle)

    steps, batch = len(reference.time), plant.batch_size
    loop = DigitalLoop(drive, plant, steps, seeds)
    plant.reset(starts[:, :3], apply_2x2(plant.params.inverse_kinematics, starts[:, 3:]))
    cascade.reset()
    loop.reset(starts[:, :3])
    after_step = getattr(plant, "measures_after_step", False)
    poses = np.broadcast_to(reference.pose[:, None, :], (steps, batch, 3))
    velocities = np.broadcast_to(reference.velocity[:, None, :], (steps, batch, 2))
    accelerations = np.broadcast_to(reference.acceleration()[:, None, :], (steps, batch, 2))
    if disturbance.ndim == 2:
        disturbance = np.broadcast_to(disturbance[:, None, :], (steps, batch, 2))
    pending = collections.deque()  # outputs not yet applied: (first step, plant input, step, torque command)
    nothing = np.full((batch, 2), np.nan)
    # Before the first output lands: no torque, the start's speeds held (a motor's driver holds them
    # against its back-EMF, as it was when the run began): (plant input, ControlStep, torque command).
    start_speeds, no_torque = plant.wheel_speeds, np.zeros((batch, 2))
    start_command = OuterCommand(apply_2x2(plant.params.forward_kinematics, start_speeds), nothing, nothing)
    held = (loop.plant_input(no_torque, start_speeds), ControlStep(no_torque, start_command, start_speeds), no_torque)
    estimate = readings = None
    time = reference.time
    for k in range(steps):
        pose, speeds = plant.pose, plant.wheel_speeds
        loop.sample_external_pose(k, float(time[k]), pose)
        if k % loop.every == 0:
            ahead = min(k + loop.lead_steps, steps - 1)  # the moment the controller acts for
            obs, estimate, readings = loop.observe(
                k, time[k], pose, speeds, (poses[ahead], velocities[ahead], accelerations[ahead]), time[ahead]
            )
            step = control_step(cascade(obs), obs)
            limited = np.clip(step.torque, -torque_limit, torque_limit)
            volts = loop.plant_input(limited, obs.wheel_speeds, step.wheel_reference, torque_limit)
            pending.append((k + loop.delay_steps, volts, step, step.torque))
        while pending and pending[0][0] <= k:
            held = pending.popleft()[1:]
        plant_input, step, torque_command = held
        error = posture_error(pose, poses[k])
        error[:, 2] = np.angle(np.exp(1j * error[:, 2]))  # wrapped, as the feasible cascades record it
        velocity = nothing if step.command is None else step.command.velocity
        surface = nothing if step.command is None else step.command.surface
        command = OuterCommand(velocity, error, surface)
        wheel_reference = nothing if step.wheel_reference is None else step.wheel_reference
        record(k, pose, speeds, command, wheel_reference, torque_command, loop.wheel_torque(plant_input, speeds))
        if record_estimate is not None:
            record_estimate(k, estimate, readings)
        step_plant(plant, k, steps, plant_input, disturbance[k], record_contacts, after_step, progress)
