"""``python -m experiments.bench``: the speed figures in one run folder, as one JSON object."""

from __future__ import annotations

import json
import pathlib
import time

from ddmr_mj.reports.format import json_ready, write_json
from ddmr_mj.reports.rundir import new_run_dir, write_config
from ddmr_mj.reports.sweep import Execution, run_sweep
from ddmr_mj.studies.bench import BenchConfig, bench, sweep_config


def run_bench_experiment(config: BenchConfig, *, out, sweep: bool = True) -> tuple[pathlib.Path, dict]:
    """(the run folder, the figures); the 200-run sweep runs end to end inside the folder."""
    with new_run_dir(out, "bench") as run:
        write_config(run.work, "bench", config)
        result = bench(config)
        if sweep:
            begin = time.perf_counter()
            _, ran = run_sweep(sweep_config(config), out=run.work / "sweep", execution=Execution(), progress=False)
            result["sweep_runs"] = ran
            result["sweep_runs_per_s"] = ran / (time.perf_counter() - begin)
        write_json(run.work / "bench.json", result)
    return run.final, json.loads(json.dumps(json_ready(result)))
