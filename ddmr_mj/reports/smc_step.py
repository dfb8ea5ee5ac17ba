"""The SMC step study's files: smc_step.json and smc_step.md."""

from __future__ import annotations

import pathlib

from ddmr_mj.core.config import SmcStepConfig
from ddmr_mj.reports.format import table, write_json


def write_smc_step_report(folder: pathlib.Path, config: SmcStepConfig, rows: list[dict]) -> dict:
    payload = {"rows": rows}
    write_json(folder / "smc_step.json", payload)
    body = [
        [
            f"{r['timestep_s']:g}", f"{r['eta_dt_rad_s']:g}", f"{r['smc_rms_wheel_error_rad_s']:.3g}",
            f"{r['smc_max_wheel_error_rad_s']:.3g}", f"{r['gftsmc_rms_wheel_error_rad_s']:.3g}",
        ]
        for r in rows
    ]  # fmt: skip
    header = ["step [s]", "eta*dt [rad/s]", "SMC RMS |e| [rad/s]", "SMC max |e| [rad/s]", "GFTSMC RMS |e| [rad/s]"]
    rho = config.disturbance
    lines = [
        "# SMC chattering against the control step",
        "",
        f"Analytic plant, start on the {config.reference.name} reference, rho = {rho.uncertainty_amplitude:g} "
        f"sin({rho.uncertainty_frequency:g} t) N m acting, eta = {config.inner.eta:g} rad/s^2; errors over the second half "
        f"of {config.duration:g} s.",
        "",
        *table(header, body),
    ]
    (folder / "smc_step.md").write_text("\n".join(lines) + "\n")
    return payload
