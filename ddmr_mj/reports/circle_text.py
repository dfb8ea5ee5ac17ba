"""The circle experiment's report.md: its findings, Tables 2 and 3 beside the paper's, the
feasible cascades, the paper's claims checked, where the plants part ways and the divergences,
every sentence computed from the :class:`~ddmr_mj.studies.circle.CircleResult` and its payload."""

from __future__ import annotations

import numpy as np

from ddmr_mj.reports import plots
from ddmr_mj.reports.as_built import as_built_lines
from ddmr_mj.reports.format import number, pose, table
from ddmr_mj.reports.incidents import incident_lines
from ddmr_mj.studies.circle import (
    CircleResult,
    find_row,
)
from ddmr_mj.studies.paper_tables import INDEX_NAMES, PAPER_TABLE2, PAPER_TABLE3


def _analytic_plant_words(result: CircleResult) -> str:
    params = result.robot.params
    words = (
        f"Analytic plant: Table 1's symbols read off the MJCF (m_c {params.chassis_mass:.4g} kg, m_w {params.wheel_mass:.4g} kg, "
        f"I_c {params.chassis_yaw_inertia:.4g} kg m^2, I_w {params.wheel_spin_inertia:.4g} kg m^2, R {params.wheel_radius:.4g} m, "
        f"L {params.half_track:.4g} m, a {params.com_offset:+.4g} m)"
    )
    words += "; each torque setting's range applies to both plants"
    if result.extended_terms:
        return words + "; extended with " + "; ".join(result.extended_terms) + "."
    return words + "; the robot adds nothing else to the ideal model."


def _disturbance_words(result: CircleResult) -> str:
    words = result.disturbance.describe()
    if result.config.disturbance.scaling != "none":
        words += (
            f" (the configured one x {result.disturbance_factor:.4g}, sized by the robot's "
            f"{result.config.disturbance.scaling})"
        )
    return words


def markdown(result: CircleResult, payload: dict, figures: dict[str, str], *, video: str | None, command: str) -> str:
    config = result.config
    lines = [
        f"# Cascaded GFTSMC / SMC on a differential-drive robot: {config.reference.name} reference",
        "",
        f"Reproduce with `{command}` (or `--config` with this folder's `config.json`). Outer law `{config.outer_laws[0]}`; "
        f"timestep {result.timestep * 1e3:g} ms; {config.duration:g} s; seed {config.seed}; {_disturbance_words(result)}. "
        "Two torque settings: **unlimited** (as the paper ran it) and "
        f"**motor** (|tau| <= {result.torque_limits['motor']:.3g} N m per wheel, within the tyres' grip of "
        f"{float(np.min(result.grip)):.3g} N m at rest).",
        "",
        _analytic_plant_words(result),
        "",
    ]
    if video:
        lines += [f"Video of the MuJoCo runs: [{video}]({video}).", ""]
    lines += ["## Findings", "", *_findings(result, payload), ""]
    lines += as_built_lines(payload)
    lines += _feasible_lines(result, payload)
    lines += _tables(result, payload["runs"], (payload["feasible"] or {}).get("rows", []))
    lines += _claim_lines(payload["claim_check"])
    lines += _reaching_lines(payload["reaching_times"])
    lines += _parting_lines(result, payload)
    lines += incident_lines(payload["runs"] + (payload["feasible"] or {}).get("rows", []))
    lines += ["## Figures", ""] + [line for key, name in figures.items() for line in (f"![{key}]({name})", "")]
    lines += ["## Where our numbers differ from the paper's, and why", "", *_differences(result, payload), ""]
    return "\n".join(lines) + "\n"


