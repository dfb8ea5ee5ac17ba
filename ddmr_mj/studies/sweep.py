"""A sweep's batch of runs, run: the robot rebuilt from its file and settings, one plant and one
cascade for the batch, one row per run. Nothing here writes a file.

:func:`run_batch` is what a worker executes for a :class:`~ddmr_mj.core.sweep_plan.BatchTask`.
It rebuilds the MuJoCo model from the robot's path and settings (cached per process), so no
``MjModel``, renderer or GL context crosses processes. A run that diverges is a row with status
``diverged``; a batch that raises is rerun run by run, and a run that raises on its own is a row
with status ``error`` and the exception as its reason: a failure never stops the sweep.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ddmr_mj.core.config import CONTROLLER, SweepConfig
from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.digital import check_timing, control_period
from ddmr_mj.core.disturbance import disturbance_samples, for_robot
from ddmr_mj.core.feasible import FEASIBLE_LAWS
from ddmr_mj.core.metrics import wrap_angle
from ddmr_mj.core.plugins import make_controller
from ddmr_mj.core.references import sample_reference
from ddmr_mj.core.schema import from_dict, with_overrides
from ddmr_mj.core.summary import INDEX_NAMES, SIGNALS, RunSummaries, summarize
from ddmr_mj.core.sweep_plan import (
    BatchTask,
    RunSpec,
    controller_params,
    parse_model_error,
    point_overrides,
    seed_sequences,
)
from ddmr_mj.mj.analysis import controlled_robot, extended_terms, grip_torque, settled, tyre_friction, wheel_contacts
from ddmr_mj.mj.as_built import loop_as_built, settings_for_drive
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.mj.settings import ModelSettings
from ddmr_mj.studies.feasible import (
    SLIP_GRACE,
    bounded_for_loop,
    compensated_scrub,
    feasible_reference,
    traction_limits,
)
from ddmr_mj.studies.plants import make_plant
from ddmr_mj.studies.robots import torque_limits


def index_column(signal: str, name: str) -> str:
    return f"{name}_{signal}"


# Every row's columns, in order (the table's schema): what identifies the run, then what it measured.
KEY_COLUMNS = (
    "run_id", "status", "reason", "point", "model_error", "reference", "cascade", "law", "plant",
    "start_index", "start_x", "start_y", "start_theta", "start_v", "start_omega",
    "initial_position_error", "initial_heading_error", "seed_index", "speed_factor",
)  # fmt: skip
MEASURE_COLUMNS = (
    tuple(index_column(s, n) for s in SIGNALS for n in INDEX_NAMES)
    + ("final_error_x", "final_error_y", "final_error_theta", "converged_at", "peak_torque", "time_over_grip")
    + ("peak_slip", "torque_variation", "torque_energy", "diverged_at")
)
COLUMNS = KEY_COLUMNS + MEASURE_COLUMNS


@dataclasses.dataclass(frozen=True)
class _Setup:
    """What the runs of one batch key share."""

    robot: object  # RobotModel with the actuators' limit of the cascade
    reference: object  # ReferenceSamples
    make_cascade: object  # () -> cascade
    torque_limit: float
    speed_factor: float
    grip_coefficient: np.ndarray  # mu R per wheel [m]
    static_load: np.ndarray  # N per wheel at rest [N]
    disturbance: object  # DisturbanceConfig sized for the robot
    drive: object = None  # the loop as built (ddmr_mj.core.digital.DigitalDrive); none: ideal


@functools.lru_cache(maxsize=8)
def _robot(model: str, wheels: tuple[str, str], settings: ModelSettings):
    return load_robot(model, wheels=wheels, settings=settings)


@functools.lru_cache(maxsize=8)
def _contact_terms(model: str, wheels: tuple[str, str], settings: ModelSettings):
    """(tyre scrub, castor drags, motor limit, traction limits, mu R per wheel, static loads) of the robot."""
    robot = _robot(model, wheels, settings)
    contacts = wheel_contacts(robot, settled(robot))
    grip_coefficient = np.array([c.friction[0] for c in contacts]) * robot.params.wheel_radius
    static_load = np.array([c.normal_force for c in contacts])
    _, scrub, castors = extended_terms(robot)
    return scrub, castors, grip_coefficient, static_load, grip_torque(robot), tyre_friction(robot)


def check_controllers(config: SweepConfig, robot, grip: np.ndarray) -> None:
    """Each controller of yours made for ``robot`` and called once at t = 0 (a dry call), so that
    a broken one is refused in one line before any run; each worker makes its own afterwards."""
    limit = torque_limits(config, robot, grip)["motor"]
    for spec in config.feasible.controllers:
        make_controller(
            spec, controlled_robot(robot, limit, grip=grip), robot.timestep, config.feasible.settings_of(spec)
        )


def check_loop(point: SweepConfig, timestep: float) -> None:
    """The loop of a sweep point (its ``realism``) against the physics step ``timestep`` [s] and its
    runs' lengths: a period that is not a whole number of steps, or a delay longer than a run, is a
    one-line error before any run (in a run it would be a failed row, read as not converging)."""
    drive, _ = loop_as_built(point.realism, resolve_model(point.robot.model))
    if drive is not None:
        lengths = {"paper": point.duration, "feasible": point.feasible.duration}
        check_timing(drive, timestep, min([lengths[c] for c in point.cascades if c in lengths] or [point.duration]))


def sweep_point(config: SweepConfig, run: RunSpec) -> SweepConfig:
    """The configuration of ``run``'s point: its ``vary`` values applied."""
    return with_overrides(config, point_overrides(config, run.point)) if run.point else config


