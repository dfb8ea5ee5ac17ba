"""The validation's files: validation.json, validation.md, paths.png and gaps.png."""

from __future__ import annotations

import dataclasses
import pathlib

from ddmr_mj.reports import plots
from ddmr_mj.reports.format import percent, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.incidents import incident_lines, incident_rows
from ddmr_mj.studies.validation import Validation


def write_report(
    folder: pathlib.Path, result: Validation, structure: dict, study: list[dict] | None, budget=None, as_built=None,
    realism: str = "as-built", tyres_applied: bool = False,
) -> dict:  # fmt: skip
    """validation.json, validation.md and the figures, into ``folder``; ``budget``: the gap budget
    (:func:`ddmr_mj.studies.gap_budget.gap_budget`), where it was measured; ``as_built``: the
    robot's as-built profile (:class:`~ddmr_mj.mj.as_built.AsBuilt`) where its DC motor drove the
    wheels (the payload then says so, with the ``realism`` asked for: ``lab`` runs as ``as-built`` in
    an open loop; an ideal run's payload is what it was before)."""
    figures = _figures(folder, result, budget)
    robot = result.robot
    timings = {"mujoco_profiles_wall_s": result.wall_time}
    if study is not None:  # a machine's measure: kept apart, so the results are the same bytes run after run
        timings["study_wall_time_vs_default"] = {row["variant"]: row["wall_time_ratio"] for row in study}
        study = [{key: value for key, value in row.items() if key != "wall_time_ratio"} for row in study]
    write_json(folder / "timings.json", timings)
    worst = 100 * max(row["position_gap_fraction"] for row in result.rows[result.headline])
    payload = {
        "model": str(robot.path),
        "params": dataclasses.asdict(robot.params),
        "joint_terms": dataclasses.asdict(robot.joint_terms),
        "extended_terms": result.extended_terms,
        "headline_model": result.headline,  # the analytic model the report leads with
        "physics_model": result.physics,  # its equations on RK4 (the paper's integration, not MuJoCo's)
        "worst_gap_percent": worst,  # its worst profile [% of path length]
        "assumptions_broken": list(robot.assumptions),
        "model_limits": list(result.model_limits),  # where the contact terms hold, from the robot's numbers
        "timestep_s": robot.timestep,
        "duration_s": result.duration,
        "torque_scale_Nm": result.torque_scale,
        "direction": "forward" if result.direction > 0 else "backward (castor first: the COM trails the axle)",
        "changes_made": list(robot.changes),
        "other_joints": list(robot.other_joints),
        "profiles": {
            p.name: dict(description=p.description, **row)
            for p, row in zip(result.profiles, result.rows[result.headline])
        },
        "incidents": incident_rows_by_profile(result),
        "analytic_variants": {
            model: {p.name: row["position_gap_fraction"] for p, row in zip(result.profiles, rows)}
            for model, rows in result.rows.items()
        },
        "gap_budget": budget,
        "structure": structure,
        "study": study,
        "figures": figures,
    }
    if as_built is not None:
        payload.update(_as_built_payload(as_built, realism, tyres_applied))
    write_json(folder / "validation.json", payload)
    text = _markdown(payload)
    (folder / "validation.md").write_text(text)
    write_report_html(folder, text, title="validation: MuJoCo against the Lagrange model")
    return payload


def incident_rows_by_profile(result: Validation) -> list[dict]:
    """Each profile's run on MuJoCo and on the headline analytic model: its divergence and MuJoCo's warnings."""
    runs = [("mujoco", result.mujoco), (f"analytic ({result.headline})", result.analytic[result.headline])]
    return [
        {"profile": profile.name, **row}
        for plant, traces in runs
        for profile, row in zip(result.profiles, incident_rows({}, traces, plant, [None] * len(result.profiles)))
    ]


def _figures(folder: pathlib.Path, result: Validation, budget: dict | None) -> dict:
    """The report's figures, drawn into ``folder``: figure name -> file name."""
    names = [p.name for p in result.profiles]
    headline = result.analytic[result.headline]
    figures = {
        "paths": plots.validation_paths(folder / "paths.png", names, headline, result.mujoco).name,
        "gaps": plots.validation_gaps(folder / "gaps.png", names, headline, result.mujoco).name,
    }
    if budget is not None:
        figures["gap_budget"] = plots.gap_budget(folder / "gap_budget.png", budget).name
    return figures