def _tables(result: CircleResult, rows: list[dict], feasible: list[dict]) -> list[str]:
    config, outer, start0 = result.config, result.config.outer_laws[0], result.start_rows[0]
    duration = config.feasible.duration
    sources = [
        ("ours, analytic", "analytic", "unlimited"),
        ("ours, MuJoCo", "mujoco", "unlimited"),
        ("ours, MuJoCo, motor limit", "mujoco", "motor"),
        ("ours, analytic, motor limit", "analytic", "motor"),
    ]

    def one(title, names, paper_table):
        header = ["source", "inner"] + [f"{n} {i}" for n in names for i in INDEX_NAMES]
        body = []
        for inner in config.inner_laws:
            if inner in paper_table:  # the paper's numbers beside the paper's laws only
                body.append(
                    ["paper", inner.upper()] + [number(paper_table[inner][n][k]) for n in names for k in range(3)]
                )
            for label, plant, setting in sources:
                row = find_row(rows, plant=plant, torque_setting=setting, outer=outer, inner=inner, start=start0)
                body.append(
                    [label, plots.inner_name(inner)]
                    + [number(row["indices"][n][i]) for n in names for i in INDEX_NAMES]
                )
            body += _feasible_index_rows(feasible, inner, names, start0, duration)
        body += _feasible_index_rows(feasible, "kanayama", names, start0, duration)
        return [f"### {title}", "", *table(header, body), ""]

    return [
        f"## Tables 2 and 3, start {pose(start0)} (the paper's Figs. 7 and 10)",
        "",
        f"Indices over the whole run ({config.duration:g} s; the feasible cascades' runs last {duration:g} s) of the posture "
        "errors (12) and the wheel-speed errors. '—' marks a run MuJoCo flagged unstable (its state is gone from then on).",
        "",
        *one("Table 2: outer loop (theta_e [rad], x_e [m], y_e [m])", ("theta", "x", "y"), PAPER_TABLE2),
        *one("Table 3: inner loop (wheel-speed error [rad/s])", ("right", "left"), PAPER_TABLE3),
    ]


def _feasible_index_rows(feasible: list[dict], law: str, names, start, duration: float) -> list[list[str]]:
    out = []
    for plant in ("analytic", "mujoco"):
        row = find_row(feasible, law=law, plant=plant, start=start)
        if row is not None:
            label = f"ours, {plots.law_name(law)}, {'MuJoCo' if plant == 'mujoco' else 'analytic'}, motor limit, {duration:g} s"
            out.append(
                [label, "—" if law == "kanayama" else law.upper()]
                + [number(row["indices"][n][i]) for n in names for i in INDEX_NAMES]
            )
    return out


def _feasible_lines(result: CircleResult, payload: dict) -> list[str]:
    """The feasible cascades: what the limits are, how long convergence took, torque against grip, the plant gap."""
    feasible = payload["feasible"]
    if feasible is None:
        return []
    limits, config = feasible["limits"], result.config.feasible
    body = [
        [
            plots.law_name(r["law"]), r["plant"], pose(r["start"]), number(r["converged_at_s"], 4),
            f"{number(r['max_abs_torque_Nm'], 3)} ({number(r['max_abs_torque_Nm'] / float(np.min(result.grip)), 2)})",
            number(r["max_slip_after_grace_m_s"], 3), number(r["max_plant_gap_m"], 3),
            number(np.hypot(*r["final_error"][:2]), 2),
        ]
        for r in feasible["rows"]
    ]  # fmt: skip
    header = ["cascade", "plant", "start", "converged at [s]", "peak |tau| [N m] (/ grip)", "max slip after 0.1 s [m/s]",
              "max gap between the plants [m]", "final position error [m]"]  # fmt: skip
    factor, demand = feasible["speed_factor"], feasible["demand"]
    need = (
        f"at full speed it needs {demand['peak_torque_Nm']:.3g} N m of wheel torque (budget {demand['torque_budget_Nm']:.3g}) "
        f"and {demand['peak_lateral_acceleration_m_s2']:.3g} m/s^2 of lateral acceleration (budget {demand['lateral_budget_m_s2']:.3g})"
    )
    speed = (
        f"at the configured speed ({need})"
        if factor >= 1
        else f"slowed to {factor:.3g} of the configured speed: {need}"
    )
    yours = (
        [
            f"Controllers of yours run beside them on the same reference, under the same motor limit: {', '.join(config.controllers)}.",
            "",
        ]
        if config.controllers
        else []
    )
    return [
        "## The paper's experiment within the robot's traction: feasible cascades",
        "",
        *yours,
        "The paper's cascade asks for far more torque than the tyres carry (above). The feasible cascades "
        "(`docs/feasible-cascade.md`) keep its structure (a sliding-surface outer law with fractional powers, an inner "
        "wheel-speed GFTSMC or SMC) with the limits designed in: a governor plans a motion the robot can realise and the "
        "bounded laws track it; errors are measured against the reference on its own clock. Limits derived from the robot: "
        f"motor {limits['motor_torque']:.3g} N m, grip {limits['grip_torque']:.3g} N m, |dv/dt| <= {limits['max_acceleration']:.3g} m/s^2, "
        f"|domega/dt| <= {limits['max_yaw_acceleration']:.3g} rad/s^2, lateral {limits['lateral_acceleration']:.3g} m/s^2. "
        f"The reference runs {speed}. 'converged at': from then on within {config.position_tolerance:g} m and "
        f"{config.heading_tolerance:g} rad to the end of the {config.duration:g} s run (inf: not converged).",
        "",
        *table(header, body),
        "",
    ]


