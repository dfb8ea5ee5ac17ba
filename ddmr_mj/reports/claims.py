"""The claims study's files: claims.json and claims.md, the paper's numbers beside ours."""

from __future__ import annotations

import pathlib

from ddmr_mj.reports.format import number, table, write_json
from ddmr_mj.studies.paper_tables import INDEX_NAMES, PAPER_TABLE2, PAPER_TABLE3


def write_claims_report(folder: pathlib.Path, claims: dict) -> dict:
    write_json(folder / "claims.json", claims)
    lines = [
        "# The paper read against its own tables",
        "",
        "Each section backs one entry of `docs/paper-notes.md` (notes 29-34).",
        "",
    ]
    lines += _kanayama(claims)
    lines += _finite_time(claims["finite_time_claim"])
    lines += _table2(claims["table2_perfect_inner_loop"])
    lines += _table3(claims)
    lines += _printed_model(claims["printed_model_in_the_controller"])
    wheel = claims["wheel_diameter_inertia"]
    lines += [
        "## Table 1's I_m",
        "",
        f"I_m = 0.5 kg m^2 on a 0.5 kg wheel is a radius of gyration of {wheel['radius_of_gyration_m']:.3g} m for a 5 cm wheel; a "
        f"solid disc has {wheel['solid_disc_I_m']:.3g} kg m^2. 2 I_m is {100 * wheel['share_of_I_from_2_I_m']:.0f} % of the yaw inertia "
        f"I = {wheel['yaw_inertia_table1']:.4g} kg m^2 (Eq. (9)); with a real wheel I would be {wheel['yaw_inertia_with_a_realistic_I_m']:.4g} kg m^2.",
        "",
    ]
    (folder / "claims.md").write_text("\n".join(lines))
    return claims


def _kanayama(claims: dict) -> list[str]:
    near = claims["fractional_terms_near_the_origin"]
    lyapunov = claims["lyapunov_at_the_paper_start"]
    body = [
        [label, f"{row['beta']:g}", f"{row['final_abs_x_e_m']:.3g}", f"{row['final_abs_y_e_m']:.3g}"]
        for label, row in near.items()
    ]
    starts = "; ".join(f"V(0) = {r['V0']:.3g} from {tuple(r['start'])}" for r in lyapunov["starts"])
    bound = lyapunov["starts"][0]["bound_2_over_k_y"]
    rates = ", ".join(f"{r:.2g}" for r in lyapunov["error_rates_at_0_0_pi"])
    return [
        "## The corrected outer law is Kanayama's with fractional terms",
        "",
        "Perfect inner loop, paper's circle, first start, 10 s:",
        "",
        *table(["law", "beta", "|x_e| at the end [m]", "|y_e| at the end [m]"], body),
        "",
        f"Its Lyapunov function bounds theta_e only while V(0) < 2/k_y = {bound:.3g}: {starts}. At (x_e, y_e, theta_e) = (0, 0, pi) "
        f"the error rates are ({rates}): an equilibrium, so the convergence is almost-global, not global.",
        "",
    ]


def _finite_time(claim: dict) -> list[str]:
    return [
        "## Finite time for theta_e, not for the posture",
        "",
        f"The paper's outer law with a perfect inner loop from (1, -1, 0): |theta_e| < {claim['tolerance_rad']:g} rad at "
        f"{number(claim['theta_e_below_tolerance_at_s'], 4)} s (Eq. (35): {claim['eq35_theta_e_time_s']:.4g} s). |y_e| falls by "
        f"{claim['y_e_ratio_1s_to_2s']:.4g} from 1 s to 2 s and by {claim['y_e_ratio_2s_to_3s']:.4g} from 2 s to 3 s: exponential, at "
        f"e^omega_d = {claim['exponential_prediction']:.4g} per second (ẏ_e = -omega_d y_e on z = 0). The circle report's "
        "`log_errors_paper_law.png` shows it on the analytic plant.",
        "",
    ]


def _table2(perfect: dict) -> list[str]:
    names = ("theta", "x", "y")
    header = ["source"] + [f"{n} {i}" for n in names for i in INDEX_NAMES]
    body = [
        [f"paper, {inner.upper()} column"] + [number(PAPER_TABLE2[inner][n][k]) for n in names for k in range(3)]
        for inner in ("gftsmc", "smc")
    ]
    body.append(["paper's outer law, perfect inner loop"] + [number(perfect[n][i]) for n in names for i in INDEX_NAMES])
    return [
        "## Table 2 read as the outer law with a perfect inner loop",
        "",
        "No inner loop can do better than a perfect one, whose indices the outer law alone sets:",
        "",
        *table(header, body),
        "",
    ]


def _table3(claims: dict) -> list[str]:
    names = ("right", "left")
    header = ["reading", "RMS |e|, second half [rad/s]"] + [f"{n} {i}" for n in names for i in INDEX_NAMES]
    body = [
        [f"paper, {inner.upper()} column", "—"] + [number(PAPER_TABLE3[inner][n][k]) for n in names for k in range(3)]
        for inner in ("gftsmc", "smc")
    ]
    for key in ("table3_smc_at_10_us", "table3_smc_at_1_ms", "table3_gftsmc_alpha_50", "table3_gftsmc_alpha_1000"):
        row = claims[key]
        label = f"{row['inner'].upper()}, step {row['timestep_s']:g} s" + (
            f", inner alpha {row['inner_alpha']:g}" if row["inner"] == "gftsmc" else ""
        )
        body.append(
            [label, f"{row['rms_wheel_error_second_half_rad_s']:.3g}"]
            + [number(row[n][i]) for n in names for i in INDEX_NAMES]
        )
    return [
        "## Table 3 read as a control step and an inner gain",
        "",
        "The paper's cascade on the analytic plant from (1, -1, 0), its disturbances, 10 s:",
        "",
        *table(header, body),
        "",
    ]


def _printed_model(printed: dict) -> list[str]:
    body = [
        [model]
        + [f"{v:.3g}" for v in row["final_position_error_m"]]
        + [f"{v:.3g}" for v in row["max_position_error_last_2_s_m"]]
        for model, row in printed.items()
    ]
    return [
        "## The paper's controller with its own printed model, on the true plant",
        "",
        "Inner GFTSMC inverting each Coriolis term, on the derived (true) analytic plant, unlimited torque, the paper's starts:",
        "",
        *table(
            [
                "model the controller inverts",
                "final error (1, -1, 0) [m]",
                "final error (0, 0, 0) [m]",
                "max error last 2 s, start 1 [m]",
                "start 2 [m]",
            ],
            body,
        ),
        "",
    ]
