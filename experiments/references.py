"""The paper's outer law and the corrected one on four references, on both plants.

    python -m experiments.references [--out DIR] [--references circle,line] [--experiment.FIELD VALUE ...]

Runs the counter-clockwise circle (the paper's), the clockwise circle, a straight line and a
figure-eight with the inner GFTSMC, and writes config.json, references.md, references.json and
references.png.
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main, select_renderer

EXPERIMENT = EXPERIMENTS["references"]


def main(argv=None) -> None:
    p = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    select_renderer("none")
    from ddmr_mj.app.runners import run_references_experiment

    config = config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name)
    folder = run_references_experiment(config, out=args.out, progress=not args.no_progress)
    print(f"report: {folder / 'references.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