def _claim_lines(checks: list[dict]) -> list[str]:
    if not checks:
        return []
    body = []
    for check in checks:
        lost = "; ".join(f"{name} ({', '.join(i)})" for name, i in check["smc_lower_on"].items()) or "none"
        compared = check["compared"]
        cell = f"{check['gftsmc_lower']} of {compared}" if compared else "not comparable (a run went unstable)"
        body.append([check["plant"], check["torque_setting"], pose(check["start"]), cell, lost if compared else "—"])
    return [
        "### Does GFTSMC beat SMC on every index?",
        "",
        *table(["plant", "torque", "start", "GFTSMC lower", "SMC lower on"], body),
        "",
        "What decides the comparison (mechanisms; the table says where each applies in this run):",
        "",
        "- Without a torque limit SMC's eta sign(e) term (Eq. (40)) chatters with an amplitude of about eta dt in wheel speed, which "
        "every index integrates; that is where GFTSMC, which has no switching term, comes out lower.",
        "- With a torque limit the chattering is capped by the limit, while the switching term keeps rejecting the disturbance at full "
        "authority; the GFTSMC of Eq. (34) rejects it only through alpha e + beta sig(e)^(q/p). Where only the disturbances act (a run "
        "that starts on the reference) this favours SMC.",
        "- Where a run does not converge under the limit (see the XY figures) its indices compare two failures and say little about "
        "either law.",
        "",
    ]


def _reaching_lines(rows: list[dict]) -> list[str]:
    body = [
        [
            pose(r["start"]), r["signal"], f"{r['initial_error']:.4g}", f"{r['tolerance']:g}",
            f"{r['predicted_to_zero_s']:.3f}", f"{r['predicted_to_tolerance_s']:.3f}", number(r["measured_to_tolerance_s"], 3),
        ]
        for r in rows
    ]  # fmt: skip
    header = [
        "start",
        "signal",
        "initial error",
        "tolerance",
        "Eq. (35) to zero [s]",
        "Eq. (35) to tolerance [s]",
        "measured [s]",
    ]
    return [
        "## Finite reaching time, Eq. (35)",
        "",
        "On the undisturbed analytic plant with the paper's outer law and the GFTSMC (unlimited torque). 'to tolerance' is "
        "Eq. (35) from the initial error minus Eq. (35) from the tolerance, which is what the measurement can see.",
        "",
        *table(header, body),
        "",
    ]


def _parting_lines(result: CircleResult, payload: dict) -> list[str]:
    outer, body = result.config.outer_laws[0], []
    for row in payload["runs"]:
        if row["plant"] != "mujoco" or row["outer"] != outer:
            continue
        keys = dict(torque_setting=row["torque_setting"], outer=outer, inner=row["inner"], start=row["start"])
        gap = find_row(payload["closed_loop_gaps"], **keys)
        command, applied = row["max_abs_torque_command"], row["max_abs_torque"]
        body.append([
            row["torque_setting"], plots.inner_name(row["inner"]), pose(row["start"]),
            f"{number(command[0], 3)}, {number(command[1], 3)}", f"{number(applied[0], 3)}, {number(applied[1], 3)}",
            number(row["max_wheel_slip"], 3), f"{number(100 * row['time_over_grip_fraction'], 3)} %",
            number(row["diverged_at"], 4), number(gap["max_position_gap_m"], 3), number(gap["path_length_m"], 3),
        ])  # fmt: skip
    header = [
        "setting", "inner", "start", "max |command| r, l [N m]", "max applied r, l [N m]", "max slip [m/s]",
        "time over grip", "MuJoCo unstable at [s]", "max closed-loop gap [m]", "path length [m]",
    ]  # fmt: skip
    return [
        "## Where MuJoCo and the analytic model part ways",
        "",
        *table(header, body),
        "",
        "'time over grip': share of samples where a wheel's applied torque exceeded mu N R, what friction can carry at its "
        f"measured normal force N (mu = {result.friction:g}, the tyre contacts' friction).",
        "",
    ]


