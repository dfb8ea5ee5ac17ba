"""Scorecard: your controller beside the built-in ones on scorecard v1, on both plants.

    python -m experiments.scorecard --controller MODULE:FACTORY [--quick] [--controller ...]
        [--executor process|dask|serial] [--workers N]

The three shipped robots x the four references x starts x disturbance seeds, every controller
under its robot's motor limit (the definition: ddmr_mj/studies/scorecard.py). Writes scorecard.md,
scorecard.json, scorecard.png, report.html and every run's row (runs.parquet).
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main, select_renderer

EXPERIMENT = EXPERIMENTS["scorecard"]


def main(argv=None) -> None:
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    run = p.add_argument_group("execution (changes no number)")
    run.add_argument("--executor", default="process", help="serial, process (default) or dask")
    run.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    run.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (implies --executor dask)")
    run.add_argument("--batch-size", type=int, default=128, help="runs per task sent to a worker (default: 128)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.scorecard import run_scorecard
    from ddmr_mj.app.sweep import Execution

    config = config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name)
    execution = Execution(
        executor=args.executor, workers=args.workers, batch_size=args.batch_size, scheduler=args.scheduler
    )
    folder = run_scorecard(config, out=args.out, execution=execution, progress=not args.no_progress)
    print(f"report: {folder / 'scorecard.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
