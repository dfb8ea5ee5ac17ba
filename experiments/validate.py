"""Open-loop validation of the MuJoCo robot against the analytic Lagrange model.

    python -m experiments.validate [--out DIR] [--model PATH] [--wheels RIGHT,LEFT] [--study false]

Writes a run folder with config.json, validation.json, validation.md, paths.png and gaps.png.
"""

from __future__ import annotations

import sys

from ddmr_mj.cli import config_from_args, config_parser, run_main
from ddmr_mj.core.config import ValidationConfig


def main(argv=None) -> None:
    args = config_parser("python -m experiments.validate", __doc__.split("\n")[0], ValidationConfig).parse_args(argv)
    from ddmr_mj.reports.experiments import run_validation_experiment

    folder, payload = run_validation_experiment(config_from_args(args, ValidationConfig, "validate"), out=args.out)
    worst = max(row["position_gap_fraction"] for row in payload["profiles"].values())
    print(f"worst open-loop gap {worst * 100:.3f} % of path length; report: {folder / 'validation.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
