"""A recorded path (``--reference PATH.csv``): smoothed by splines whose derivatives are its
velocity and turn rate, closed or open as the file says, refused in one line when malformed, and
tracked by the feasible GFTSMC on MuJoCo from the paper's starts."""

import pathlib

import numpy as np
import pytest

import ddmr_mj as dd
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.metrics import convergence_time
from ddmr_mj.core.recorded import RECORDED_PACE, recorded_path
from ddmr_mj.core.references import ReferenceConfig, sample_reference

LOOP = pathlib.Path(__file__).resolve().parents[1] / "examples" / "ddmr-mj-dfl" / "paths" / "loop.csv"


def _write(path: pathlib.Path, t, x, y, theta=None) -> pathlib.Path:
    columns = [t, x, y] + ([theta] if theta is not None else [])
    header = "t,x,y" + (",theta" if theta is not None else "")
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="", fmt="%.9f")
    return path


def test_a_circle_recorded_at_10_hz_gives_its_speed_turn_rate_and_period(tmp_path):
    """Radius 1.5 m at 0.6 m/s, sampled every 0.1 s without noise: the spline's derivatives give
    v = 0.6 m/s and omega = 0.4 rad/s, and a closed path repeats with its recorded period."""
    period = 2 * np.pi * 1.5 / 0.6
    t = np.linspace(0.0, period, 158)
    path = _write(tmp_path / "circle.csv", t, 1.5 * np.sin(t * 0.4), 1.5 * (1 - np.cos(t * 0.4)))
    recorded = recorded_path(path)
    assert recorded.closed and recorded.duration == pytest.approx(period)
    samples = sample_reference(ReferenceConfig(name=str(path)), np.linspace(0.0, 2 * period, 500))
    assert np.allclose(samples.velocity[:, 0], 0.6, atol=2e-3) and np.allclose(samples.velocity[:, 1], 0.4, atol=2e-3)
    assert np.allclose(samples.pose[:, 2], 0.4 * samples.time, atol=5e-3)  # unwrapped, lap after lap
    assert dd.REFERENCES[str(path)].period(RECORDED_PACE / 2, 1.0) == pytest.approx(2 * period)  # half the pace


def test_an_open_path_holds_its_last_pose_at_rest(tmp_path):
    t = np.linspace(0.0, 4.0, 41)
    path = _write(tmp_path / "line.csv", t, 0.5 * t, 0 * t)
    samples = sample_reference(ReferenceConfig(name=str(path)), np.array([0.0, 2.0, 4.0, 6.0]))
    assert not recorded_path(path).closed and dd.REFERENCES[str(path)].period(2.0, 1.0) == np.inf
    assert samples.pose[-1, 0] == pytest.approx(2.0, abs=1e-6) and samples.velocity[-1, 0] == 0.0
    assert samples.velocity[1, 0] == pytest.approx(0.5, abs=1e-6) and np.allclose(samples.pose[:, 2], 0.0, atol=1e-9)


BAD = [
    ("t,x\n" + "\n".join(f"{k},{k}" for k in range(10)), "no column 'y'"),
    ("t,x,y\n0,0,0\n1,1,0\n", "2 rows; a recorded path needs at least 8"),
    ("t,x,y\n" + "\n".join(f"{k % 5},{k},0" for k in range(10)), "t must increase from row to row (line 7 does not)"),
    ("t,x,y\n" + "\n".join(f"{k},{'nan' if k == 3 else k},0" for k in range(10)), "column 'x' is not a finite number in line 5"),
]  # fmt: skip


@pytest.mark.parametrize("text, fragment", BAD, ids=["a missing column", "too few rows", "time going back", "NaN"])
def test_a_malformed_recorded_path_is_one_error_line(text, fragment, tmp_path, capsys):
    from ddmr_mj.cli import run_main
    from experiments.circle import main

    (tmp_path / "bad.csv").write_text(text)
    argv = ["--out", str(tmp_path / "runs"), "--renderer", "none", "--reference", str(tmp_path / "bad.csv")]
    assert run_main(main, argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: reference ") and fragment in line, line
    assert not (tmp_path / "runs").exists()
    with pytest.raises(DdmrError, match="no such file"):
        ReferenceConfig(name=str(tmp_path / "missing.csv"))


@pytest.mark.slow
def test_the_feasible_gftsmc_tracks_a_recorded_loop_on_mujoco_from_the_papers_starts():
    """examples/ddmr-mj-dfl/paths/loop.csv (20 Hz, 2 mm of noise): within 1 cm and 0.01 rad within
    20 s and to the end, under the motor limit."""
    from ddmr_mj.core.config import PAPER_STARTS, ExperimentConfig
    from ddmr_mj.core.schema import with_overrides
    from ddmr_mj.mj.analysis import grip_torque, tyre_friction
    from ddmr_mj.mj.settings import ModelSettings
    from ddmr_mj.studies.feasible import run_feasible, traction_limits
    from ddmr_mj.studies.robots import torque_limits

    config = with_overrides(ExperimentConfig(), {"reference.name": str(LOOP), "feasible.laws": "gftsmc"})
    robot = dd.load_robot()
    motor = torque_limits(config, robot)["motor"]
    limited = dd.load_robot(settings=ModelSettings(torque_limit=motor))
    limits = traction_limits(robot, motor, grip_torque(robot), tyre_friction(robot))
    starts = np.array([tuple(s) + (0.0, 0.0) for s in PAPER_STARTS])
    result = run_feasible(config, limited, limits, lambda reference: starts, plants=("mujoco",))
    mujoco = result.run(plant="mujoco", law="gftsmc").traces
    converged = convergence_time(mujoco.time, mujoco.error, position_tolerance=0.01, heading_tolerance=0.01)
    assert np.all(converged < 20.0), converged
    assert np.max(np.abs(mujoco.torque)) <= limits.motor_torque + 1e-12


def test_the_scorecard_runs_a_path_of_yours_on_every_robot_at_its_recorded_pace():
    """--reference PATH.csv on the scorecard: one more sweep per robot, the path at its recorded
    pace (the card's own references keep each robot's scale); still scorecard v1, with a path."""
    from ddmr_mj.studies.scorecard import ROBOTS, ScorecardConfig, sweeps

    config = ScorecardConfig(quick=True, paths=(str(LOOP),))
    cards = sweeps(config)
    assert [card.robot.model for card in cards] == [robot for robot in ROBOTS for _ in range(2)]
    for shipped, yours in zip(cards[::2], cards[1::2]):
        assert yours.references == (str(LOOP),) and yours.reference.speed == RECORDED_PACE
        assert (
            shipped.references == tuple(dd.REFERENCES) and shipped.reference.speed == ROBOTS[shipped.robot.model].speed
        )
    assert config.is_v1 and config.title == "scorecard v1 (quick) with 1 path of yours"
    with pytest.raises(DdmrError, match="a path of yours is a CSV file"):
        ScorecardConfig(paths=("circle",))
