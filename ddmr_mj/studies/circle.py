"""The paper's experiment (Sec. 4) on both plants: runs, indices and the rows of the report.

:func:`run_circle` runs every combination of torque setting (``unlimited`` as the paper ran it,
``motor`` within the tyres' grip), outer law, inner law and plant over the starts of an
:class:`~ddmr_mj.core.config.ExperimentConfig`, and returns a :class:`CircleResult`; the
functions below it turn that into the rows of ``report.json``. Nothing here writes a file.
The same configuration gives the same numbers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.budget import sample_count
from ddmr_mj.core.closed_loop import simulate, start_array
from ddmr_mj.core.config import PLANTS, ExperimentConfig
from ddmr_mj.core.controllers import INNER_LAWS, Cascade, finite_reaching_time
from ddmr_mj.core.digital import control_period, start_seeds
from ddmr_mj.core.disturbance import DisturbanceConfig, disturbance_samples, for_robot
from ddmr_mj.core.metrics import indices, path_length, position_gap, reaching_time
from ddmr_mj.core.references import ReferenceSamples, sample_reference
from ddmr_mj.core.stacked import StackedCascade, split_traces
from ddmr_mj.core.traces import Traces, divergence, robot_warnings
from ddmr_mj.mj.analysis import extended_terms, grip_torque, tyre_friction
from ddmr_mj.mj.as_built import loop_as_built
from ddmr_mj.mj.loading import resolve_model
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.studies.feasible import FeasibleResult, feasible_steps, per_run_progress, run_feasible, traction_limits
from ddmr_mj.studies.paper_tables import INDEX_NAMES
from ddmr_mj.studies.plants import make_plant
from ddmr_mj.studies.robots import check_loop, robots_of

REACHING_TOLERANCE = {"theta": 1e-3, "right": 1e-2, "left": 1e-2}  # [rad], [rad/s]


@dataclasses.dataclass
class Run:
    """One batch of closed-loop runs (one per start) sharing plant, laws and torque setting."""

    plant: str
    torque_setting: str  # "unlimited" (as the paper ran it) or "motor"
    torque_limit: float  # [N m]
    outer: str
    inner: str
    traces: Traces

    @property
    def diverged_at(self) -> np.ndarray:
        return self.traces.diverged_at


@dataclasses.dataclass
class CircleResult:
    config: ExperimentConfig
    robot: RobotModel
    timestep: float  # [s]
    starts: np.ndarray  # (n, 5): x, y, theta, v, omega of every start, the on-reference one last
    reference: ReferenceSamples
    gaussian: np.ndarray  # (T, 2) Gaussian disturbance [N m]
    uncertainty: np.ndarray  # (T, 2) rho [N m]
    runs: list[Run]
    nominal: Traces | None  # analytic, paper outer law, GFTSMC, no disturbance: for Eq. (35)
    torque_limits: dict[str, float]  # setting -> wheel torque limit [N m]
    grip: np.ndarray  # mu N R of each wheel at rest [N m]
    friction: float  # tyre-floor sliding friction of the contacts [-]
    disturbance: DisturbanceConfig  # the disturbance as run: the configured one sized for this robot
    disturbance_factor: float  # its factor on the configured N m (1 unless config.disturbance.scaling)
    extended_terms: list[str]  # what the analytic plant adds for this robot besides each setting's torque range
    feasible: FeasibleResult | None = None  # the traction-feasible cascades, under the motor limit
    drive: object = None  # the loop as built (ddmr_mj.core.digital.DigitalDrive); none: ideal
    profile: object = None  # the robot's as-built profile it took its numbers from (ddmr_mj.mj.as_built.AsBuilt)

    def run(self, *, plant: str, torque_setting: str, outer: str, inner: str) -> Run:
        for run in self.runs:
            if (run.plant, run.torque_setting, run.outer, run.inner) == (plant, torque_setting, outer, inner):
                return run
        raise KeyError((plant, torque_setting, outer, inner))

    @property
    def start_rows(self) -> list[list[float]]:
        """The starts as the report lists them: 3 numbers at rest, 5 when moving."""
        return start_rows(self.starts)


def start_rows(starts: np.ndarray) -> list[list[float]]:
    """(n, 5) starts as the report lists them: 3 numbers at rest, 5 when moving."""
    return [[float(v) for v in (s if s[3:].any() else s[:3])] for s in starts]


def experiment_starts(config: ExperimentConfig, reference: ReferenceSamples) -> np.ndarray:
    """(n, 5) starts: the configured ones, then (if asked) one on the reference, moving with it."""
    starts = start_array(config.starts)
    if config.start_on_reference:
        on_reference = np.concatenate([reference.pose[0], reference.velocity[0]])
        starts = np.vstack([starts, on_reference])
    return starts


def total_steps(config: ExperimentConfig, timestep: float) -> int:
    """Robot-steps :func:`run_circle` simulates (for a progress bar)."""
    runs = 2 * len(config.outer_laws) * len(config.inner_laws) * len(PLANTS)
    runs += "gftsmc" in config.inner_laws  # the undisturbed run for Eq. (35)
    return runs * sample_count(config.duration, timestep) + feasible_steps(config, timestep)


def run_circle(
    config: ExperimentConfig,
    *,
    progress: Callable[[int], None] | None = None,
    snapshot_every: int | None = None,
    after_feasible: Callable[[FeasibleResult, RobotModel, list[list[float]]], None] | None = None,
) -> CircleResult:
    """The feasible cascades under the motor limit, then every combination of torque setting x outer
    law x inner law x plant, batched over the starts.

    ``after_feasible(feasible, robot, start_rows)`` is called as soon as the feasible runs are done
    (the circle experiment starts rendering their video then, while the paper's runs go on).
    """
    drive, profile = loop_as_built(config.realism, resolve_model(config.robot.model), config.seed)
    robot, limits, robots = robots_of(config, drive)
    check_loop(config, robot.timestep, drive)
    reference = sample_reference(config.reference, duration=config.duration, timestep=robot.timestep)
    extended = extended_terms(robot, torque_range=False)  # (lines, tyre scrub, castor drags): no setting changes them
    disturbance, disturbance_factor = for_robot(config.disturbance, robot.params)
    gaussian, uncertainty = disturbance_samples(disturbance, reference.time, np.random.default_rng(config.seed))
    starts = experiment_starts(config, reference)
    grip, friction = grip_torque(robot), tyre_friction(robot)
    feasible = None
    if config.feasible.names:
        motor = drive.motor if drive else None
        speed = motor.operating_corner(limits["motor"])[1] if motor else np.inf
        feasible = run_feasible(
            config,
            robots["motor"],
            traction_limits(
                robot,
                limits["motor"],
                grip,
                friction,
                speed,
                motor.no_load_speed if motor else np.inf,
                drive.wheel_speed_resolution(robot.timestep) if motor else 0.0,
            ),  # fmt: skip
            lambda samples: experiment_starts(config, samples),
            progress=progress,
            snapshot_every=snapshot_every,
            drive=drive,
        )
        if after_feasible is not None:
            after_feasible(feasible, robot, start_rows(starts))
    disturbances = gaussian + uncertainty
    paper_runs = _paper_runs(config, robots, limits, reference, starts, disturbances, progress, snapshot_every, extended[1:], drive)  # fmt: skip
    runs = [Run(plant, setting, limits[setting], outer, inner, traces) for (plant, setting, outer, inner), traces in paper_runs]  # fmt: skip
    nominal = _nominal_run(config, robot, reference, starts, progress) if "gftsmc" in config.inner_laws else None
    return CircleResult(
        config, robot, robot.timestep, starts, reference, gaussian, uncertainty, runs, nominal, limits,
        grip, friction, disturbance, disturbance_factor, extended[0], feasible, drive, profile,
    )  # fmt: skip


def _nominal_run(config: ExperimentConfig, robot: RobotModel, reference, starts, progress) -> Traces:
    """The paper's GFTSMC cascade on the undisturbed ideal Lagrange model.

    Eq. (35) is a statement about the paper's law on the undisturbed loop of the paper's own
    (ideal) model: checked on that one, not on the extended model make_plant builds.
    """
    params, timestep = robot.params, robot.timestep
    plant = AnalyticPlant(params, timestep=timestep, batch_size=len(starts), coriolis=config.analytic_coriolis)
    cascade = make_cascade(config, params, "paper", "gftsmc", timestep)
    return simulate(plant, cascade, reference, starts, progress=progress)


def _paper_runs(config, robots, limits, reference, starts, disturbance, progress, snapshot_every, contact_terms, drive):
    """((plant, torque setting, outer, inner), traces) of the paper's cascade, every combination.

    Every law pair of one plant and torque setting runs as one batch (each pair on its own rows);
    the runs come out in the order setting, outer law, inner law, plant.
    """
    params, timestep = robots["unlimited"].params, robots["unlimited"].timestep
    period = control_period(drive, timestep)
    pairs = [(outer, inner) for outer in config.outer_laws for inner in config.inner_laws]
    done = {}
    for setting, limit in limits.items():
        for plant_name in PLANTS:
            is_mujoco = plant_name == "mujoco"
            batch = len(pairs) * len(starts)
            plant = make_plant(
                plant_name, robots[setting], batch, coriolis=config.analytic_coriolis, contact_terms=contact_terms,
                motor=drive.motor if drive else None,
            )  # fmt: skip
            cascade = StackedCascade(
                [make_cascade(config, params, outer, inner, period) for outer, inner in pairs],
                [len(starts)] * len(pairs),
            )
            traces = simulate(
                plant,
                cascade,
                reference,
                np.tile(starts, (len(pairs), 1)),
                disturbance,
                torque_limit=limit,
                measure_contacts=is_mujoco,
                snapshot_every=snapshot_every if is_mujoco else None,
                progress=per_run_progress(progress, len(pairs)),
                drive=drive,
                sensor_seeds=start_seeds(config.seed, len(starts), batch) if drive else None,
            )
            for (outer, inner), part in zip(pairs, split_traces(traces, cascade.sizes)):
                done[plant_name, setting, outer, inner] = part
    for setting in limits:
        for outer, inner in pairs:
            for plant_name in PLANTS:
                yield (plant_name, setting, outer, inner), done[plant_name, setting, outer, inner]


def make_cascade(config: ExperimentConfig, params, outer: str, inner: str, timestep: float) -> Cascade:
    return Cascade.from_names(
        params, outer=outer, inner=inner, period=timestep, outer_config=config.outer, inner_config=config.inner
    )


def inner_surface(result: CircleResult, run: Run) -> np.ndarray:
    """The inner sliding variable (31) or (37) from measured e and its backward difference, (T, B, 2);
    NaN for an inner law of yours that has no ``surface(error, rate)``."""
    error = run.traces.wheel_speed_error
    rate = np.concatenate([np.zeros_like(error[:1]), np.diff(error, axis=0) / result.timestep])
    law = INNER_LAWS[run.inner](result.robot.params, result.config.inner)
    return law.surface(error, rate) if hasattr(law, "surface") else np.full_like(error, np.nan)


def summarize(result: CircleResult) -> list[dict]:
    """The rows of report.json's "runs": one per plant x setting x outer x inner x start."""
    time = result.reference.time
    rows = []
    for run in result.runs:
        traces = run.traces
        wheel_error = traces.wheel_speed_error
        for i, start in enumerate(result.start_rows):
            error = traces.error[:, i]
            signals = {"theta": error[:, 2], "x": error[:, 0], "y": error[:, 1]}
            signals.update(right=wheel_error[:, i, 0], left=wheel_error[:, i, 1])
            row = {
                "plant": run.plant,
                "torque_setting": run.torque_setting,
                "torque_limit_Nm": run.torque_limit,
                "outer": run.outer,
                "inner": run.inner,
                "start": start,
                "indices": {name: indices(time, s) for name, s in signals.items()},
                "final_error": {"x": error[-1, 0], "y": error[-1, 1], "theta": error[-1, 2]},
                "max_abs_torque": list(np.nanmax(np.abs(traces.torque[:, i]), axis=0)),
                "max_abs_torque_command": list(np.nanmax(np.abs(traces.torque_command[:, i]), axis=0)),
                "max_wheel_slip": np.nanmax(traces.slip[:, i]) if traces.slip is not None else 0.0,
                "diverged_at": run.diverged_at[i],
                "divergence": divergence(traces, i, run.plant),
                "mujoco_warnings": robot_warnings(traces, i),
            }
            if traces.normal_force is not None:
                row["time_over_grip_fraction"] = time_over_grip(result, traces, i)
            rows.append(row)
    return rows


def time_over_grip(result: CircleResult, traces: Traces, index: int) -> float | None:
    """Share of live samples where a wheel's applied torque exceeded mu N R at its measured N."""
    capacity = result.friction * traces.normal_force[:, index] * result.robot.params.wheel_radius
    live = np.all(np.isfinite(capacity), axis=-1)  # samples before MuJoCo flagged the run
    over = np.any(np.abs(traces.torque[live, index]) > capacity[live], axis=-1)
    return float(np.mean(over)) if over.size else None


def reaching_times(result: CircleResult) -> list[dict]:
    """Eq. (35) predicted against measured, on the undisturbed analytic run (paper outer law, GFTSMC).

    For each of theta_e (outer loop) and the two wheel-speed errors (inner loop): the initial
    error, the predicted time to reach zero (Eq. (35)), the predicted time to fall below the
    tolerance (Eq. (35) from x(0) minus Eq. (35) from the tolerance), and the measured time after
    which the error stays below the tolerance.
    """
    config, traces = result.config, result.nominal
    if traces is None:
        return []
    time = traces.time
    window = time < max(config.disturbance.start, time[1]) if config.disturbance.std > 0 else np.ones_like(time, bool)
    outer, inner = config.outer, config.inner
    gains = {
        "theta": dict(alpha=outer.alpha, beta=outer.beta, p=outer.p, q=outer.q),
        "right": dict(alpha=inner.alpha, beta=inner.beta, p=inner.p, q=inner.q),
    }
    gains["left"] = gains["right"]
    wheel_error = traces.wheel_speed_error
    rows = []
    for i, start in enumerate(result.start_rows):
        signals = {"theta": traces.error[:, i, 2], "right": wheel_error[:, i, 0], "left": wheel_error[:, i, 1]}
        for name, signal in signals.items():
            tolerance, initial = REACHING_TOLERANCE[name], float(signal[0])
            to_zero = finite_reaching_time(initial, **gains[name])
            to_tolerance = (
                max(to_zero - finite_reaching_time(tolerance, **gains[name]), 0.0) if abs(initial) > tolerance else 0.0
            )
            rows.append(
                {
                    "start": start,
                    "signal": name,
                    "initial_error": initial,
                    "tolerance": tolerance,
                    "predicted_to_zero_s": to_zero,
                    "predicted_to_tolerance_s": to_tolerance,
                    "measured_to_tolerance_s": reaching_time(time[window], signal[window], tolerance=tolerance),
                }
            )
    return rows


def closed_loop_gaps(result: CircleResult) -> list[dict]:
    """Max analytic-vs-MuJoCo position gap of each closed-loop run [m], and the path length [m]."""
    rows = []
    for run in result.runs:
        if run.plant != "analytic":
            continue
        other = result.run(plant="mujoco", torque_setting=run.torque_setting, outer=run.outer, inner=run.inner)
        gap = position_gap(run.traces.pose, other.traces.pose)
        length = path_length(run.traces.pose)
        for i, start in enumerate(result.start_rows):
            rows.append(
                {
                    "torque_setting": run.torque_setting,
                    "outer": run.outer,
                    "inner": run.inner,
                    "start": start,
                    "max_position_gap_m": np.nanmax(gap[:, i]) if np.isnan(other.diverged_at[i]) else None,
                    "path_length_m": length[i],
                    "mujoco_diverged_at": other.diverged_at[i],
                }
            )
    return rows


def claim_check(rows: list[dict], result: CircleResult, outer: str) -> list[dict]:
    """Index by index, per plant, torque setting and start: is GFTSMC's lower than SMC's?"""
    if not {"gftsmc", "smc"} <= set(result.config.inner_laws):
        return []
    checks = []
    for plant in PLANTS:
        for setting in result.torque_limits:
            for start in result.start_rows:
                keys = dict(plant=plant, torque_setting=setting, outer=outer, start=start)
                g, s = find_row(rows, inner="gftsmc", **keys), find_row(rows, inner="smc", **keys)
                wins, losses, compared = 0, {}, 0
                for name in ("theta", "x", "y", "right", "left"):
                    for index in INDEX_NAMES:
                        a, b = g["indices"][name][index], s["indices"][name][index]
                        if not (np.isfinite(a) and np.isfinite(b)):
                            continue
                        compared += 1
                        if a < b:
                            wins += 1
                        else:
                            losses.setdefault(name, []).append(index)
                checks.append({**keys, "gftsmc_lower": wins, "compared": compared, "smc_lower_on": losses})
    return checks


def find_row(rows: list[dict], **keys) -> dict | None:
    """The first row whose fields equal ``keys``."""
    for row in rows:
        if all(row[k] == v for k, v in keys.items()):
            return row
    return None
