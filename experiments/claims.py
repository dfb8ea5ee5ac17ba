"""The paper read against its own tables: the measurements behind docs/paper-notes.md, notes 27-33.

    python -m experiments.claims [--out DIR]

Writes config.json, claims.md and claims.json (about two minutes: one reading runs 10 s at a 10 us step).
"""

from __future__ import annotations

import sys

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.cli import config_from_args, config_parser, run_main

EXPERIMENT = EXPERIMENTS["claims"]


def main(argv=None) -> None:
    args = config_parser(EXPERIMENT.command, __doc__.split("\n")[0], EXPERIMENT.config_class).parse_args(argv)
    from ddmr_mj.app.runners import run_claims_experiment

    folder = run_claims_experiment(config_from_args(args, EXPERIMENT.config_class, EXPERIMENT.name), out=args.out)
    print(f"report: {folder / 'claims.md'}")


if __name__ == "__main__":
    sys.exit(run_main(main))
