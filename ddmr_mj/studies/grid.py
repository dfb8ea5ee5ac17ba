"""Which starts converge, and how fast: a grid of starts for one feasible cascade on every reference.

The starts lie around the reference's start pose: at each distance (a multiple of the
reference's radius v/omega) in each bearing, with each heading error, at rest. Convergence is the
experiment's: within the position and heading tolerances from some time to the end of the run.
A start counts as converged if it is inside by ``converge_by`` (20 s) in a run that lasts
longer (25 s), so that staying is checked too. Nothing here writes a file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.config import GridConfig
from ddmr_mj.core.metrics import convergence_time
from ddmr_mj.mj.analysis import grip_torque, tyre_friction
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.mj.settings import ModelSettings
from ddmr_mj.studies.feasible import SLIP_GRACE, FeasibleResult, feasible_steps, run_feasible, traction_limits
from ddmr_mj.studies.robots import robot_settings, torque_limits


@dataclasses.dataclass
class GridResult:
    reference: str
    starts: np.ndarray  # (n, 5)
    distance: np.ndarray  # (n,) [m]
    heading_error: np.ndarray  # (n,) [rad]
    feasible: FeasibleResult
    converged_at: dict  # law -> plant -> (n,) [s], inf where not converged


def grid_starts(config: GridConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts (n, 5) at rest, distance (n,) [m], heading error (n,) [rad]) around the reference's start."""
    x0, y0, theta0 = config.reference.start
    radius = config.reference.speed / config.reference.turn_rate
    rows = []
    for distance in config.distances:
        for k in range(config.bearings):
            bearing = theta0 + 2 * np.pi * k / config.bearings
            for heading_error in config.heading_errors:
                x, y = x0 + radius * distance * np.cos(bearing), y0 + radius * distance * np.sin(bearing)
                rows.append((x, y, theta0 - heading_error, 0.0, 0.0, radius * distance, heading_error))
    table = np.array(rows)
    return table[:, :5], table[:, 5], table[:, 6]


def grid_steps(config: GridConfig, timestep: float) -> int:
    return len(config.references) * feasible_steps(config, timestep)


def run_grid(config: GridConfig, *, progress: Callable[[int], None] | None = None) -> list[GridResult]:
    robot = load_robot(config.robot.model, wheels=config.robot.wheels, settings=_settings(config))
    motor = torque_limits(config, robot)["motor"]
    limited = load_robot(config.robot.model, wheels=config.robot.wheels, settings=_settings(config, motor))
    limits = traction_limits(robot, motor, grip_torque(robot), tyre_friction(robot))
    starts, distance, heading_error = grid_starts(config)
    results = []
    for name in config.references:
        one = dataclasses.replace(config, reference=dataclasses.replace(config.reference, name=name))
        feasible = run_feasible(one, limited, limits, lambda reference: starts, progress=progress)
        converged = {law: {} for law in config.feasible.names}
        for run in feasible.runs:
            converged[run.law][run.plant] = convergence_time(
                run.traces.time,
                run.traces.error,
                position_tolerance=config.feasible.position_tolerance,
                heading_tolerance=config.feasible.heading_tolerance,
            )
        results.append(GridResult(name, starts, distance, heading_error, feasible, converged))
    return results


def grid_rows(config: GridConfig, results: list[GridResult]) -> list[dict]:
    """Per reference and plant: share converged, median and worst time, peak torque and slip."""
    rows = []
    for result in results:
        for run in result.feasible.runs:
            times = result.converged_at[run.law][run.plant]
            finite = times[times <= config.converge_by]
            late = run.traces.time >= SLIP_GRACE
            rows.append(
                {
                    "reference": result.reference,
                    "plant": run.plant,
                    "law": run.law,
                    "speed_factor": result.feasible.speed_factor,
                    "starts": len(times),
                    "converged": int(len(finite)),
                    "converged_fraction": len(finite) / len(times),
                    "median_converged_at_s": np.median(finite) if len(finite) else None,
                    "max_converged_at_s": np.max(finite) if len(finite) else None,
                    "max_abs_torque_Nm": np.nanmax(np.abs(run.traces.torque)),
                    "motor_limit_Nm": result.feasible.limits.motor_torque,
                    "max_slip_after_grace_m_s": np.nanmax(run.traces.slip[late])
                    if run.traces.slip is not None
                    else None,
                }
            )
    return rows


def _settings(config: GridConfig, torque_limit: float | None = None) -> ModelSettings:
    """The robot section's overrides (:func:`~ddmr_mj.studies.circle.robot_settings`), with a motor limit."""
    return dataclasses.replace(robot_settings(config), torque_limit=torque_limit)
