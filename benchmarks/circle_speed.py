"""Where the time of the default circle run goes, as ratios measured in one run.

    python benchmarks/circle_speed.py

Prints the wall time of the whole default circle run (simulation, video and report), and the cost of one step of each plant (batch of three, the default starts) relative to the
simulated time, and the real-time factors. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import ddmr_mj as dd  # noqa: E402
from ddmr_mj.core.config import ExperimentConfig  # noqa: E402
from ddmr_mj.studies.circle import experiment_starts, run_circle  # noqa: E402


def main() -> None:
    config = ExperimentConfig()
    robot = dd.load_robot(config.robot.model)
    params, dt = robot.params, robot.timestep
    duration = 2.0
    reference = dd.sample_reference(config.reference, duration=duration, timestep=dt)
    starts = experiment_starts(config, reference)
    timings = {}
    for name, plant, contacts in (
        ("analytic", dd.AnalyticPlant(params, timestep=dt, batch_size=len(starts)), False),
        ("mujoco", dd.MujocoPlant(robot, batch_size=len(starts)), False),
        ("mujoco + slip/contact measurement", dd.MujocoPlant(robot, batch_size=len(starts)), True),
    ):
        cascade = dd.Cascade.from_names(params, period=dt)
        begin = time.perf_counter()
        dd.simulate(plant, cascade, reference, starts, torque_limit=1.0, measure_contacts=contacts)
        timings[name] = time.perf_counter() - begin
    base = timings["analytic"]
    print(f"{len(starts)} runs x {duration:g} s simulated, dt = {dt * 1e3:g} ms")
    for name, seconds in timings.items():
        print(
            f"  {name:36s} {seconds:6.2f} s wall, {duration / seconds:5.2f}x real time, {seconds / base:4.2f}x the analytic plant"
        )


def full_run() -> None:
    """Wall time of the whole default `python -m experiments.circle --renderer egl` run."""
    import tempfile

    from experiments.circle import main as circle

    with tempfile.TemporaryDirectory() as out:
        begin = time.perf_counter()
        circle(["--out", out, "--no-progress", "--renderer", "egl"])
        total = time.perf_counter() - begin
    begin = time.perf_counter()
    run_circle(ExperimentConfig())
    simulation = time.perf_counter() - begin
    print(f"default circle run: {total:.1f} s wall, of which simulation {simulation:.1f} s ({simulation / total:.0%})")


if __name__ == "__main__":
    main()
    full_run()
