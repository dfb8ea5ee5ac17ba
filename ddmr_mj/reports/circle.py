"""The circle experiment's files: report.json, report.md, traces.npz and the paper's figures beside ours.

Every number and sentence is computed from the :class:`~ddmr_mj.studies.circle.CircleResult`
and its configuration; the computing lives in :mod:`ddmr_mj.studies.circle`. This module writes
the payload and the traces; :mod:`~ddmr_mj.reports.circle_figures` the figures and
:mod:`~ddmr_mj.reports.circle_text` report.md.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

from ddmr_mj.core.realism import RealismConfig, describe_drive
from ddmr_mj.core.schema import to_dict
from ddmr_mj.reports.circle_figures import write_figures
from ddmr_mj.reports.circle_text import markdown
from ddmr_mj.reports.format import write_json, write_npz
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.studies.circle import (
    CircleResult,
    claim_check,
    closed_loop_gaps,
    reaching_times,
    summarize,
)
from ddmr_mj.studies.feasible import feasible_rows

_TRACE_FIELDS = (
    "pose",
    "wheel_speeds",
    "error",
    "command",
    "outer_surface",
    "wheel_reference",
    "torque_command",
    "torque",
    "slip",
    "normal_force",
    "diverged_at",
)


def report_payload(result: CircleResult) -> dict:
    """Everything report.json holds: deterministic for a given configuration and seed."""
    rows = summarize(result)
    feasible = None
    if result.feasible is not None:
        limits = dataclasses.asdict(result.feasible.limits)
        limits.pop("params")
        if math.isinf(limits["no_load_wheel_speed"]):  # a torque source: report.json as it was before the fields
            limits.pop("no_load_wheel_speed")
            limits.pop("wheel_speed_margin")
        feasible = {
            "limits": limits,
            "speed_factor": result.feasible.speed_factor,
            "demand": result.feasible.demand,
            "duration_s": result.config.feasible.duration,
            "rows": feasible_rows(result.config, result.feasible, result.start_rows),
        }
        if result.drive is not None:  # a loop as built: the gains made for it (an ideal report.json is as it was)
            feasible["loop_gains"] = result.feasible.loop_gains
    config = to_dict(result.config)
    if result.config.realism == RealismConfig():  # an ideal run's report.json is as it was before --realism
        config.pop("realism")
    payload = {
        "config": config,
        "timestep_s": result.timestep,
        "torque_limits_Nm": result.torque_limits,
        "grip_torque_Nm": result.grip,
        "disturbance_as_run": dataclasses.asdict(result.disturbance),
        "disturbance_factor": result.disturbance_factor,
        "tyre_friction": result.friction,
        "starts": result.start_rows,
        "params": dataclasses.asdict(result.robot.params),
        "extended_terms": result.extended_terms,
        "assumptions_broken": list(result.robot.assumptions),
        "runs": rows,
        "claim_check": claim_check(rows, result, result.config.outer_laws[0]),
        "reaching_times": reaching_times(result),
        "closed_loop_gaps": closed_loop_gaps(result),
        "feasible": feasible,
    }
    if result.drive is not None:
        payload["as_built"] = describe_drive(result.drive, result.profile)
    return payload


def write_traces(path: pathlib.Path, result: CircleResult) -> None:
    arrays = {
        "time": result.reference.time,
        "reference_pose": result.reference.pose,
        "reference_velocity": result.reference.velocity,
        "disturbance_gaussian": result.gaussian,
        "disturbance_uncertainty": result.uncertainty,
        "starts": result.starts,
    }
    for run in result.runs:
        prefix = f"{run.plant}/{run.torque_setting}/{run.outer}/{run.inner}/"
        for field in _TRACE_FIELDS:
            value = getattr(run.traces, field)
            if value is not None:
                arrays[prefix + field] = value
    write_npz(path, arrays)


def write_report(folder: pathlib.Path, result: CircleResult, *, video: str | None, command: str) -> dict:
    """report.json, traces.npz, the figures and report.md, into ``folder``; returns the payload."""
    payload = report_payload(result)
    write_json(folder / "report.json", payload)
    write_traces(folder / "traces.npz", result)
    figures = write_figures(folder, result)
    text = markdown(result, payload, figures, video=video, command=command)
    (folder / "report.md").write_text(text)
    write_report_html(folder, text, title=f"circle experiment: {result.config.reference.name}", video=video)
    return payload
