"""The SMC's wheel-speed chattering against the control step, on the analytic plant (paper-notes 22).

Starts on the reference and moving with it, with the model uncertainty rho acting (no Gaussian
torque), so that the chattering is all there is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.closed_loop import simulate
from ddmr_mj.core.config import SmcStepConfig
from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.disturbance import disturbance_samples
from ddmr_mj.core.references import sample_reference
from ddmr_mj.mj.loading import load_robot


def smc_step_study(config: SmcStepConfig) -> list[dict]:
    """Per step: eta*dt [rad/s], RMS and max |e| [rad/s] over the second half, for SMC and GFTSMC."""
    params = load_robot(config.robot.model, wheels=config.robot.wheels).params
    rho_only = dataclasses.replace(config.disturbance, std=0.0)
    rows = []
    for timestep in config.timesteps:
        reference = sample_reference(config.reference, duration=config.duration, timestep=timestep)
        _, rho = disturbance_samples(rho_only, reference.time, np.random.default_rng(0))
        late = reference.time >= config.duration / 2
        row = {"timestep_s": timestep, "eta_dt_rad_s": config.inner.eta * timestep}
        for inner in ("smc", "gftsmc"):
            cascade = Cascade.from_names(
                params,
                outer="paper",
                inner=inner,
                period=timestep,
                outer_config=config.outer,
                inner_config=config.inner,
            )
            plant = AnalyticPlant(params, timestep=timestep)
            traces = simulate(plant, cascade, reference, disturbance=rho)
            error = np.abs(traces.wheel_speed_error[late, 0])
            row[f"{inner}_rms_wheel_error_rad_s"] = float(np.sqrt(np.mean(error**2)))
            row[f"{inner}_max_wheel_error_rad_s"] = float(np.max(error))
        rows.append(row)
    return rows
