"""The circle experiment's figures: the paper's Figs. 4-14 on both plants, beside ours (the grip,
the closed-loop gap, the feasible cascades' paths and errors), each from the
:class:`~ddmr_mj.studies.circle.CircleResult`."""

from __future__ import annotations

import pathlib

import numpy as np

from ddmr_mj.core.config import PLANTS
from ddmr_mj.core.metrics import cumulative_indices
from ddmr_mj.reports import plots
from ddmr_mj.reports.format import pose
from ddmr_mj.studies.circle import (
    CircleResult,
    inner_surface,
)
from ddmr_mj.studies.paper_tables import INDEX_NAMES


def write_figures(folder: pathlib.Path, result: CircleResult) -> dict[str, str]:
    """Figs. 4-14 of the paper on both plants, and ours (grip, closed-loop gap); key -> file name."""
    time = result.reference.time
    figures = {
        "fig04": plots.disturbance(
            folder / "fig04_disturbance.png", time, result.gaussian, result.uncertainty, result.disturbance
        )
    }
    figures.update(_index_figures(folder, result))
    for inner in result.config.inner_laws:
        figures.update(_inner_figures(folder, result, inner))
    figures.update(_path_figures(folder, result))
    figures.update(_contact_figures(folder, result))
    if result.nominal is not None:
        figures["log_errors"] = plots.log_errors(
            folder / "log_errors_paper_law.png",
            "Paper's outer law + GFTSMC, undisturbed analytic plant:\ntheta_e reaches zero in finite time, x_e and y_e decay exponentially",
            result.reference.time,
            result.nominal.error,
            [pose(s) for s in result.start_rows],
        )
    if result.feasible is not None:
        figures.update(_feasible_figures(folder, result))
    return {key: path.name for key, path in figures.items()}


def _feasible_figures(folder, result: CircleResult) -> dict:
    feasible, labels = result.feasible, [pose(s) for s in result.start_rows]
    return {
        "feasible_paths": plots.feasible_paths(
            folder / "feasible_paths.png", feasible.reference.pose[:, :2], feasible, labels
        ),
        "feasible_errors": plots.feasible_errors(
            folder / "feasible_errors.png",
            feasible,
            labels,
            position_tolerance=result.config.feasible.position_tolerance,
            heading_tolerance=result.config.feasible.heading_tolerance,
            grip=float(np.min(result.grip)),
            motor=feasible.limits.motor_torque,
        ),
    }


def _pair(result: CircleResult, inner: str, setting: str = "unlimited"):
    outer = result.config.outer_laws[0]
    return [result.run(plant=p, torque_setting=setting, outer=outer, inner=inner) for p in PLANTS]


def _index_figures(folder, result: CircleResult, start: int = 0) -> dict:
    """Figs. 5 and 6: the running indices of the wheel-speed errors."""
    time, figures = result.reference.time, {}
    for number_, inner in (("05", "gftsmc"), ("06", "smc")):
        if inner not in result.config.inner_laws:
            continue
        panels = [
            (
                f"{name} of wheel error",
                (lambda run, name=name: cumulative_indices(time, run.traces.wheel_speed_error[:, start])[name]),
                ["right", "left"],
            )
            for name in INDEX_NAMES
        ]
        title = f"Fig. {int(number_)}: performance indices of the inner {inner.upper()}, start {pose(result.start_rows[start])}"
        figures[f"fig{number_}"] = plots.time_series(
            folder / f"fig{number_}_performance_index_{inner}.png", title, time, panels, _pair(result, inner), start
        )
    return figures


