"""The circle report's "As built" section: the loop as run, and how the feasible cascades fared on it.

Written only for a run with ``--realism as-built`` or ``lab`` (or any item of the loop set by its
own flag); every number is the run's (``report.json["as_built"]`` and the feasible rows).
"""

from __future__ import annotations

import math

from ddmr_mj.reports.format import number, pose, table


def _loop_words(loop: dict) -> str:
    rate = "every physics step" if loop["control_rate_Hz"] is None else f"{loop['control_rate_Hz']:g} Hz"
    late = f"{loop['delay_s'] * 1e3:g} ms late"
    if loop.get("predict"):
        late += " (it acts for the moment its output lands: its estimate carried forward by the delay)"
    words = f"The controller runs at {rate}, {late}, and sees "
    sensors = loop["sensors"]
    if sensors is None:
        words += "the true pose and wheel speeds (sampled)."
    else:
        ticks = (
            "exact angles" if sensors["encoder_ticks"] is None else f"{sensors['encoder_ticks']} counts a revolution"
        )
        words += (
            f"the `{loop['estimator']}` estimate of its encoders ({ticks}) and gyro (noise "
            f"{sensors['gyro_noise_density']:.3g} rad/s/sqrt(Hz), bias {sensors['gyro_bias']:.3g} rad/s, walk "
            f"{sensors['gyro_bias_walk']:.3g} rad/s/sqrt(s))"
        )
        if sensors["pose_rate"] is not None:
            words += (
                f", with an external pose at {sensors['pose_rate']:g} Hz (sigma {sensors['pose_sigma'] * 1e3:g} mm, "
                f"{sensors['pose_heading_sigma']:g} rad; {sensors['pose_latency'] * 1e3:g} ms late)"
            )
        words += "."
    if loop["motor"] is not None:
        at = {
            "reference": "compensated at the controller's wheel-speed reference (at the measured speed where it"
            " gives none)",
            "measured": "compensated at the measured speed",
        }[loop.get("back_emf") or "measured"]
        words += f" Each wheel: {loop['motor']['describe']}; the torque command becomes its voltage, its back-EMF {at}."
    tyres = loop.get("tyre_contact")
    if tyres is not None:
        words += (
            f" Its tyres and castor touch the floor as the profile builds them (solref {tyres['solref']}, solimp"
            f" {tyres['solimp']}, `docs/as-built.md`)."
        )
    return words


def _gains_words(gains: dict) -> str:
    scrub = gains["scrub_compensated_Nm"]
    words = (
        "The feasible cascades' gains are made for this loop (`docs/feasible-cascade.md`, section 4): the "
        f"correction's filter {number(gains['filter_time_s'])} s, its tracking time {number(gains['tracking_time_s'])} s, "
        f"the inner GFTSMC's alpha {number(gains['inner_alpha_per_s'])}/s; "
        + (
            f"the tyres' scrub compensated, {number(scrub)} N m."
            if scrub
            else "no scrub to compensate (point-contact tyres)."
        )
    )
    budget = gains.get("governor_wheel_budget")
    if budget:  # the wheels have a top speed (section 2)
        far = gains["governor_far_field_m"]
        steps = gains["governor_substeps"]
        words += (
            f" Its governor keeps its virtual robot's wheels within their budget ({number(budget[0])} m/s "
            f"straight, {number(budget[1])} rad/s turning in place), steps it "
            + ("once" if steps == 1 else f"{steps} times")
            + " a period, and "
            + (
                f"pursues the reference beyond {number(far[1])} m of it, handing over within {number(far[0])} m."
                if far
                else "has no far field (the reference does not turn)."
            )
        )
        margin = gains.get("envelope_margin_rad_s")
        if margin:
            words += (
                f" The inner laws keep within the motor's envelope {number(margin)} rad/s beyond the measured"
                " speed and the reference (one encoder count a period)."
            )
    return words


