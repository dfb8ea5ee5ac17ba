"""The as-built study's margins (ddmr_mj/studies/as_built_study.py), on rows made here."""

import math

from ddmr_mj.studies.as_built_study import AsBuiltStudyConfig, item_values, margin, margins, sweeps

PROFILE = {"rate": 100.0, "delay": 0.01, "encoders": 1024.0, "gyro": 1.0, "supply": 12.0}


def _row(value, seed, ok, item="rate", field="control_rate"):
    return {
        "point": f"realism.{field}={value:g}", "seed_index": seed, "status": "ok",
        "converged_at": 1.0 if ok else math.inf, "robot": "ddmr", "item": item, "plant": "mujoco",
        "cascade": "feasible", "law": "gftsmc",
    }  # fmt: skip


def test_a_margin_is_the_most_degraded_value_converging_with_every_better_one():
    rows = [_row(v, s, v >= 50) for v in (1000, 100, 50, 20) for s in range(3)]
    assert margin(rows, (1000, 100, 50, 20), larger_is_better=True) == 50
    rows.append(_row(20, 0, True))  # 20 Hz converging on one seed does not make a margin of 20
    assert margin(rows, (1000, 100, 50, 20), larger_is_better=True) == 50
    holes = [_row(v, s, v != 100) for v in (1000, 100, 50) for s in range(3)]  # a failure above: the margin stops there
    assert margin(holes, (1000, 100, 50), larger_is_better=True) == 1000
    delays = [_row(d, s, d <= 0.02, "delay", "delay") for d in (0.0, 0.01, 0.02, 0.05) for s in range(3)]
    assert margin(delays, (0.0, 0.01, 0.02, 0.05), larger_is_better=False) == 0.02
    assert math.isnan(margin([_row(1000, 0, False)], (1000,), larger_is_better=True))
    # from the profile's 100 Hz: 1 kHz failing above it does not stop the walk down
    fast_fails = [_row(v, s, v != 1000) for v in (1000, 100, 50) for s in range(3)]
    assert margin(fast_fails, (1000, 100, 50), larger_is_better=True, start=100) == 50


def test_the_interval_resamples_the_seeds():
    config = AsBuiltStudyConfig(robots=("ddmr",), rates=(100.0, 50.0, 20.0))
    # seed 2 fails at 20 Hz: resamples without it put the margin at 20, those with it at 50
    rows = [_row(v, s, not (v == 20 and s == 2)) for v in (100, 50, 20) for s in range(4)]
    (entry,) = margins(rows, config, {"ddmr": PROFILE})
    assert entry["margin"] == 50 and (entry["low"], entry["high"]) == (20.0, 50.0)
    assert entry["converged_share"] == {"100": 1.0, "50": 1.0, "20": 0.75} and entry["failed_runs"] == 0


def test_each_robot_sweeps_each_item_about_its_profile():
    config = AsBuiltStudyConfig(robots=("ddmr", "turtlebot3_burger"), supply_shares=(1.0, 0.5), encoder_ticks=(64,))
    found = sweeps(config, {"ddmr": PROFILE, "turtlebot3_burger": dict(PROFILE, supply=11.1, encoders=4096.0)})
    assert item_values(config, "encoders", dict(PROFILE, encoders=4096.0)) == (4096.0, 64.0)  # the profile's joins
    assert [(robot, item) for robot, item, _ in found][:5] == [
        ("ddmr", i) for i in ("rate", "delay", "encoders", "gyro", "supply")
    ]
    supply = dict(((r, i), s) for r, i, s in found)[("turtlebot3_burger", "supply")]
    assert supply.vary == ("realism.supply_voltage=11.1,5.55",) and supply.realism.level == "lab"
    assert supply.robot.wheels == ("wheel_right_joint", "wheel_left_joint")
    assert supply.feasible.position_tolerance == 0.02 and supply.feasible.heading_tolerance == 0.02