def file_tag(name: str) -> str:
    """``name`` (a law's, or a MODULE:CLASS of yours) as a part of a file name."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def _inner_figures(folder, result: CircleResult, inner: str, start: int = 0) -> dict:
    """Figs. 7, 8, 9, 11 and 12/13 for one inner law, on both plants."""
    time, runs, outer = result.reference.time, _pair(result, inner), result.config.outer_laws[0]
    tag = "" if inner == "gftsmc" else f"_{file_tag(inner)}"
    name = plots.inner_name(inner)

    def columns(field, column):
        return lambda r: np.column_stack(
            [r.traces.wheel_reference[:, start, column], getattr(r.traces, field)[:, start, column]]
        )

    specs = {
        "fig07": ("tracking_errors", f"Fig. 7: tracking errors, outer {outer}, inner {name}, start {pose(result.start_rows[start])}", [
            ("x_e [m]", lambda r: r.traces.error[:, start, :1], ["x_e"]),
            ("y_e [m]", lambda r: r.traces.error[:, start, 1:2], ["y_e"]),
            ("theta_e [rad]", lambda r: r.traces.error[:, start, 2:], ["theta_e"]),
        ]),
        "fig08": ("wheel_speeds", f"Fig. 8: wheel-speed tracking, inner {name}", [
            ("right [rad/s]", columns("wheel_speeds", 0), ["reference", "actual"]),
            ("left [rad/s]", columns("wheel_speeds", 1), ["reference", "actual"]),
        ]),
        "fig09": ("control_signals", f"Fig. 9: outer-loop control signals, inner {name}", [
            ("v [m/s]", lambda r: r.traces.command[:, start, :1], ["v"]),
            ("omega [rad/s]", lambda r: r.traces.command[:, start, 1:], ["omega"]),
        ]),
        "fig11": ("wheel_speed_errors", f"Fig. 11: wheel-speed errors, inner {name}", [
            ("e [rad/s]", lambda r: r.traces.wheel_speed_error[:, start], ["right", "left"]),
        ]),
    }  # fmt: skip
    figures = {
        f"{key}{tag}": plots.time_series(folder / f"{key}_{stem}{tag}.png", title, time, panels, runs, start)
        for key, (stem, title, panels) in specs.items()
    }
    paper_figure = {"gftsmc": "fig12", "smc": "fig13"}.get(inner)  # the paper's figure, or one of yours
    surface = paper_figure or f"surface{tag}"
    stem = f"{paper_figure}_sliding_surface_{inner}" if paper_figure else f"sliding_surface{tag}"
    figures[surface] = plots.time_series(
        folder / f"{stem}.png",
        f"Fig. {paper_figure[3:]}: inner sliding variable, {name}"
        if paper_figure
        else f"inner sliding variable, {name}",
        time,
        [("s", lambda r: inner_surface(result, r)[:, start], ["right", "left"])],
        runs,
        start,
    )
    return figures


def _path_figures(folder, result: CircleResult) -> dict:
    """Figs. 10 and 14 (XY paths from the paper's starts, unlimited torque) and one per start under the motor limit."""
    outer, figures = result.config.outer_laws[0], {}
    reference_xy = result.reference.pose[:, :2]

    def every_run(setting):
        return [
            result.run(plant=p, torque_setting=setting, outer=outer, inner=i)
            for i in result.config.inner_laws
            for p in PLANTS
        ]

    for number_, index in (("10", 0), ("14", 1)):
        if index < len(result.starts):
            title = f"Fig. {number_}: XY path from {pose(result.start_rows[index])}, unlimited torque"
            figures[f"fig{number_}"] = plots.xy_paths(
                folder / f"fig{number_}_xy_start_{index}.png", title, reference_xy, every_run("unlimited"), index
            )
    motor = every_run("motor")
    for index, start in enumerate(result.start_rows):
        title = f"XY path from {pose(start)}, motor torque limit {result.torque_limits['motor']:.3g} N m"
        figures[f"xy_motor_{index}"] = plots.xy_paths(
            folder / f"xy_motor_start_{index}.png", title, reference_xy, motor, index
        )
    return figures


def _contact_figures(folder, result: CircleResult) -> dict:
    time, outer, inners = result.reference.time, result.config.outer_laws[0], result.config.inner_laws
    mujoco_runs = [
        result.run(plant="mujoco", torque_setting=s, outer=outer, inner=inners[0]) for s in result.torque_limits
    ]
    pairs = [
        (
            f"{plots.inner_name(i)}, {s} torque",
            *[result.run(plant=p, torque_setting=s, outer=outer, inner=i) for p in PLANTS],
        )
        for s in result.torque_limits
        for i in inners
    ]
    labels = [pose(s) for s in result.start_rows]
    radius = result.robot.params.wheel_radius
    return {
        "grip": plots.grip(folder / "grip.png", time, mujoco_runs, labels, radius, result.friction),
        "gap": plots.closed_loop_gap(folder / "closed_loop_gap.png", time, pairs, labels),
    }
