"""The grid study's files: grid.json, grid.md and one picture per plant."""

from __future__ import annotations

import dataclasses
import pathlib

from ddmr_mj.core.config import GridConfig
from ddmr_mj.reports import plots
from ddmr_mj.reports.format import number, table, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.incidents import incident_lines, incident_rows
from ddmr_mj.studies.grid import GridResult, grid_rows


def write_grid_report(folder: pathlib.Path, config: GridConfig, results: list[GridResult]) -> dict:
    """grid.json, grid.md, report.html and a map per plant; returns the JSON payload."""
    payload = _payload(config, results)
    write_json(folder / "grid.json", payload)
    pictures = {
        f"{plots.law_name(law)}, {plant}": plots.grid_map(
            folder / _map_name(config, law, plant), results, config, law, plant
        ).name
        for law in config.feasible.names
        for plant in ("mujoco", "analytic")
    }
    runs = sum(len(r.feasible.runs) * len(r.starts) for r in results)
    lines = [
        *_introduction(config, results),
        "",
        *_rows_table(payload["rows"]),
        "",
        *[f"![{plant}]({name})" for plant, name in pictures.items()],
        "",
        *incident_lines(payload["incidents"], runs),
    ]
    (folder / "grid.md").write_text("\n".join(lines))
    write_report_html(folder, "\n".join(lines), title="grid of starts")
    return payload


def _map_name(config: GridConfig, law: str, plant: str) -> str:
    """grid_<plant>.png for the grid's own law; grid_<law>_<plant>.png for the others."""
    if law == config.feasible.names[0]:
        return f"grid_{plant}.png"
    return "grid_" + "".join(c if c.isalnum() else "_" for c in law) + f"_{plant}.png"


def _payload(config: GridConfig, results: list[GridResult]) -> dict:
    return {
        "rows": grid_rows(config, results),
        "starts": [
            {
                "start": r.starts[i, :3],
                "distance_m": r.distance[i],
                "heading_error_rad": r.heading_error[i],
                "converged_at_s": {law: {p: t[i] for p, t in plants.items()} for law, plants in r.converged_at.items()},
            }
            for r in results[:1]
            for i in range(len(r.starts))
        ],
        "converged_at_s": {r.reference: r.converged_at for r in results},
        "disturbance_as_run": dataclasses.asdict(results[0].feasible.disturbance) if results else None,
        "disturbance_factor": results[0].feasible.disturbance_factor if results else None,
        "incidents": [
            row
            for r in results
            for run in r.feasible.runs
            for row in incident_rows({"reference": r.reference, "law": run.law}, run.traces, run.plant, r.starts[:, :3])
            if row["divergence"] or row["mujoco_warnings"]
        ],
    }


def _introduction(config: GridConfig, results: list[GridResult]) -> list[str]:
    return [
        f"# Grid of starts: feasible {config.feasible.laws[0].upper()} cascade on `{config.robot.model}`",
        "",
        f"{len(results[0].starts) if results else 0} starts at rest around the reference's start: distances "
        f"{', '.join(f'{d:g}' for d in config.distances)} reference radii (r = v/omega = "
        f"{config.reference.speed / config.reference.turn_rate:g} m) in {config.bearings} bearings, heading errors "
        f"{', '.join(f'{h:+.3g}' for h in config.heading_errors)} rad. Converged: within {config.feasible.position_tolerance:g} m "
        f"and {config.feasible.heading_tolerance:g} rad of the reference on its own clock by {config.converge_by:g} s and from then "
        f"to the end of the {config.feasible.duration:g} s run. A speed factor below 1 is the one the robot's limits allow "
        "(computed, not chosen).",
        "",
        f"Disturbance: {_disturbance_words(config, results)}.",
    ]


def _rows_table(rows: list[dict]) -> list[str]:
    header = ["reference", "controller", "plant", "speed factor", "converged", "median [s]", "worst [s]"]
    header += ["peak |tau| / motor limit [N m]", "max slip [m/s]"]
    body = [
        [
            r["reference"], plots.law_name(r["law"]), r["plant"], f"{r['speed_factor']:.3g}", f"{r['converged']} / {r['starts']} ({100 * r['converged_fraction']:.1f} %)",
            number(r["median_converged_at_s"], 3), number(r["max_converged_at_s"], 3),
            f"{number(r['max_abs_torque_Nm'], 4)} / {number(r['motor_limit_Nm'], 4)}", number(r["max_slip_after_grace_m_s"], 3),
        ]
        for r in rows
    ]  # fmt: skip
    return table(header, body)


def _disturbance_words(config: GridConfig, results: list[GridResult]) -> str:
    if not results:
        return config.disturbance.describe()
    feasible = results[0].feasible
    words = feasible.disturbance.describe()
    if config.disturbance.scaling != "none":
        words += f" (the configured one x {feasible.disturbance_factor:.4g}, sized by the robot's {config.disturbance.scaling})"
    return words
