"""The SMC's chattering against the control step (the paper gives no step), on the analytic plant.

    python -m experiments.smc_step [--out DIR] [--timesteps 1e-3,1e-4,1e-5] [--duration 0.5] [--inner.eta 50000]

Writes config.json, smc_step.md and smc_step.json: wheel-speed error of SMC (Eq. (40)) and GFTSMC
(Eq. (34)) for a robot that starts on the reference, under the model uncertainty rho alone.
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main

EXPERIMENT = EXPERIMENTS["smc_step"]


def main(argv=None) -> None:
    args = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class).parse_args(argv)
    from ddmr_mj.app.runners import run_smc_step_experiment

    folder = run_smc_step_experiment(config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name), out=args.out)
    print(f"report: {folder / 'smc_step.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
