"""The traction-feasible cascades (docs/feasible-cascade.md) on both plants, under the motor limit.

The limits come from the robot: the motor limit of the experiment's ``motor`` setting, the tyres'
grip mu N R and friction read off MuJoCo's contacts, and the analytic model's inertias. A
reference the limits cannot follow at full speed is slowed by the factor they allow
(:meth:`~ddmr_mj.core.feasible.ReferenceFunction.scaled`): errors are measured against that
reference on its own clock, and the factor is reported. Nothing here writes a file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.budget import sample_count
from ddmr_mj.core.closed_loop import simulate
from ddmr_mj.core.config import PLANTS, ExperimentConfig
from ddmr_mj.core.digital import control_period, start_seeds
from ddmr_mj.core.disturbance import DisturbanceConfig, disturbance_samples, for_robot
from ddmr_mj.core.estimation import exact_dead_reckoning
from ddmr_mj.core.feasible import (
    BoundedLawSettings,
    FeasibleGovernor,
    ReferenceFunction,
    TractionLimits,
    stacked_feasible,
)
from ddmr_mj.core.metrics import convergence_time, indices, path_length, position_gap, wrap_angle
from ddmr_mj.core.plugins import GuardedController, make_controller
from ddmr_mj.core.realism import AS_BUILT_TOLERANCE
from ddmr_mj.core.references import REFERENCES, ReferenceConfig, ReferenceSamples, sample_reference
from ddmr_mj.core.stacked import split_traces
from ddmr_mj.core.traces import divergence, robot_warnings
from ddmr_mj.mj.analysis import controlled_robot, extended_terms
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.studies.plants import make_plant

# Shares of the motor torque and of the lateral grip the slowed reference may need: the governor's
# own (FeasibleGovernor's defaults), so that the reference it follows is within its budget.
REFERENCE_TORQUE_SHARE = 0.7
REFERENCE_LATERAL_SHARE = 0.9
SLIP_GRACE = 0.1  # [s] slip is judged after the first 0.1 s (the contacts settle)
GRAVITY = 9.81  # [m/s^2]


@dataclasses.dataclass
class FeasibleRun:
    plant: str
    law: str
    traces: object  # ddmr_mj.core.traces.Traces


@dataclasses.dataclass
class FeasibleResult:
    limits: TractionLimits
    speed_factor: float  # the reference runs at this fraction of its configured speed [-]
    demand: dict  # what the reference needs at its configured speed, against the budgets
    reference: ReferenceSamples
    starts: np.ndarray  # (n, 5)
    runs: list[FeasibleRun]
    disturbance: DisturbanceConfig  # as run: the configured one sized for this robot
    disturbance_factor: float  # its factor on the configured N m
    drive: object = None  # the loop as built (ddmr_mj.core.digital.DigitalDrive); none: ideal
    bounded: BoundedLawSettings | None = None  # the bounded laws' settings as run (a loop as built: its own)
    scrub_moment: float = 0.0  # [N m] the tyres' scrub the bounded inner laws compensated
    governor: FeasibleGovernor | None = None  # the feasible cascades' governor as designed for this run

    @property
    def loop_gains(self) -> dict:
        """The feasible cascades' gains made for the loop (for the report of a run as built): T_f [s],
        tracking time [s], inner alpha [1/s], the scrub compensated [N m], and the governor's far
        field (near, far) [m], wheel budget (speed [m/s], turn rate [rad/s]) and substeps a period,
        and the inner laws' margin on the motor's envelope [rad/s] (none of these four where the
        wheels have no top speed)."""
        bounded, governor = self.bounded, self.governor
        gains = {
            "filter_time_s": bounded.filter_time,
            "tracking_time_s": bounded.tracking_time,
            "inner_alpha_per_s": bounded.inner_alpha,
            "scrub_compensated_Nm": self.scrub_moment,
        }
        if governor is not None and math.isfinite(governor.gains.wheel_budget[0]):
            far = governor.gains.far_field
            gains["governor_far_field_m"] = list(far) if math.isfinite(far[0]) else None
            gains["governor_wheel_budget"] = list(governor.gains.wheel_budget)
            gains["governor_substeps"] = governor.substeps
            gains["envelope_margin_rad_s"] = self.limits.envelope_margin
        return gains

    def run(self, *, plant: str, law: str) -> FeasibleRun:
        for run in self.runs:
            if (run.plant, run.law) == (plant, law):
                return run
        raise KeyError((plant, law))


def bounded_for_loop(bounded: BoundedLawSettings, drive, timestep: float) -> BoundedLawSettings:
    """The bounded laws' settings for the loop ``drive`` runs (:meth:`BoundedLawSettings.for_loop`);
    the ideal loop's (none) are the defaults, at the physics step ``timestep`` [s]."""
    if drive is None:
        return bounded
    return bounded.for_loop(timestep, control_period(drive, timestep), drive.delay)