def as_built_lines(payload: dict) -> list[str]:
    """The section's lines (none for an ideal run)."""
    loop = payload.get("as_built")
    if loop is None:
        return []
    lines = ["## As built: the loop a robot runs", "", _loop_words(loop), ""]
    gains = (payload.get("feasible") or {}).get("loop_gains")
    if gains is not None:
        lines += [_gains_words(gains), ""]
    if loop["sources"]:
        lines += [f"Numbers from `{loop['profile']}`:", ""] + [f"- {line}" for line in loop["sources"]] + [""]
    rows = (payload.get("feasible") or {}).get("rows", [])
    if rows:
        body = []
        for row in rows:
            settled = row.get("within_as_built_bar_from_s", math.inf)
            body.append([
                row["law"], row["plant"], pose(row["start"]),
                "never" if not math.isfinite(settled) else f"{settled:.2f} s",
                ", ".join(number(v) for v in row["final_error"]),
                ", ".join(number(v) for v in row["estimate_final_error"]) if "estimate_final_error" in row else "-",
                *(number(row[name]) if name in row else "-" for name in _DRIFTS),
                str(row["steps_outside_motor_envelope"]) if "steps_outside_motor_envelope" in row else "-",
            ])  # fmt: skip
        header = [
            "law", "plant", "start", "within 2 cm, 0.02 rad from", "final error x_e, y_e, theta_e (true pose)",
            "estimate - truth at the end", "estimate drift per metre", "sensors' part", "slip's part",
            "steps outside the motor",
        ]  # fmt: skip
        lines += [
            "The feasible cascades on this loop. Errors are the **true** pose's against the reference; the estimate's error "
            "is beside them. Drift per metre: the estimate's largest position error over the path length, taken apart "
            "along the run where the estimate is dead reckoning (an EKF's is corrected by the external pose, and has no "
            "parts). The slip's part: the same dead reckoning on exact sensors (the sensors' true readings, the wheel "
            "angles and the gyro's rate, with no quantisation, bias or noise) against the truth, what the wheels' slip "
            "alone makes of it; on the analytic plant, whose wheels cannot slip, the integration's error only (its "
            "encoders' angles, the trapezoid of each step's wheel speeds, against its RK4 pose, and the arc). The "
            "sensors' part: the estimate against that exact dead reckoning, what the encoders' quantisation and the "
            "gyro's noise make of it. Each part is its own largest over the run: they need not add up to the drift.",
            "",
            *table(header, body),
            "",
            *_drift_accounting(rows),
        ]
    return lines


_DRIFTS = ("position_drift_per_metre", "sensor_drift_per_metre", "slip_drift_per_metre")


def _drift_accounting(rows: list[dict]) -> list[str]:
    """Per law and start run on both plants: the drift on each, and what of it is the slip's."""
    by_run = {(row["law"], pose(row["start"]), row["plant"]): row for row in rows if "sensor_drift_per_metre" in row}
    body = []
    for (law, start, plant), mujoco in by_run.items():
        analytic = by_run.get((law, start, "analytic"))
        if plant != "mujoco" or analytic is None:
            continue
        body.append([
            law, start, *(f"{row[name] * 1e3:.3g}" for row in (analytic, mujoco) for name in _DRIFTS),
            f"{mujoco['drift_beyond_slip_per_metre'] * 1e3:.3g}",
        ])  # fmt: skip
    if not body:
        return []
    header = [
        "law", "start", "analytic: drift [mm/m]", "sensors'", "integration's",
        "MuJoCo: drift [mm/m]", "sensors'", "slip's", "left unexplained",
    ]  # fmt: skip
    return [
        "Drift on the two plants, taken apart. The same sensors' streams on both (one seed per start), so the sensors' "
        "parts differ only as the two paths do. Left unexplained: at every control sample, the difference of the two "
        "plants' estimate errors less MuJoCo's slip part (both vectors), its largest over the path length; where it is "
        "well below MuJoCo's slip part, the slip is what sets MuJoCo's drift apart from the analytic plant's.",
        "",
        *table(header, body),
        "",
    ]
