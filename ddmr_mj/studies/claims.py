"""The paper read against its own tables: the measurements behind docs/paper-notes.md, notes 29-34.

Each function runs one reading and returns plain numbers (``python -m experiments.claims`` writes
them). The *perfect inner loop* is the kinematic unicycle driven exactly by the outer law's
(v, omega), integrated with RK4 (the reference sampled at every stage), so no inner-loop or
contact effect enters.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.budget import check_robot_steps, check_samples, sample_count
from ddmr_mj.core.closed_loop import simulate
from ddmr_mj.core.config import PAPER_STARTS, ExperimentConfig
from ddmr_mj.core.controllers import OUTER_LAWS, Cascade, InnerLawConfig, finite_reaching_time
from ddmr_mj.core.disturbance import disturbance_samples
from ddmr_mj.core.metrics import indices
from ddmr_mj.core.params import RobotParams
from ddmr_mj.core.references import ReferenceConfig, sample_reference

FINITE_TIME_TOLERANCE = 1e-6  # [rad]


def perfect_inner_loop(outer, reference: ReferenceConfig, start, *, duration: float, timestep: float = 1e-3):
    """(time (T,), posture error (T, 3)) of the unicycle that does exactly what ``outer`` commands."""

    def derivative(t: float, pose: np.ndarray) -> np.ndarray:
        samples = sample_reference(reference, np.array([t]))
        velocity = outer(pose[None], samples.pose, samples.velocity).velocity[0]
        return np.array([velocity[0] * np.cos(pose[2]), velocity[0] * np.sin(pose[2]), velocity[1]])

    steps = sample_count(duration, timestep) - 1
    check_samples(steps + 1, duration, timestep)
    time = np.arange(steps + 1) * timestep
    poses = np.empty((steps + 1, 3))
    poses[0] = start
    for k in range(steps):
        t, pose, h = time[k], poses[k], timestep
        k1 = derivative(t, pose)
        k2 = derivative(t + h / 2, pose + h / 2 * k1)
        k3 = derivative(t + h / 2, pose + h / 2 * k2)
        k4 = derivative(t + h, pose + h * k3)
        poses[k + 1] = pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    samples = sample_reference(reference, time)
    errors = outer(poses, samples.pose, samples.velocity).error
    return time, errors


def fractional_terms_near_the_origin(config: ExperimentConfig) -> dict:
    """Corrected (Kanayama-type) outer law with beta as given and with beta ~ 0: |y_e| and |x_e| at the end."""
    out = {}
    for label, beta in (("with fractional terms", config.outer.beta), ("beta ~ 0 (plain Kanayama)", 1e-12)):
        outer = OUTER_LAWS["corrected"](dataclasses.replace(config.outer, beta=beta))
        time, error = perfect_inner_loop(outer, config.reference, PAPER_STARTS[0], duration=config.duration)
        out[label] = {
            "beta": beta,
            "final_abs_x_e_m": abs(error[-1, 0]),
            "final_abs_y_e_m": abs(error[-1, 1]),
            "duration_s": time[-1],
        }
    return out


def lyapunov_at_the_paper_start(config: ExperimentConfig) -> dict:
    """V(0) = (x_e^2 + y_e^2)/2 + (1 - cos theta_e)/k_y at the paper's starts, against its bound 2/k_y in theta_e."""
    x0, y0, t0 = config.reference.start
    rows = []
    for start in PAPER_STARTS:
        dx, dy = x0 - start[0], y0 - start[1]
        cos, sin = np.cos(start[2]), np.sin(start[2])
        x_e, y_e, theta_e = cos * dx + sin * dy, -sin * dx + cos * dy, t0 - start[2]
        value = 0.5 * (x_e**2 + y_e**2) + (1 - np.cos(theta_e)) / config.outer.corrected.lateral_gain
        rows.append({"start": list(start), "V0": value, "bound_2_over_k_y": 2 / config.outer.corrected.lateral_gain})
    # (x_e, y_e, theta_e) = (0, 0, pi) is an equilibrium: the law's error rates vanish there
    outer = OUTER_LAWS["corrected"](config.outer)
    reference = sample_reference(config.reference, np.array([0.0]))
    pose = reference.pose.copy()
    pose[0, 2] -= np.pi  # on the reference, facing backwards
    v, omega = outer(pose, reference.pose, reference.velocity).velocity[0]
    v_d, omega_d = reference.velocity[0]
    x_e, y_e, theta_e = 0.0, 0.0, np.pi
    rates = [omega * y_e - v + v_d * np.cos(theta_e), -omega * x_e + v_d * np.sin(theta_e), omega_d - omega]
    return {"starts": rows, "error_rates_at_0_0_pi": rates}


def finite_time_claim(config: ExperimentConfig) -> dict:
    """The paper's outer law with a perfect inner loop: theta_e reaches zero in the time of Eq. (35); y_e decays exponentially."""
    outer = OUTER_LAWS["paper"](config.outer)
    time, error = perfect_inner_loop(outer, config.reference, PAPER_STARTS[0], duration=4.0)
    at = {t: np.abs(error[np.searchsorted(time, t)]) for t in (1.0, 2.0, 3.0)}
    gains = dict(alpha=config.outer.alpha, beta=config.outer.beta, p=config.outer.p, q=config.outer.q)
    # 1e-6 rad: below it the discrete step, not the law, sets the error (|theta_e| ~ (beta h)^(p/(p-q)))
    below = np.nonzero(np.abs(error[:, 2]) < FINITE_TIME_TOLERANCE)[0]
    return {
        "tolerance_rad": FINITE_TIME_TOLERANCE,
        "theta_e_below_tolerance_at_s": time[below[0]] if below.size else None,
        "eq35_theta_e_time_s": finite_reaching_time(error[0, 2], **gains)
        - finite_reaching_time(FINITE_TIME_TOLERANCE, **gains),
        "y_e_ratio_1s_to_2s": at[1.0][1] / at[2.0][1],
        "y_e_ratio_2s_to_3s": at[2.0][1] / at[3.0][1],
        "exponential_prediction": float(np.exp(config.reference.turn_rate)),
    }