def compensated_scrub(scrub, drive) -> float:
    """The scrub moment M_s [N m] a loop as built (``drive``) compensates in the feasible cascades'
    inner laws (:class:`~ddmr_mj.core.feasible.laws.BoundedWheelSpeedGFTSMC`) for the tyres
    ``scrub`` (a :class:`~ddmr_mj.core.scrub.TyreScrub`; none for point-contact tyres): on a
    pyramidal cone, where the limit turns with the heading, its smallest, 1/sqrt 2 of it, so that
    the compensation never exceeds the friction there is. 0 for the ideal loop (no drive), which
    runs the cascade as it was, and for point-contact tyres."""
    if scrub is None or drive is None:
        return 0.0
    return scrub.moment / math.sqrt(2) if scrub.pyramidal else scrub.moment


def traction_limits(
    robot: RobotModel, motor_limit: float, grip: np.ndarray, friction: float, max_wheel_speed: float = np.inf,
    no_load_wheel_speed: float = np.inf, wheel_speed_margin: float = 0.0,
) -> TractionLimits:  # fmt: skip
    return TractionLimits.from_robot(
        robot.params, motor_limit, grip, friction, GRAVITY, max_wheel_speed, no_load_wheel_speed, wheel_speed_margin
    )


def run_feasible(
    config: ExperimentConfig,
    robot: RobotModel,
    limits: TractionLimits,
    starts: Callable[[ReferenceSamples], np.ndarray],
    *,
    progress: Callable[[int], None] | None = None,
    snapshot_every: int | None = None,
    plants: tuple[str, ...] = PLANTS,
    drive=None,
) -> FeasibleResult:
    """Every feasible cascade of ``config.feasible`` on ``plants`` from ``starts(reference)``.

    Args:
        robot: the MuJoCo robot with its actuators limited to ``limits.motor_torque``.
        starts: the (n, 5) starts for a reference (so that a start on the reference moves with the slowed one).
        plants: which plants to run (both by default; the gap between them needs both).
        drive: the robot's loop as built (:class:`~ddmr_mj.core.digital.DigitalDrive`); none: ideal.
    """
    full, function, reference = feasible_reference(config.reference, limits, config.feasible.duration, robot.timestep)
    timestep = robot.timestep
    period = control_period(drive, timestep)
    disturbance, disturbance_factor = for_robot(config.disturbance, robot.params)
    gaussian, rho = disturbance_samples(disturbance, reference.time, np.random.default_rng(config.seed))
    initial = starts(reference)
    # The extended analytic model: the tyres' scrub where they are cylinders, castor drag where it has friction.
    _, scrub, castors = extended_terms(robot)
    laws = config.feasible.laws
    bounded, scrub_moment = bounded_for_loop(config.feasible.bounded, drive, timestep), compensated_scrub(scrub, drive)
    runs = []
    for plant_name in plants if laws else ():  # the feasible cascades, stacked
        # Every law on one plant as one batch (each law on its own rows): one plant step a sample for all.
        batch = len(laws) * len(initial)
        is_mujoco = plant_name == "mujoco"
        plant = make_plant(
            plant_name, robot, batch, coriolis=config.analytic_coriolis, contact_terms=(scrub, castors),
            motor=drive.motor if drive else None,
        )  # fmt: skip
        cascade, order = stacked_feasible(
            laws, robot.params, limits, function, period, len(initial), config.feasible.governor, bounded, scrub_moment
        )
        traces = simulate(
            plant, cascade, reference, np.tile(initial, (len(laws), 1)), gaussian + rho,
            torque_limit=limits.motor_torque, measure_contacts=is_mujoco,
            snapshot_every=snapshot_every if is_mujoco else None, progress=per_run_progress(progress, len(laws)),
            drive=drive, sensor_seeds=start_seeds(config.seed, len(initial), batch) if drive else None,
        )  # fmt: skip
        parts = split_traces(traces, [len(initial)] * len(order))
        runs += [FeasibleRun(plant_name, law, part) for law, part in zip(order, parts)]
    runs += [run for spec in config.feasible.controllers for run in _controller_runs(spec, config, robot, limits,
             reference, initial, gaussian + rho, (scrub, castors), plants, snapshot_every, progress, drive)]  # fmt: skip
    names = config.feasible.names
    runs.sort(key=lambda run: (names.index(run.law), plants.index(run.plant)))  # the report's order: law, then plant
    factor = float(getattr(function, "speed_factor", 1.0))
    governor = FeasibleGovernor(limits, function, period, config.feasible.governor)  # as each cascade makes it
    return FeasibleResult(
        limits, factor, reference_demand(limits, full), reference, initial, runs, disturbance, disturbance_factor,
        drive, bounded, scrub_moment, governor,
    )  # fmt: skip


