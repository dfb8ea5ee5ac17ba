"""The acceptance bar of the foundation: open-loop MuJoCo and analytic paths agree within 0.5 %."""

import json

import numpy as np
import pytest

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.open_loop import PROFILES, default_torque_scale, run_open_loop
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.studies.validation import gaps


@pytest.fixture(scope="module")
def runs():
    robot = load_robot()
    scale = default_torque_scale(robot.params, robot.com_height)
    mujoco_traces = run_open_loop(
        MujocoPlant(robot, batch_size=len(PROFILES)),
        list(PROFILES),
        duration=5.0,
        torque_scale=scale,
        measure_slip=True,
    )
    analytic = run_open_loop(
        AnalyticPlant(robot.params, timestep=robot.timestep, batch_size=len(PROFILES)),
        list(PROFILES),
        duration=5.0,
        torque_scale=scale,
    )
    return analytic, mujoco_traces


@pytest.mark.slow
def test_profiles_keep_the_wheels_rolling(runs):
    analytic, mujoco_traces = runs
    speed = np.abs(analytic.wheel_speeds).max() * 0.05
    assert mujoco_traces.slip.max() < 0.01 * speed


def test_open_loop_paths_agree_within_half_a_percent(runs):
    for profile, row in zip(PROFILES, gaps(*runs)):
        assert row["path_length_m"] > 2.0, profile.name
        assert row["position_gap_fraction"] < 0.005, (profile.name, row)


@pytest.mark.slow
def test_validate_cli_writes_a_complete_run_folder(tmp_path):
    from experiments.validate import main

    main(["--out", str(tmp_path), "--study", "false", "--duration", "1"])
    (run,) = tmp_path.iterdir()
    assert {p.name for p in run.iterdir()} == {
        "config.json",
        "validation.json",
        "validation.md",
        "report.html",
        "paths.png",
        "gaps.png",
        "gap_budget.png",
        "timings.json",
    }
    report = json.loads((run / "validation.json").read_text())
    assert set(report["profiles"]) == {p.name for p in PROFILES}
    for row in report["profiles"].values():
        assert set(row) >= {"max_position_gap_m", "path_length_m", "max_heading_gap_rad", "max_wheel_speed_gap_rad_s"}
    errors = report["structure"]["max_relative_coriolis_error"]
    assert errors["derived"] < 1e-9 < 0.5 < errors["eq10"]
    # the headline at the top level: the model the report leads with and its worst profile
    headline = report["analytic_variants"][report["headline_model"]]
    assert report["worst_gap_percent"] == pytest.approx(100 * max(headline.values()), rel=1e-12)
    # the gap budget: the robot's own model on RK4 is the total; on MuJoCo's scheme (the headline) it
    # is the total less what integration explains; the listed causes explain at least 90 % of each
    budget, physics = report["gap_budget"], report["analytic_variants"][report["physics_model"]]
    assert report["headline_model"] == "matched" and set(budget["causes"]) == {
        "integration", "contact sink", "contact softness", "friction creep"
    }  # fmt: skip
    for name, row in budget["profiles"].items():
        assert row["total"] == physics[name] and row["gap_matched"] == headline[name]  # the variants' own gaps
        assert row["explained_share"] >= 0.9, (name, row)
    assert 0 < budget["tyre_sink_m"] < 1e-4


def test_validate_cli_bad_model_leaves_nothing(tmp_path, capsys):
    from ddmr_mj.cli import run_main
    from experiments.validate import main

    assert run_main(main, ["--out", str(tmp_path / "runs"), "--model", str(tmp_path / "missing.xml")]) == 2
    assert "error: MJCF file not found" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