def plant_settings(config: SweepConfig) -> ModelSettings:
    """The MuJoCo robot's settings at a sweep point: its timestep, tyres and contacts, for the batched plant."""
    contact = config.contact
    return ModelSettings(
        timestep=config.robot.timestep,
        wheel_shape=config.robot.wheel_shape,
        wheel_friction=contact.wheel_friction,
        castor_friction=contact.castor_friction,
        solref=contact.solref,
        solimp=contact.solimp,
        noslip_iterations=contact.noslip_iterations,
        integrator=contact.integrator,
        warmstart=False,
        contact_sensors=True,
    )


def _setup(config: SweepConfig, run: RunSpec) -> tuple[_Setup, tuple]:
    model, wheels = config.robot.model, tuple(config.robot.wheels)
    drive, _ = loop_as_built(config.realism, resolve_model(model))
    settings = settings_for_drive(plant_settings(config), drive)
    robot = _robot(model, wheels, settings)
    scrub, castors, grip_coefficient, static_load, grip, friction = _contact_terms(model, wheels, settings)
    params, timestep = robot.params, robot.timestep
    period = control_period(drive, timestep)
    controller = controller_params(params, run.model_error)
    inner_config = config.inner
    if run.model_error.startswith("coriolis="):
        inner_config = dataclasses.replace(inner_config, coriolis=parse_model_error(run.model_error)[1])
    reference_config = dataclasses.replace(config.reference, name=run.reference)
    disturbance, _ = for_robot(config.disturbance, params)
    if run.cascade == "paper":
        reference = sample_reference(reference_config, duration=config.duration, timestep=timestep)
        limit, factor = torque_limits(config, robot, grip)[config.paper_torque], 1.0

        def make_cascade():
            return Cascade.from_names(
                controller,
                outer=config.outer_law,
                inner=run.law,
                period=period,
                outer_config=config.outer,
                inner_config=inner_config,
            )

        plant_robot, limit, _ = _limited(model, wheels, robot, settings, limit, drive)
    else:  # the feasible cascade, or one of yours on its reference
        motor_limit = torque_limits(config, robot, grip)["motor"]
        plant_robot, limit, top_speed = _limited(model, wheels, robot, settings, motor_limit, drive)
        no_load = drive.motor.no_load_speed if drive is not None and drive.motor is not None else math.inf
        motor_line = math.isfinite(top_speed)  # a DC motor's envelope, with the measurement's margin
        limits = traction_limits(
            robot, limit, grip, friction, top_speed, no_load if motor_line else math.inf,
            drive.wheel_speed_resolution(timestep) if motor_line else 0.0,
        )  # fmt: skip
        _, function, reference = feasible_reference(reference_config, limits, config.feasible.duration, timestep)
        factor = float(getattr(function, "speed_factor", 1.0))

        def make_cascade():
            if run.cascade == CONTROLLER:  # imported again in each worker
                told = controlled_robot(robot, limit, grip=grip, params=controller)
                return make_controller(run.law, told, period, config.feasible.settings_of(run.law))
            feasible = config.feasible
            bounded = bounded_for_loop(feasible.bounded, drive, timestep)
            scrub_moment = compensated_scrub(scrub, drive)
            return FEASIBLE_LAWS[run.law](
                controller, limits, function, period, feasible.governor, bounded, scrub_moment
            )

    setup = _Setup(plant_robot, reference, make_cascade, limit, factor, grip_coefficient, static_load, disturbance)
    return dataclasses.replace(setup, drive=drive), (scrub, castors)


