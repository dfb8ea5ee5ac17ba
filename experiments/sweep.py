"""Monte Carlo sweep: GFTSMC against SMC over disturbance seeds, starts and model errors, on both plants.

    python -m experiments.sweep --seeds 200 [--out runs] [--starts lhs --start-count 64]
        [--model-error m=0.2 --model-error coriolis=eq33] [--vary outer.alpha=5,10,20]
        [--executor process|dask|serial] [--workers N] [--scheduler tcp://HOST:8786]
    python -m experiments.sweep --resume runs/.sweep-<stamp>.partial

Writes one row per run (runs.parquet, runs.csv), summary.json, sweep.md and its figures.
Killed at any moment, the folder keeps every finished batch and --resume goes on from there.
"""

from __future__ import annotations

import pathlib
import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main, select_renderer
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.schema import leaves

EXPERIMENT = EXPERIMENTS["sweep"]


def main(argv=None) -> None:
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    run = p.add_argument_group("execution (changes no number)")
    run.add_argument("--resume", default=None, help="go on with this sweep folder (its configuration; no config flags)")
    run.add_argument("--executor", default="process", help="serial, process (default) or dask")
    run.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    run.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (implies --executor dask)")
    run.add_argument("--batch-size", type=int, default=128, help="runs per task sent to a worker (default: 128)")
    run.add_argument("--threads", type=int, default=1, help="MuJoCo rollout threads per worker (default: 1)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.sweep import Execution, run_sweep

    config = None
    if args.resume is not None:
        given = [leaf.path for leaf in leaves(EXPERIMENT.config_class) if getattr(args, leaf.path) is not None]
        if given or args.config:
            raise DdmrError("--resume takes the folder's own configuration: give no configuration flags with it")
    else:
        config = config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name)
    execution = Execution(
        executor=args.executor,
        workers=args.workers,
        batch_size=args.batch_size,
        threads=args.threads,
        scheduler=args.scheduler,
    )
    folder, ran = run_sweep(
        config, out=args.out, resume=args.resume, execution=execution, progress=not args.no_progress
    )
    if args.resume is not None and ran == 0 and folder == pathlib.Path(args.resume):
        print(f"nothing to do: every run of {folder} is done")
    print(f"report: {folder / 'sweep.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
