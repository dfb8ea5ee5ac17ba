"""``ddmr-mj EXPERIMENT [flags]``: every experiment from any folder, once the package is installed.

The same experiments and flags as ``python -m experiments.EXPERIMENT`` (which keeps working from
the checkout): ``ddmr-mj circle --renderer egl``, ``ddmr-mj scorecard --quick``.
"""

from __future__ import annotations

import importlib
import sys

from ddmr_mj.app.registry import EXPERIMENTS


def main(argv: list[str] | None = None) -> int:
    """Run ``argv[0]``'s experiment with the rest of ``argv``; its exit status (2 for a bad input)."""
    from ddmr_mj.cli import run_main

    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        width = max(len(name) for name in EXPERIMENTS)
        lines = [f"  {name:<{width}}  {e.summary}" for name, e in EXPERIMENTS.items()]
        print("usage: ddmr-mj EXPERIMENT [flags]   (ddmr-mj EXPERIMENT --help: its flags)\n\nexperiments:")
        print("\n".join(lines))
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in EXPERIMENTS:
        print(f"error: unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    return run_main(importlib.import_module(f"experiments.{name}").main, rest)