def _controller_runs(spec, config, robot, limits, reference, starts, disturbance, contact_terms, plants, snapshot_every, progress, drive=None):  # fmt: skip
    """A controller of yours (``spec``) on each plant, under the motor limit, on the feasible reference.

    It is made for each plant and checked on the run's first observation (a dry call); one that
    raises later is a run diverged at that step, its reason the exception (the other runs go on).
    """
    told = controlled_robot(robot, limits.motor_torque, grip=limits.grip_torque)
    out = []
    for plant_name in plants:
        is_mujoco = plant_name == "mujoco"
        plant = make_plant(
            plant_name, robot, len(starts), coriolis=config.analytic_coriolis, contact_terms=contact_terms,
            motor=drive.motor if drive else None,
        )  # fmt: skip
        period = control_period(drive, robot.timestep)
        controller = GuardedController(make_controller(spec, told, period, config.feasible.settings_of(spec)))
        traces = simulate(
            plant, controller, reference, starts, disturbance, torque_limit=limits.motor_torque,
            measure_contacts=is_mujoco, snapshot_every=snapshot_every if is_mujoco else None, progress=progress,
            drive=drive, sensor_seeds=start_seeds(config.seed, len(starts), len(starts)) if drive else None,
        )  # fmt: skip
        controller.explain(traces)
        out.append(FeasibleRun(plant_name, spec, traces))
    return out


def per_run_progress(progress: Callable[[int], None] | None, runs: int) -> Callable[[int], None] | None:
    """``progress`` counting the steps of ``runs`` stacked runs (it counts the steps of each run)."""
    return None if progress is None else (lambda steps: progress(steps * runs))


def feasible_reference(
    paper: ReferenceConfig, limits: TractionLimits, duration: float, timestep: float
) -> tuple[ReferenceFunction, ReferenceFunction, ReferenceSamples]:
    """(the configured reference as a function, the same slowed to fit the limits, its samples over ``duration`` [s])."""
    full = ReferenceFunction(
        sample_reference,
        paper.name,
        speed=paper.speed,
        turn_rate=paper.turn_rate,
        start=paper.start,
        period=REFERENCES[paper.name].period,
        row=REFERENCES[paper.name].row,
    )
    function = full.scaled(limits, REFERENCE_TORQUE_SHARE, REFERENCE_LATERAL_SHARE)
    reference = sample_reference(
        paper.name,
        duration=duration,
        timestep=timestep,
        speed=function.speed,
        turn_rate=function.turn_rate,
        start=paper.start,
    )
    return full, function, reference


def reference_demand(limits: TractionLimits, function: ReferenceFunction) -> dict:
    """Peak wheel torque [N m] and lateral acceleration [m/s^2] the reference needs at full speed, and the budgets."""
    span = function.period if np.isfinite(function.period) else 10.0
    _, velocity, acceleration = function.samples(np.linspace(0.0, span, 2001))
    return {
        "peak_torque_Nm": float(np.max(np.abs(limits.required_torque(velocity, acceleration)))),
        "torque_budget_Nm": REFERENCE_TORQUE_SHARE * limits.motor_torque,
        "peak_yaw_acceleration_rad_s2": float(np.max(np.abs(acceleration[:, 1]))),
        "peak_lateral_acceleration_m_s2": float(np.max(np.abs(velocity[:, 0] * velocity[:, 1]))),
        "lateral_budget_m_s2": REFERENCE_LATERAL_SHARE * limits.lateral_acceleration,
    }


def feasible_steps(config: ExperimentConfig, timestep: float) -> int:
    samples = sample_count(config.feasible.duration, timestep, "a feasible duration")
    return len(config.feasible.names) * len(PLANTS) * samples


def feasible_rows(config: ExperimentConfig, result: FeasibleResult, start_rows: list[list[float]]) -> list[dict]:
    """Per law, plant and start: time to converge, peak torque, slip and the gap between the plants."""
    tolerances = dict(
        position_tolerance=config.feasible.position_tolerance, heading_tolerance=config.feasible.heading_tolerance
    )
    time, rows = result.reference.time, []
    late = time >= SLIP_GRACE
    radius_and_track = (result.limits.params.wheel_radius, result.limits.params.half_track)
    for run in result.runs:
        traces = run.traces
        converged = convergence_time(time, traces.error, **tolerances)
        other = result.run(plant="analytic" if run.plant == "mujoco" else "mujoco", law=run.law).traces
        gap = np.max(position_gap(traces.pose, other.pose), axis=0)
        analytic = other if run.plant == "mujoco" else None  # a MuJoCo row's drift is set beside the analytic's
        wheel_error = traces.wheel_speed_error
        for i, start in enumerate(start_rows):
            error = traces.error[:, i]
            signals = {"theta": error[:, 2], "x": error[:, 0], "y": error[:, 1]}
            signals.update(right=wheel_error[:, i, 0], left=wheel_error[:, i, 1])
            rows.append(
                {
                    "law": run.law,
                    "plant": run.plant,
                    "start": start,
                    "converged_at_s": converged[i],
                    "final_error": traces.error[-1, i],
                    "max_abs_torque_Nm": np.nanmax(np.abs(traces.torque[:, i])),
                    "max_slip_after_grace_m_s": np.nanmax(traces.slip[late, i]) if traces.slip is not None else None,
                    "max_plant_gap_m": gap[i],
                    "path_length_m": path_length(traces.pose)[i],
                    "diverged_at": traces.diverged_at[i],
                    "divergence": divergence(traces, i, run.plant),
                    "mujoco_warnings": robot_warnings(traces, i),
                    "indices": {name: indices(time, signal) for name, signal in signals.items()},
                    **(
                        {}
                        if result.drive is None
                        else as_built_fields(
                            traces, i, result.drive, result.limits.motor_torque, radius_and_track, analytic
                        )
                    ),
                }
            )
    return rows


