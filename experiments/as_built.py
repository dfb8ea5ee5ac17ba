"""The robot as built, swept: each controller's margins in control rate, delay, encoders, gyro noise and supply.

    python -m experiments.as_built [--robots ddmr,pioneer3dx] [--seeds 3] [--realism as-built|lab]
        [--controller MODULE:FACTORY] [--executor process|dask|serial] [--workers N]
    python -m experiments.as_built --resume runs/.as_built-<stamp>.partial

Each item of the robot's loop varies on its own about its as_built.json profile, on both plants;
the definition is ddmr_mj/studies/as_built_study.py. Writes as_built.md, as_built.json, one figure
per robot, report.html and every run's row (runs.parquet). Killed at any moment, --resume goes on.
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main, select_renderer

EXPERIMENT = EXPERIMENTS["as_built"]


def main(argv=None) -> None:
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    run = p.add_argument_group("execution (changes no number)")
    run.add_argument(
        "--resume", default=None, help="go on with this study's folder (its configuration; no config flags)"
    )
    run.add_argument("--executor", default="process", help="serial, process (default) or dask")
    run.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    run.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (implies --executor dask)")
    run.add_argument("--batch-size", type=int, default=128, help="runs per task sent to a worker (default: 128)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.as_built import run_as_built_study
    from ddmr_mj.app.sweep import Execution

    config = None if args.resume else config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name)
    execution = Execution(
        executor=args.executor, workers=args.workers, batch_size=args.batch_size, scheduler=args.scheduler
    )
    folder = run_as_built_study(
        config, out=args.out, resume=args.resume, execution=execution, progress=not args.no_progress
    )
    print(f"report: {folder / 'as_built.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
