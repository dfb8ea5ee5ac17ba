"""Which starts the feasible cascade brings onto each reference, and how fast: a grid of starts on both plants.

    python -m experiments.grid [--model PATH] [--references circle,line] [--speed 0.2 --turn-rate 1]

Writes config.json, grid.md, grid.json and grid_mujoco.png / grid_analytic.png. Runs 120 starts
per reference for 20 s on both plants (a few minutes per reference on two cores).
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main, select_renderer

EXPERIMENT = EXPERIMENTS["grid"]


def main(argv=None) -> None:
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.runners import run_grid_experiment

    folder = run_grid_experiment(
        config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name), out=args.out, progress=not args.no_progress
    )
    print(f"report: {folder / 'grid.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