def _findings(result: CircleResult, payload: dict) -> list[str]:
    rows, outer = payload["runs"], result.config.outer_laws[0]
    out = _feasible_findings(result, payload)
    for row in rows:
        if row["plant"] == "analytic" and row["torque_setting"] == "unlimited" and row["outer"] == outer:
            final = row["final_error"]
            out.append(
                f"- Analytic plant, unlimited torque, {plots.inner_name(row['inner'])} from {pose(row['start'])}: final error "
                f"x_e {number(final['x'], 2)} m, y_e {number(final['y'], 2)} m, theta_e {number(final['theta'], 2)} rad; "
                f"peak torque {number(max(row['max_abs_torque']), 3)} N m."
            )
    out.append(
        f"- The tyres carry mu N R = {float(np.min(result.grip)):.3g} N m per wheel at rest (measured in MuJoCo). Every "
        "MuJoCo run that asks for far more spins its wheels (see the table below)."
    )
    for row in rows:
        if row["plant"] == "mujoco" and row["outer"] == outer:
            final = row["final_error"]
            state = (
                f"unstable at t = {row['diverged_at']:.3f} s"
                if np.isfinite(row["diverged_at"])
                else f"final error x_e {number(final['x'], 2)} m, y_e {number(final['y'], 2)} m"
            )
            out.append(
                f"- MuJoCo, {row['torque_setting']} torque, {plots.inner_name(row['inner'])} from {pose(row['start'])}: {state}; "
                f"max slip {number(row['max_wheel_slip'], 3)} m/s."
            )
    return out


def _feasible_findings(result: CircleResult, payload: dict) -> list[str]:
    """One line per feasible cascade on MuJoCo: the worst convergence time, peak torque, slip and plant gap."""
    if payload["feasible"] is None:
        return []
    rows, grip, out = payload["feasible"]["rows"], float(np.min(result.grip)), []
    for law in result.config.feasible.names:
        mine = [r for r in rows if r["law"] == law and r["plant"] == "mujoco"]
        worst = max(r["converged_at_s"] for r in mine)
        reached = (
            f"reaches and stays within tolerance from every start by {worst:.2f} s"
            if np.isfinite(worst)
            else (
                f"does not converge from {sum(not np.isfinite(r['converged_at_s']) for r in mine)} of {len(mine)} starts"
            )
        )
        torque = max(r["max_abs_torque_Nm"] for r in mine)
        out.append(
            f"- **{plots.law_name(law)}, MuJoCo, under the motor limit:** {reached} of the {result.config.feasible.duration:g} s run; "
            f"peak torque {torque:.3g} N m ({torque / grip:.2f} of the grip); max slip after 0.1 s "
            f"{max(r['max_slip_after_grace_m_s'] for r in mine) * 1e3:.3g} mm/s; largest gap to the analytic plant "
            f"{max(r['max_plant_gap_m'] for r in mine) * 1e3:.3g} mm."
        )
    return out


def _differences(result: CircleResult, payload: dict) -> list[str]:
    """Why our numbers differ from the paper's; every figure quoted is this run's."""
    config = result.config
    analytic = [r for r in payload["runs"] if r["plant"] == "analytic" and r["torque_setting"] == "unlimited"]
    peak = np.nanmax([v for r in analytic for v in r["max_abs_torque_command"]] or [np.nan])
    first = result.runs[0].traces
    initial_error = float(np.hypot(*first.error[0, 0, :2]))
    initial_wheel_error = float(np.max(np.abs(first.wheel_speed_error[0, 0])))
    eta = config.inner.eta
    return [
        "- **Inner alpha, disturbance size and sampling, where rho enters, the circle's placement** are not in the paper; ours "
        "are in `docs/paper-notes.md`. Different choices move every index, so agreement to the paper's digits is not expected.",
        f"- **SMC chattering is a property of the step.** Eq. (40) with eta = {eta:g} rad/s^2 changes a wheel's speed by "
        f"eta*dt = {eta * result.timestep:g} rad/s per control step, so the wheel-speed error chatters with about that "
        "amplitude; small SMC indices need eta*dt far below the errors being measured.",
        f"- **Initial wheel-speed errors.** From {pose(result.start_rows[0])} at rest the posture error is {initial_error:.3g} m "
        f"and the outer law asks at once for wheel speeds {initial_wheel_error:.3g} rad/s away from the robot's, so the inner "
        "indices are dominated by the first fraction of a second (Fig. 8).",
        f"- **Torques against grip.** On the analytic plant the cascade commanded up to {number(peak, 3)} N m per wheel; the "
        f"tyres transmit about {float(np.min(result.grip)):.3g} N m (mu N R at rest). The analytic model assumes pure rolling, "
        "so it does whatever is asked; MuJoCo's tyres slip where the demand exceeds the grip (table above), and with no limit "
        "the wheels may spin up until MuJoCo flags the state unstable.",
        f"- **Exponent.** We use q/p = {config.outer.q}/{config.outer.p} everywhere (finite time needs an exponent below 1); "
        "the paper prints p/q in Eqs. (19)-(34).",
    ]
