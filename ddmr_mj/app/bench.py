"""``python -m experiments.bench``: the speed figures in one run folder, as one JSON object."""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from ddmr_mj.app.sweep import Execution, run_sweep
from ddmr_mj.reports.format import json_ready, write_json
from ddmr_mj.reports.rundir import new_run_dir, write_config
from ddmr_mj.studies.bench import (
    BenchConfig,
    bench,
    replay_step_us,
    rollout_step_us,
    sweep_config,
    sweep_replay,
    sweep_robot_steps,
)


def run_bench_experiment(
    config: BenchConfig, *, out, sweep: bool = True, scorecard: bool = False
) -> tuple[pathlib.Path, dict]:
    """(the run folder, the figures); the sweeps and the circle experiment (where ``sweep``) and the
    quick and full scorecards (where ``scorecard``) run end to end inside the folder."""
    with new_run_dir(out, "bench") as run:
        write_config(run.work, "bench", config)
        result = bench(config)
        if sweep:
            begin = time.perf_counter()
            _, ran = run_sweep(sweep_config(config), out=run.work / "sweep", execution=Execution(), progress=False)
            result["sweep_runs"] = ran
            result["sweep_runs_per_s"] = ran / (time.perf_counter() - begin)
            result.update(sweep_over_rollout(config, run.work))
            result["circle_end_to_end_s"] = end_to_end_s(run.work / "circle", "circle", "--renderer", "egl")
        if scorecard:
            result["scorecard_quick_s"] = end_to_end_s(run.work / "scorecard-quick", "scorecard", "--quick")
            result["scorecard_full_s"] = end_to_end_s(run.work / "scorecard-full", "scorecard")
        write_json(run.work / "bench.json", result)
    return run.final, json.loads(json.dumps(json_ready(result)))


def end_to_end_s(out: pathlib.Path, experiment: str, *flags: str) -> float:
    """Wall time [s] of ``python -m experiments.EXPERIMENT FLAGS`` in a process of its own, as a user
    starts it (the interpreter, the imports, the runs, the figures and, for the circle, the video),
    its run folder under ``out``."""
    import subprocess
    import sys

    from ddmr_mj.core.errors import DdmrError

    command = [sys.executable, "-m", f"experiments.{experiment}", *flags, "--out", str(out), "--no-progress"]
    begin = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - begin
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise DdmrError(f"the end-to-end {experiment} run failed (exit status {done.returncode}): {last}")
    return elapsed


def sweep_over_rollout(config: BenchConfig, work: pathlib.Path) -> dict:
    """Each cascade's sweep of ``config.rollout_sweep_seeds`` seeds (10^7 robot-steps) on the MuJoCo
    robot, end to end (its process pool, files and all), against two floors of open-loop
    ``mujoco.rollout`` on all cores, each measured in the same round as the sweep:

    * ``sweep_over_rollout_<cascade>``: the sweep's wall time over rollout of as many robot-steps of
      the robots at rest (:func:`~ddmr_mj.studies.bench.rollout_step_us`);
    * ``sweep_over_replay_<cascade>``: over rollout of the same robot-steps, the sweep's own
      motion: 64 of its runs replayed open loop from their recorded torques and disturbances
      (:func:`~ddmr_mj.studies.bench.sweep_replay`), per robot-step. What the closed loop costs
      beyond its physics;
    * ``sweep_physics_over_rollout_<cascade>``: the second floor over the first, what the sweep's
      motion costs MuJoCo beyond robots at rest.

    Each the median of ``config.sweep_rounds`` interleaved rounds, with its rounds."""
    import os

    from ddmr_mj.mj.loading import load_robot
    from ddmr_mj.mj.settings import ModelSettings

    cold = load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))
    threads = os.cpu_count() or 1
    replays = {cascade: sweep_replay(config, cascade, Execution().batch_size) for cascade in ("paper", "feasible")}
    ratios: dict[str, list[float]] = {}
    for round_index in range(config.sweep_rounds):
        for cascade, replay in replays.items():
            sweep = sweep_config(config, cascade, plants=("mujoco",), seeds=config.rollout_sweep_seeds)
            begin = time.perf_counter()
            _, ran = run_sweep(
                sweep, out=work / f"sweep-{cascade}-{round_index}", execution=Execution(), progress=False
            )
            elapsed = time.perf_counter() - begin
            at_rest = rollout_step_us(cold, config.batch, config.steps, threads) * 1e-6
            own = replay_step_us(replay, threads) * 1e-6
            robot_steps = sweep_robot_steps(sweep, ran)
            for name, value in (("over_rollout", elapsed / (at_rest * robot_steps)),
                                ("over_replay", elapsed / (own * robot_steps)),
                                ("physics_over_rollout", own / at_rest)):  # fmt: skip
                ratios.setdefault(f"sweep_{name}_{cascade}", []).append(value)
    result = {name: float(np.median(values)) for name, values in ratios.items()}
    result.update({name + "_rounds": [round(v, 3) for v in values] for name, values in ratios.items()})
    return result