def table2_with_a_perfect_inner_loop(config: ExperimentConfig) -> dict:
    """Table 2's indices of the paper's outer law alone (perfect inner loop), from the paper's first start."""
    outer = OUTER_LAWS["paper"](config.outer)
    time, error = perfect_inner_loop(outer, config.reference, PAPER_STARTS[0], duration=config.duration)
    return {name: indices(time, error[:, column]) for column, name in ((2, "theta"), (0, "x"), (1, "y"))}


def table3_at_a_step(
    config: ExperimentConfig, params: RobotParams, *, inner: str, timestep: float, inner_config: InnerLawConfig
) -> dict:
    """Table 3's wheel-speed indices of the paper's cascade on the analytic plant at control step ``timestep``."""
    check_robot_steps(
        sample_count(config.duration, timestep), f"the run at a {timestep:g} s step", "shorten --duration"
    )
    reference = sample_reference(config.reference, duration=config.duration, timestep=timestep)
    gaussian, rho = disturbance_samples(config.disturbance, reference.time, np.random.default_rng(config.seed))
    cascade = Cascade.from_names(
        params, outer="paper", inner=inner, period=timestep, outer_config=config.outer, inner_config=inner_config
    )
    traces = simulate(AnalyticPlant(params, timestep=timestep), cascade, reference, [PAPER_STARTS[0]], gaussian + rho)
    error = traces.wheel_speed_error[:, 0]
    late = traces.time >= config.duration / 2
    return {
        "timestep_s": timestep,
        "inner": inner,
        "inner_alpha": inner_config.alpha,
        "right": indices(traces.time, error[:, 0]),
        "left": indices(traces.time, error[:, 1]),
        "rms_wheel_error_second_half_rad_s": float(np.sqrt(np.mean(error[late] ** 2))),
    }


def printed_model_in_the_controller(config: ExperimentConfig, params: RobotParams) -> dict:
    """The cascade inverting Eq. (33)'s printed model (swapped, doubled Coriolis term) on the true (derived) analytic plant."""
    reference = sample_reference(config.reference, duration=config.duration, timestep=1e-3)
    gaussian, rho = disturbance_samples(config.disturbance, reference.time, np.random.default_rng(config.seed))
    out = {}
    for model in ("derived", "eq10", "eq33"):
        inner = dataclasses.replace(config.inner, coriolis=model)
        cascade = Cascade.from_names(
            params, outer="paper", inner="gftsmc", period=1e-3, outer_config=config.outer, inner_config=inner
        )
        traces = simulate(
            AnalyticPlant(params, timestep=1e-3, batch_size=2), cascade, reference, PAPER_STARTS, gaussian + rho
        )
        out[model] = {
            "final_position_error_m": np.hypot(traces.error[-1, :, 0], traces.error[-1, :, 1]),
            "max_position_error_last_2_s_m": np.max(np.hypot(*np.moveaxis(traces.error[-2000:, :, :2], -1, 0)), axis=0),
            "x_IAE": [indices(traces.time, traces.error[:, i, 0])["IAE"] for i in range(2)],
        }
    return out


def wheel_diameter_inertia(params: RobotParams) -> dict:
    """Table 1's I_m against a real 5 cm wheel of the same mass, and what it does to the yaw inertia I."""
    solid_disc = params.wheel_mass * params.wheel_radius**2 / 4  # about a diameter [kg m^2]
    realistic = dataclasses.replace(params, wheel_diameter_inertia=max(solid_disc, params.wheel_axle_inertia / 2))
    return {
        "radius_of_gyration_m": float(np.sqrt(params.wheel_diameter_inertia / params.wheel_mass)),
        "solid_disc_I_m": solid_disc,
        "yaw_inertia_table1": params.yaw_inertia,
        "yaw_inertia_with_a_realistic_I_m": realistic.yaw_inertia,
        "share_of_I_from_2_I_m": 2 * params.wheel_diameter_inertia / params.yaw_inertia,
    }


def all_claims(config: ExperimentConfig, params: RobotParams) -> dict:
    fine = config.inner
    return {
        "fractional_terms_near_the_origin": fractional_terms_near_the_origin(config),
        "lyapunov_at_the_paper_start": lyapunov_at_the_paper_start(config),
        "finite_time_claim": finite_time_claim(config),
        "table2_perfect_inner_loop": table2_with_a_perfect_inner_loop(config),
        "table3_smc_at_10_us": table3_at_a_step(config, params, inner="smc", timestep=1e-5, inner_config=fine),
        "table3_smc_at_1_ms": table3_at_a_step(config, params, inner="smc", timestep=1e-3, inner_config=fine),
        "table3_gftsmc_alpha_50": table3_at_a_step(config, params, inner="gftsmc", timestep=1e-3, inner_config=fine),
        "table3_gftsmc_alpha_1000": table3_at_a_step(
            config, params, inner="gftsmc", timestep=1e-4, inner_config=dataclasses.replace(fine, alpha=1000.0)
        ),
        "printed_model_in_the_controller": printed_model_in_the_controller(config, params),
        "wheel_diameter_inertia": wheel_diameter_inertia(params),
    }
