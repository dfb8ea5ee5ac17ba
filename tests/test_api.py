"""The README's API example runs exactly as printed, and says what it claims."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_readme_example_runs_as_printed(capsys):
    text = README.read_text()
    section = text[text.index("## A closed loop in five lines") :]
    (code,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)[:1]
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)  # noqa: S102  (the README's own lines)
    traces = namespace["traces"]
    assert traces.pose.shape == (10001, 1, 3)
    assert abs(traces.error[-1, 0, :2]).max() < 5e-3  # started on the reference, it stays on it
    assert "final position error" in capsys.readouterr().out


@pytest.mark.slow
def test_readme_controller_runs_as_printed(tmp_path, monkeypatch, capsys):
    """The "Your controller" module, written to a folder on PYTHONPATH as the README says, runs
    through dd.simulate on both plants and through the sweep's --controller."""
    import numpy as np

    import ddmr_mj as dd
    from ddmr_mj.cli import run_main

    text = README.read_text()
    section = text[text.index("## Your controller") : text.index("## Experiments")]
    module, commands = re.findall(r"```(?:python|bash)\n(.*?)```", section, flags=re.S)[:2]
    (tmp_path / "my_controller.py").write_text(module)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    robot = dd.load_robot()
    from ddmr_mj.mj.analysis import grip_torque

    motor = 0.75 * float(np.min(grip_torque(robot)))
    reference = dd.sample_reference("circle", duration=5.0, timestep=robot.timestep, speed=0.5, turn_rate=0.5)
    x0, y0, theta0 = reference.pose[0]
    for plant in (dd.AnalyticPlant(robot.params, timestep=robot.timestep), dd.MujocoPlant(robot)):
        controller = dd.make_controller("my_controller:make", dd.controlled_robot(robot, motor), robot.timestep)
        traces = dd.simulate(plant, controller, reference, [[x0, y0 - 0.2, theta0]], torque_limit=motor)
        position = np.hypot(traces.error[:, 0, 0], traces.error[:, 0, 1])
        assert position[-1] < 0.05 * position[0], position[[0, -1]]  # it tracks: 20 cm to under 1 cm in 5 s
    assert "--controller my_controller:make" in commands
    from experiments.sweep import main

    argv = [
        "--out",
        str(tmp_path / "runs"),
        "--controller",
        "my_controller:make",
        "--seeds",
        "1",
        "--executor",
        "serial",
    ]
    argv += ["--cascades", "feasible", "--inner", "gftsmc", "--feasible.duration", "0.5", "--plants", "analytic"]
    argv += ["--compare", "feasible-gftsmc,my_controller:make", "--no-progress"]
    assert run_main(main, argv) == 0, capsys.readouterr().err
    (run,) = (tmp_path / "runs").iterdir()
    assert "## feasible-gftsmc against my_controller:make, pair by pair" in (run / "sweep.md").read_text()
