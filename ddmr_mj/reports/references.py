"""The references study's files: references.json, references.md and references.png."""

from __future__ import annotations

import pathlib

from ddmr_mj.reports import plots
from ddmr_mj.reports.format import number, pose, table, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.incidents import incident_lines
from ddmr_mj.studies.circle import CircleResult
from ddmr_mj.studies.feasible import feasible_rows
from ddmr_mj.studies.references import reference_rows

_SHOWN = (("analytic", "unlimited", dict(color="tab:blue")), ("mujoco", "motor", dict(color="tab:red", linestyle="--")))


def write_references_report(folder: pathlib.Path, results: list[CircleResult]) -> dict:
    rows = reference_rows(results)
    controllers = [
        dict(row, reference=result.config.reference.name)
        for result in results
        if result.feasible is not None
        for row in feasible_rows(result.config, result.feasible, result.start_rows)
    ]
    payload = {"rows": rows, "controllers": controllers}
    write_json(folder / "references.json", payload)
    plots.reference_grid(folder / "references.png", [_panels(result) for result in results])
    body = [
        [
            r["reference"], r["outer"], r["plant"], r["torque_setting"], pose(r["start"]),
            number(r["final_position_error_m"], 3), number(r["max_position_error_second_half_m"], 3),
        ]
        for r in rows
    ]  # fmt: skip
    header = ["reference", "outer law", "plant", "torque", "start", "final error [m]", "max error, second half [m]"]
    inner = plots.inner_name(results[0].config.inner_laws[0]) if results else ""
    lines = [
        "# Outer laws on four references",
        "",
        f"Inner {inner}; the configured gains and disturbances (`config.json`); starts at rest. Position error "
        "|(x_e, y_e)| [m]; '—' where the run diverged (numerically on the analytic plant, flagged unstable by MuJoCo).",
        "",
        *table(header, body),
        "",
        "![paths](references.png)",
        "",
        "The paper's law converges y_e only while omega_d > 0 (docs/paper-notes.md, note 12); the corrected law "
        "(docs/corrected-outer-law.md) has a Lyapunov function that decreases for any sign of omega_d.",
        "",
        *incident_lines(rows),
        *_controllers_section(controllers),
    ]
    (folder / "references.md").write_text("\n".join(lines))
    write_report_html(folder, "\n".join(lines), title="references experiment")
    return payload


def _controllers_section(rows: list[dict]) -> list[str]:
    """The feasible cascades and controllers of yours asked for (``--controller``), on every reference."""
    if not rows:
        return []
    header = [
        "reference",
        "controller",
        "plant",
        "start",
        "converged at [s]",
        "peak |tau| [N m]",
        "gap to the other plant [m]",
    ]
    body = [
        [r["reference"], plots.law_name(r["law"]), r["plant"], pose(r["start"]), number(r["converged_at_s"], 4)]
        + [number(r["max_abs_torque_Nm"], 3), number(r["max_plant_gap_m"], 3)]
        for r in rows
    ]
    return [
        "",
        "## Feasible cascades and controllers of yours, under the motor limit",
        "",
        "On each reference slowed to what the robot's limits allow; converged: within the feasible tolerances "
        "to the end of the run ('—': never).",
        "",
        *table(header, body),
    ]


def _panels(result: CircleResult) -> list:
    config, row = result.config, []
    for outer in config.outer_laws:
        curves = []
        for plant, setting, style in _SHOWN:
            run = result.run(plant=plant, torque_setting=setting, outer=outer, inner=config.inner_laws[0])
            for i in range(len(result.starts)):
                curves.append(
                    (
                        f"{plant}, {setting} torque, start {i}",
                        run.traces.pose[:, i, :2],
                        dict(style, alpha=1.0 - 0.4 * i),
                    )
                )
        row.append((f"{config.reference.name}: {outer} outer law", result.reference.pose[:, :2], curves))
    return row