def _as_built_payload(as_built, realism: str, tyres_applied: bool) -> dict:
    """What an as-built run adds to validation.json: its realism, its motor with the sources, and
    the profile's tyres (none without) with whether they were applied (``--tyre-contact``)."""
    motor = as_built.motor
    numbers = ("resistance", "motor_constant", "gear", "supply_voltage", "torque_saturation")
    return {
        "realism": realism,
        "motor": {
            "profile": str(as_built.path),
            **{name: getattr(motor, name) for name in numbers},
            "summary": motor.describe(),
            "sources": as_built.sources,
        },
        "profile_scale": "volts",
        "tyres": None
        if as_built.tyre_contact is None
        else {
            "solref": list(as_built.tyre_contact[0]),
            "solimp": list(as_built.tyre_contact[1]),
            "applied": tyres_applied,
        },
    }


def _tyres_lines(tyres: dict | None) -> list[str]:
    """The as-built profile's tyres, and whether this check ran on them."""
    if tyres is None:
        return []
    applied = (
        "applied (`--tyre-contact profile`): the analytic plant has no contact compliance, so the gap holds"
        " the soft contact's sink and creep as well (`docs/as-built.md`)."
    )
    left_out = "not applied: this is the motor's check, on the robot file's contact (`--tyre-contact profile` applies it)."  # fmt: skip
    head = f"Tyres: the profile's contact (solref {tyres['solref']}, solimp {tyres['solimp']}), "
    return [head + (applied if tyres["applied"] else left_out), ""]


