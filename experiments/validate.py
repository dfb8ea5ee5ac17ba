"""Open-loop validation of the MuJoCo robot against the analytic Lagrange model.

    python -m experiments.validate [--out DIR] [--model PATH] [--wheels RIGHT,LEFT] [--study false]

Writes a run folder with config.json, validation.json, validation.md, paths.png and gaps.png.
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main

EXPERIMENT = EXPERIMENTS["validate"]


def main(argv=None) -> None:
    args = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class).parse_args(argv)
    from ddmr_mj.app.runners import run_validation_experiment

    folder, payload = run_validation_experiment(
        config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name), out=args.out
    )
    worst = max(row["position_gap_fraction"] for row in payload["profiles"].values())
    print(f"worst open-loop gap {worst * 100:.4f} % of path length; report: {folder / 'validation.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