def _drift_parts(traces, i: int, drive, radius_and_track, every: int, length: float, analytic) -> dict:
    """The estimate's drift split in two along the run, where the estimate is dead reckoning
    (odometry, gyro-odometry; an EKF's is corrected by the external pose, and no part of it is the
    odometry's): the wheels' slip (the same dead reckoning on the sensors' true readings,
    :func:`~ddmr_mj.core.estimation.exact_dead_reckoning`, against the truth) and the sensors'
    quantisation and noise (the estimate against that exact dead reckoning). Each is its own largest
    over the run: they need not add up to the drift. With the ``analytic`` plant's traces of the
    same run (a MuJoCo row): what of the difference between the two plants' estimate errors the
    slip leaves unexplained, at every sample."""
    estimator = drive.estimator
    if estimator not in ("odometry", "gyro-odometry"):
        return {}
    pose, angles, rate = (t[::every, i : i + 1] for t in (traces.pose, traces.wheel_angles, traces.gyro_rate))
    reckoned = exact_dead_reckoning(traces.time[::every], pose[0], angles, rate, *radius_and_track, estimator)
    slip = reckoned[:, 0, :2] - pose[:, 0, :2]
    sensors = traces.estimate[::every, i, :2] - reckoned[:, 0, :2]
    out = {
        "slip_drift_per_metre": float(np.nanmax(np.hypot(*slip.T))) / length,
        "sensor_drift_per_metre": float(np.nanmax(np.hypot(*sensors.T))) / length,
    }
    if analytic is not None:
        errors = [t.estimate[::every, i, :2] - t.pose[::every, i, :2] for t in (traces, analytic)]
        out["drift_beyond_slip_per_metre"] = float(np.nanmax(np.hypot(*(errors[0] - errors[1] - slip).T))) / length
    return out


def as_built_fields(
    traces, i: int, drive, torque_limit: float, radius_and_track: tuple[float, float], analytic=None
) -> dict:
    """What a run of the loop as built adds to its row: the estimate's error beside the true pose's
    (``final_error`` is the true pose's), its drift taken apart (:func:`_drift_parts`; ``analytic``:
    the analytic plant's traces of a MuJoCo row's run), and where a DC motor drives the wheels, the
    steps at which the limited command was outside what the motor gives at the true wheel speed."""
    time = traces.time
    settled = convergence_time(time, traces.error[:, i : i + 1], **AS_BUILT_TOLERANCE)[0]
    out = {"within_as_built_bar_from_s": settled}
    every = 1 if drive.control_period is None else round(drive.control_period / (time[1] - time[0]))
    if traces.estimate is not None:  # at the control samples, where the estimate was made (held between)
        estimate_error = traces.estimate[::every, i] - traces.pose[::every, i]
        estimate_error[:, 2] = wrap_angle(estimate_error[:, 2])  # a heading is the same 2 pi on
        out["estimate_final_error"] = estimate_error[-1]
        out["estimate_max_abs_error"] = np.nanmax(np.abs(estimate_error), axis=0)
        length = path_length(traces.pose[:, i : i + 1])[0]
        out["position_drift_per_metre"] = float(np.nanmax(np.hypot(*estimate_error[:, :2].T))) / length
        if traces.wheel_angles is not None:  # it senses: the estimate is made from the sensors
            out.update(_drift_parts(traces, i, drive, radius_and_track, every, length, analytic))
    if drive.motor is not None:
        least, most = drive.motor.envelope(traces.wheel_speeds[:, i])
        command = np.clip(traces.torque_command[:, i], -torque_limit, torque_limit)
        outside = np.any((command > most + 1e-9) | (command < least - 1e-9), axis=1)
        out["steps_outside_motor_envelope"] = int(np.count_nonzero(outside))
    return out
