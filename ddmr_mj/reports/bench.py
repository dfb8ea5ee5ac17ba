"""``python -m experiments.bench``: the speed figures in one run folder, as one JSON object."""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from ddmr_mj.reports.format import json_ready, write_json
from ddmr_mj.reports.rundir import new_run_dir, write_config
from ddmr_mj.reports.sweep import Execution, run_sweep
from ddmr_mj.studies.bench import (
    BenchConfig,
    bench,
    rollout_step_us,
    sweep_config,
    sweep_physics_over_rollout,
    sweep_robot_steps,
)


def run_bench_experiment(config: BenchConfig, *, out, sweep: bool = True) -> tuple[pathlib.Path, dict]:
    """(the run folder, the figures); the sweeps and the circle experiment (where ``sweep``) run end to
    end inside the folder."""
    with new_run_dir(out, "bench") as run:
        write_config(run.work, "bench", config)
        result = bench(config)
        if sweep:
            begin = time.perf_counter()
            _, ran = run_sweep(sweep_config(config), out=run.work / "sweep", execution=Execution(), progress=False)
            result["sweep_runs"] = ran
            result["sweep_runs_per_s"] = ran / (time.perf_counter() - begin)
            result.update(sweep_over_rollout(config, run.work))
            result["circle_end_to_end_s"] = circle_end_to_end_s(run.work / "circle")
        write_json(run.work / "bench.json", result)
    return run.final, json.loads(json.dumps(json_ready(result)))


def circle_end_to_end_s(out: pathlib.Path) -> float:
    """Wall time [s] of the README's first command, ``python -m experiments.circle --renderer egl``,
    in a process of its own as a user starts it (the interpreter, the imports, the runs, the figures
    and the video), its run folder under ``out``."""
    import subprocess
    import sys

    from ddmr_mj.core.errors import DdmrError

    command = [sys.executable, "-m", "experiments.circle", "--renderer", "egl", "--out", str(out), "--no-progress"]
    begin = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - begin
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise DdmrError(f"the end-to-end circle run failed (exit status {done.returncode}): {last}")
    return elapsed


def sweep_over_rollout(config: BenchConfig, work: pathlib.Path) -> dict:
    """``sweep_over_rollout_paper`` and ``_feasible``: the wall time of each cascade's sweep of
    ``config.rollout_sweep_seeds`` seeds (10^7 robot-steps) on the MuJoCo robot, end to end (its
    process pool, files and all), over what open-loop
    ``mujoco.rollout`` takes for the same robot-steps (its per-robot-step figure, all cores, in the
    same round); the median of ``config.sweep_rounds`` interleaved rounds."""
    import os

    from ddmr_mj.mj.loading import load_robot
    from ddmr_mj.mj.settings import ModelSettings

    cold = load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))
    ratios: dict[str, list[float]] = {}
    for round_index in range(config.sweep_rounds):
        for cascade in ("paper", "feasible"):
            sweep = sweep_config(config, cascade, plants=("mujoco",), seeds=config.rollout_sweep_seeds)
            begin = time.perf_counter()
            folder = work / f"sweep-{cascade}-{round_index}"
            _, ran = run_sweep(sweep, out=folder, execution=Execution(), progress=False)
            elapsed = time.perf_counter() - begin
            floor = rollout_step_us(cold, config.batch, config.steps, os.cpu_count() or 1) * 1e-6
            ratios.setdefault(f"sweep_over_rollout_{cascade}", []).append(
                elapsed / (floor * sweep_robot_steps(sweep, ran))
            )
            ratios.setdefault(f"sweep_physics_over_rollout_{cascade}", []).append(
                sweep_physics_over_rollout(config, cascade)
            )
    result = {name: float(np.median(values)) for name, values in ratios.items()}
    result.update({name + "_rounds": [round(v, 3) for v in values] for name, values in ratios.items()})
    return result