def _markdown(payload: dict) -> str:
    motor = payload.get("motor")
    scale = (
        f"voltage scale {payload['torque_scale_Nm']:.4g} V (its torque at rest: the torque scale), driving {payload['direction']}. "
        "Both plants start at rest at the origin and take the same voltage at every step"
        if motor
        else f"torque scale {payload['torque_scale_Nm']:.4g} N m, driving {payload['direction']}. Both plants start at rest at the origin and take the same torque at every step"
    )
    lines = [
        "# Open-loop validation: analytic Lagrange model versus MuJoCo",
        "",
        f"Model `{payload['model']}`, timestep {payload['timestep_s'] * 1e3:g} ms, {payload['duration_s']:g} s per profile, {scale}.",
        "",
    ]
    if motor:
        lines += [
            f"**As built** (`--realism {payload['realism']}`, `{motor['profile']}`): each wheel driven by MuJoCo's `dcmotor` and the "
            f"analytic plant's motor (`ddmr_mj/core/motor.py`), {motor['summary']}. Where each number comes from:",
            "",
            *[f"- {field}: {source}" for field, source in motor["sources"].items()],
            "",
        ]
        lines += _tyres_lines(payload.get("tyres"))
    lines += [
        f"Analytic model: `{payload['headline_model']}`"
        + (
            " ("
            if payload["headline_model"] != "matched"
            else " (integrated with MuJoCo's own scheme at its timestep, "
            "semi-implicit Euler with the rolling held at each step's start: `ddmr_mj/core/matched.py`; of "
        )
        + (
            "the derived Lagrange model with the robot's own terms: " + "; ".join(payload["extended_terms"]) + ")."
            if payload["physics_model"] == "extended"
            else "the derived Lagrange model; the robot adds nothing to it)."
        ),
        "",
        "| profile | path length [m] | max position gap [mm] | gap / path | max heading gap [mrad] | max wheel-speed gap [rad/s] | max slip [mm/s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in payload["profiles"].items():
        lines.append(
            f"| {name} | {row['path_length_m']:.2f} | {row['max_position_gap_m'] * 1e3:.2f} | {percent(row['position_gap_fraction'], 4)} | "
            f"{row['max_heading_gap_rad'] * 1e3:.2f} | {row['max_wheel_speed_gap_rad_s']:.3f} | {row['max_wheel_slip_m_s'] * 1e3:.2f} |"
        )
    lines += ["", "![paths](paths.png)", "", "![gaps](gaps.png)", ""]
    lines += _budget_lines(payload)
    lines += incident_lines(payload["incidents"])
    lines += _structure_lines(payload)
    lines += _robot_lines(payload)
    if payload["study"]:
        lines += _study_lines(payload["study"])
    return "\n".join(lines) + "\n"


def _budget_lines(payload: dict) -> list[str]:
    budget = payload["gap_budget"]
    if budget is None:
        return []
    physics = payload["physics_model"]
    causes = list(budget["causes"])
    lines = [
        "## The gap, explained",
        "",
        f"The total is the gap of the robot's own model (`{physics}`) on RK4 against MuJoCo as the file sets it up. "
        "Each cause is switched off on its own and the gap measured again; a cause's column is the gap that "
        "removes (negative: switching it off added some), the residual is the gap with every cause off at once "
        "(`ddmr_mj/studies/gap_budget.py`):",
        "",
    ]
    lines += [f"- **{name}**: {what}" for name, what in budget["causes"].items()]
    lines += [
        "",
        "| profile | total | " + " | ".join(causes) + " | residual | explained |",
        "|---|---|" + "---|" * len(causes) + "---|---|",
    ]
    for name, row in budget["profiles"].items():
        cells = [percent(row[c], 4) for c in ("total", *causes, "residual")]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {row['explained_share']:.0%} |")
    return lines + ["", "![gap budget](gap_budget.png)", ""] + _sliding_lines(budget.get("sliding"))


def _sliding_lines(sliding: dict | None) -> list[str]:
    """The sliding regime: MuJoCo's gliding measured, and the turn against the model's."""
    lines = [
        "### Sliding tyres: MuJoCo's gliding",
        "",
        "MuJoCo's convex contact model makes a contact that slides move along its normal ('the only way to "
        "initiate slip is to generate some motion in the normal direction', its Computation chapter; "
        "`ddmr_mj/mj/gliding.py` derives the lift-off speed). The robot spun in place to make its tyres slide, "
        "measured:",
        "",
    ]
    if sliding is None:
        return lines + [
            "- spun in place at 1.2 times what its tyres hold at rest, no contact slid (the tyres held).",
            "",
        ]
    if "skipped" in sliding:
        return lines + [f"- {sliding['skipped']}.", ""]
    lines += [f"- {sliding['summary']}.", ""]
    scrub = sliding["regime"] == "scrub"
    lines += _phase_table(sliding, scrub)
    if sliding["diverged_at"] == sliding["diverged_at"]:  # not NaN
        lines += [
            "",
            f"MuJoCo diverged at {sliding['diverged_at']:.3g} s, the robot thrown about: {sliding['diverged_reason']}.",
        ]
    if scrub and sliding["phases"]:
        hops = min(phase["contact_share"] for phase in sliding["phases"]) < 0.9
        lines += [""]
        if sliding["cone"] == "pyramidal":
            lines.append(
                "MuJoCo's pyramidal cone holds a sliding contact's friction to the hull of its edges, |f1| + |f2| <= mu N: "
                "mu N along the contact frame's axes, mu N / sqrt 2 along its diagonals, so the couple is 71-100 % of the "
                "model's mu N w / 2 by the slip's direction; the model turns its limit with the heading the same way"
                " (`TyreScrub.limit_factor`), and what is left is the soft friction's transition into sliding"
                + (", and its contacts hop as well (the gliding)." if hops else " (its contacts stay down).")
            )
        if hops:
            lines.append(
                "The gliding: the model's scrub is the couple mu N w / 2 with the tyres on the floor; MuJoCo's contacts "
                "hop once they slide faster than the lift-off speed, and their couple holds its value only while the "
                "hops are short (the couple and load columns)."
            )
    elif any(phase["sliding_speed"] > 0 for phase in sliding["phases"]):
        lines += [
            "",
            "Where the wheels spin on the floor the model, which holds the tyres to rolling, is outside its domain; "
            "the columns say how far.",
        ]
    return lines + [""]


def _phase_table(sliding: dict, scrub: bool) -> list[str]:
    """The spin's stretches: MuJoCo's sliding, load, couple and yaw rate against the model's."""
    lines = [
        "| spin [s] | sliding speed [mm/s] | contacts carrying load | "
        + ("couple / (mu N w / 2) | " if scrub else "")
        + "MuJoCo's yaw rate at the end [rad/s] | the headline model's | gap |",
        "|---|---|---|" + ("---|" if scrub else "") + "---|---|---|",
    ]
    for phase in sliding["phases"]:
        model, measured = phase["model_yaw_rate"], phase["yaw_rate"]
        gap = f"{100 * (measured - model) / model:+.1f} %" if model else "-"
        couple = f"{abs(phase['couple']) / sliding['model_couple']:.0%} | " if scrub else ""
        lines.append(
            f"| {phase['start']:g}-{phase['end']:g} | {phase['sliding_speed'] * 1e3:.3g} | {phase['contact_share']:.0%} | "
            f"{couple}{measured:.3g} | {model:.3g} | {gap} |"
        )
    return lines


def _structure_lines(payload: dict) -> list[str]:
    structure = payload["structure"]
    lines = [
        "## Which Coriolis term does MuJoCo follow?",
        "",
        f"MuJoCo's joint-space mass matrix and bias forces, projected onto the wheel coordinates through the rolling-constraint "
        f"Jacobian at {structure['states']} random states, against the analytic terms (largest relative error):",
        "",
        f"- wheel-space inertia M: {structure['max_relative_inertia_error']:.1e}",
    ]
    for model, error in structure["max_relative_coriolis_error"].items():
        lines.append(f"- Coriolis `{model}`: {error:.1e}")
    lines += [
        "",
        "Open-loop position gap / path length with each analytic variant: each Coriolis term with ideal joints "
        "and point-contact tyres, and where the robot has joint damping, friction loss, a torque range, "
        "cylinder tyres or a castor with friction, the extended model and each of those terms alone:",
        "",
    ]
    names = list(payload["profiles"])
    lines += ["| analytic variant | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for model, row in payload["analytic_variants"].items():
        lines.append(f"| `{model}` | " + " | ".join(percent(row[n]) for n in names) + " |")
    return lines


def _robot_lines(payload: dict) -> list[str]:
    lines = []
    if payload["changes_made"] or payload["other_joints"]:
        lines += ["", "## What the adapter changed, and the other joints", ""] + [
            f"- {c}" for c in payload["changes_made"] + payload["other_joints"]
        ]
    if payload["assumptions_broken"]:
        lines += ["", "## Assumptions of the analytic model this robot breaks", ""] + [
            f"- {a}" for a in payload["assumptions_broken"]
        ]
    if payload["model_limits"]:
        lines += ["", "## Where the model's contact terms hold, from this robot's numbers", ""] + [
            f"- {a}" for a in payload["model_limits"]
        ]
    return lines


def _study_lines(study: list[dict]) -> list[str]:
    lines = [
        "",
        "## What makes MuJoCo depart from the analytic model",
        "",
        "Each row changes one setting of the shipped model. The gap is the worst profile's, with the ideal "
        "model (derived Coriolis term, point-contact tyres, frictionless castor) and with the extended one "
        "where the setting gives the robot something it adds (cylinder tyres' scrub, castor drag). Contact "
        "settings are those of the wheel and castor geoms, which reach the floor contact through their "
        "contact priority. 'On MuJoCo's scheme' is the robot's own model integrated as MuJoCo integrates it at the "
        "variant's timestep (— where MuJoCo runs RK4, which it does not match). Each variant's wall time against the default's is in `timings.json`.",
        "",
        "| variant | settings | ideal model | extended model | on MuJoCo's scheme | worst profile | max heading gap [mrad] | max slip [mm/s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in study:
        extended = percent(row["max_position_gap_fraction"]) if row["analytic_model"] == "extended" else "same"
        matched = row["matched_max_position_gap_fraction"]
        matched = "—" if matched is None else percent(matched)
        lines.append(
            f"| {row['variant']} | {row['settings']} | {percent(row['ideal_max_position_gap_fraction'])} | {extended} | {matched} | "
            f"{row['worst_profile']} | {row['max_heading_gap_rad'] * 1e3:.2f} | {row['max_wheel_slip_m_s'] * 1e3:.2f} |"
        )
    return lines