def _limited(model: str, wheels: tuple[str, str], robot, settings: ModelSettings, limit: float, drive):
    """(the robot with its actuators limited to ``limit`` [N m], the limit, the wheels' top speed
    [rad/s]); with a DC motor on its wheels, the robot as it is and the motor's operating corner
    under ``limit`` (:meth:`~ddmr_mj.core.motor.DCMotor.operating_corner`)."""
    if math.isinf(limit):  # unlimited (a motor's own supply is then its only limit, as in the circle's)
        return robot, limit, math.inf
    if drive is not None and drive.motor is not None:
        return (robot, *drive.motor.operating_corner(limit))
    return _robot(model, wheels, dataclasses.replace(settings, torque_limit=limit)), limit, math.inf


def _plant(config: SweepConfig, setup: _Setup, contact_terms, run: RunSpec, batch: int, nthread: int):
    return make_plant(
        run.plant, setup.robot, batch, coriolis=config.analytic_coriolis, contact_terms=contact_terms,
        rollout=True, nthread=nthread, motor=setup.drive.motor if setup.drive is not None else None,
    )  # fmt: skip


def _disturbances(config: SweepConfig, setup: _Setup, runs) -> np.ndarray:
    """(T, batch, 2) [N m]: each run's disturbance, drawn from its seed's SeedSequence."""
    seeds, _ = seed_sequences(config)
    time = setup.reference.time
    columns = []
    for run in runs:
        gaussian, rho = disturbance_samples(setup.disturbance, time, np.random.default_rng(seeds[run.seed_index]))
        columns.append(gaussian + rho)
    return np.stack(columns, axis=1)


def _sensor_seeds(config: SweepConfig, runs) -> list[np.random.SeedSequence]:
    """Each run's sensors' seed: a child of its disturbance seed's SeedSequence, its own stream (so a
    run's noise depends on its seed, never on the batch it runs in)."""
    seeds, _ = seed_sequences(config)
    return [np.random.SeedSequence(seeds[run.seed_index].entropy, spawn_key=(*seeds[run.seed_index].spawn_key, 21)) for run in runs]  # fmt: skip


TRACE_FIELDS = ("pose", "wheel_speeds", "torque", "error", "wheel_reference", "slip", "normal_force")


def run_batch(task: BatchTask) -> list[dict]:
    """One row per run of ``task`` (:data:`COLUMNS`), in its order; failures are rows too."""
    return run_batch_traces(task)[0]


def run_batch_traces(task: BatchTask) -> tuple[list[dict], dict | None]:
    """(the rows of :func:`run_batch`, and where the configuration asks for them the traces:
    ``time`` (T,), ``run_id`` (B,) and each of :data:`TRACE_FIELDS` (T, B, ...), and with ``paths``
    ``path`` (B, K, 2) and ``path_time`` (K,); ``None`` otherwise or if the batch had to be rerun
    run by run).

    MuJoCo's warnings are not printed (hundreds of diverging runs would bury the progress bar):
    an unstable state, the warning that matters, makes its run's row ``diverged`` with the time.
    """
    import mujoco

    mujoco.set_mju_user_warning(lambda message: None)
    try:
        config = from_dict(SweepConfig, task.config)
        try:
            return _run_together(config, task.runs, task.nthread)
        except Exception:
            return [row for run in task.runs for row in _run_alone(config, run)], None
    finally:
        mujoco.set_mju_user_warning(None)


def _run_alone(config: SweepConfig, run: RunSpec) -> list[dict]:
    try:
        return _run_together(config, (run,), 1)[0]
    except Exception as error:
        return [_failed_row(config, run, error)]


def _failed_row(config: SweepConfig, run: RunSpec, error: Exception) -> dict:
    import traceback

    where = traceback.extract_tb(error.__traceback__)[-1]
    reason = f"{type(error).__name__}: {' '.join(str(error).split())}"[:500] + f" ({where.name}, line {where.lineno})"
    row = _key_row(config, run, speed_factor=math.nan)
    row.update({name: math.nan for name in MEASURE_COLUMNS}, status="error", reason=reason)
    return row


