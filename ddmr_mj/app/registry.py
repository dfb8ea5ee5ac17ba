"""Every experiment of ``python -m experiments.<name>``, in one table.

An experiment is its command line (``experiments/<name>.py``, a thin CLI), its configuration class
(every field a flag, :mod:`ddmr_mj.cli`), its study (:mod:`ddmr_mj.studies`), its report
(:mod:`ddmr_mj.reports`) and its runner (:mod:`ddmr_mj.app.runners`, :mod:`ddmr_mj.app.sweep`,
:mod:`ddmr_mj.app.bench`). The command lines take their configuration class from here, and
``tests/test_registry.py`` holds the rest to it: the README's table of experiments, the catalogue of bad inputs, the
interruption and determinism tables and the ``experiments/`` modules each name exactly these.
Adding an experiment is its own files plus one entry here.
"""

from __future__ import annotations

import dataclasses
import importlib

from ddmr_mj.core.registry import Registry


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One experiment: ``python -m experiments.<name>``."""

    name: str
    config: str  # "module:Class" of its configuration (``config.json`` holds it, ``--config`` reads it back)
    summary: str  # one line: what it runs
    deterministic: bool = True  # the same command writes the same bytes (not so for timings)

    @property
    def command(self) -> str:
        return f"python -m experiments.{self.name}"

    @property
    def config_class(self) -> type:
        """The configuration class (imported when asked for: the bench's imports MuJoCo)."""
        module, name = self.config.split(":")
        return getattr(importlib.import_module(module), name)


_CONFIG = "ddmr_mj.core.config"
EXPERIMENTS: Registry[Experiment] = Registry(
    "experiment",
    {
        e.name: e
        for e in (
            Experiment("circle", f"{_CONFIG}:ExperimentConfig", "the paper's Section 4 on both plants, and the feasible cascades"),
            Experiment("grid", f"{_CONFIG}:GridConfig", "the feasible GFTSMC from a grid of starts per reference, on both plants"),
            Experiment("claims", f"{_CONFIG}:ExperimentConfig", "the measurements behind the paper-notes on the paper's claims"),
            Experiment("validate", f"{_CONFIG}:ValidationConfig", "open-loop MuJoCo against the Lagrange model, and its settings"),
            Experiment("references", f"{_CONFIG}:ReferencesConfig", "the outer laws on the circles, a line and a figure-eight"),
            Experiment("smc_step", f"{_CONFIG}:SmcStepConfig", "the SMC's chattering against the control step"),
            Experiment("sweep", f"{_CONFIG}:SweepConfig", "GFTSMC against SMC over disturbance seeds, starts and plants"),
            Experiment("scorecard", "ddmr_mj.studies.scorecard:ScorecardConfig", "every controller, yours too, on scorecard v1: 3 robots x 4 references, both plants"),
            Experiment("as_built", "ddmr_mj.studies.as_built_study:AsBuiltStudyConfig", "each controller's margins in the loop as built: rate, delay, encoders, gyro, supply"),
            Experiment("bench", "ddmr_mj.studies.bench:BenchConfig", "the speed of every engine, as ratios", deterministic=False),
        )
    },
)  # fmt: skip