def batch_inputs(config: SweepConfig, runs, nthread: int = 1) -> tuple:
    """(the sweep point, its :class:`_Setup`, the plant, the starts (B, 5), the disturbances (T, B, 2)
    [N m]) of one batch of ``runs`` (of one batch key), as :func:`run_batch` runs it."""
    first = runs[0]
    point = sweep_point(config, first)
    setup, contact_terms = _setup(point, first)
    plant = _plant(point, setup, contact_terms, first, len(runs), nthread)
    return point, setup, plant, np.array([run.start for run in runs]), _disturbances(point, setup, runs)


def _run_together(config: SweepConfig, runs, nthread: int) -> list[dict]:
    first = runs[0]
    point, setup, plant, starts, disturbance = batch_inputs(config, runs, nthread)
    try:
        summary = summarize(
            plant,
            setup.make_cascade(),
            setup.reference,
            starts,
            disturbance,
            torque_limit=setup.torque_limit,
            grip_coefficient=setup.grip_coefficient,
            static_load=setup.static_load,
            position_tolerance=point.feasible.position_tolerance,
            heading_tolerance=point.feasible.heading_tolerance,
            slip_grace=SLIP_GRACE,
            measure_contacts=first.plant == "mujoco",
            record_traces=config.traces,
            path_every=_path_every(setup.reference.time) if config.paths else 0,
            drive=setup.drive,
            sensor_seeds=_sensor_seeds(config, runs) if setup.drive is not None else None,
        )
    finally:
        if hasattr(plant, "close"):
            plant.close()
    rows = [_row(point, run, i, summary, setup.speed_factor) for i, run in enumerate(runs)]
    traces = None
    if summary.traces is not None or summary.path is not None:
        traces = {"run_id": np.array([run.run_id for run in runs])}
    if summary.traces is not None:
        traces["time"] = summary.traces.time
        traces.update(
            {name: getattr(summary.traces, name) for name in TRACE_FIELDS if getattr(summary.traces, name) is not None}
        )
    if summary.path is not None:
        every = _path_every(setup.reference.time)
        traces.update(path=summary.path, path_time=setup.reference.time[::every])
    return rows, traces


PATH_PERIOD = 0.1  # [s] between the samples of a run's path (--paths)


def _path_every(time: np.ndarray) -> int:
    """Samples between two points of a kept path: :data:`PATH_PERIOD` on the run's time grid."""
    return max(1, round(PATH_PERIOD / (time[1] - time[0]))) if len(time) > 1 else 1


def _key_row(config: SweepConfig, run: RunSpec, *, speed_factor: float) -> dict:
    x0, y0, theta0 = config.reference.start
    x, y, theta, v, omega = run.start
    return {
        "run_id": run.run_id,
        "status": "ok",
        "reason": "",
        "point": ";".join(f"{field}={value}" for field, value in run.point),
        "model_error": run.model_error,
        "reference": run.reference,
        "cascade": run.cascade,
        "law": run.law,
        "plant": run.plant,
        "start_index": run.start_index,
        "start_x": x,
        "start_y": y,
        "start_theta": theta,
        "start_v": v,
        "start_omega": omega,
        "initial_position_error": math.hypot(x - x0, y - y0),
        "initial_heading_error": float(wrap_angle(np.array(theta0 - theta))),
        "seed_index": run.seed_index,
        "speed_factor": speed_factor,
    }


def _row(config: SweepConfig, run: RunSpec, i: int, summary: RunSummaries, speed_factor: float) -> dict:
    row = _key_row(config, run, speed_factor=speed_factor)
    for signal in SIGNALS:
        for name in INDEX_NAMES:
            row[index_column(signal, name)] = float(summary.indices[signal][name][i])
    row.update(
        final_error_x=float(summary.final_error[i, 0]),
        final_error_y=float(summary.final_error[i, 1]),
        final_error_theta=float(summary.final_error[i, 2]),
        converged_at=float(summary.converged_at[i]),
        peak_torque=float(summary.peak_torque[i]),
        time_over_grip=float(summary.time_over_grip[i]),
        peak_slip=float(summary.peak_slip[i]),
        torque_variation=float(summary.torque_variation[i]),
        torque_energy=float(summary.torque_energy[i]),
        diverged_at=float(summary.diverged_at[i]),
    )
    if not math.isnan(row["diverged_at"]):
        row["status"] = "diverged"
        row["reason"] = (
            f"the {run.plant} plant diverged at t = {row['diverged_at']:.4g} s: {summary.diverged_reason[i]}"
        )
    return row
