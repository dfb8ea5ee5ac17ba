"""The outer laws on several references (``python -m experiments.references``), on both plants."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.config import ReferencesConfig
from ddmr_mj.core.traces import divergence, robot_warnings
from ddmr_mj.studies.circle import CircleResult, run_circle, total_steps


def reference_configs(config: ReferencesConfig):
    """One experiment configuration per reference."""
    base = config.experiment
    return [
        dataclasses.replace(base, reference=dataclasses.replace(base.reference, name=name))
        for name in config.references
    ]


def references_steps(config: ReferencesConfig, timestep: float) -> int:
    return sum(total_steps(c, timestep) for c in reference_configs(config))


def run_references(config: ReferencesConfig, *, progress: Callable[[int], None] | None = None) -> list[CircleResult]:
    return [run_circle(c, progress=progress) for c in reference_configs(config)]


def reference_rows(results: list[CircleResult]) -> list[dict]:
    """Per reference, law, plant, torque setting and start: final and late position errors [m]."""
    rows = []
    for result in results:
        config = result.config
        late = result.reference.time >= 0.5 * config.duration
        for run in result.runs:
            distance = np.linalg.norm(run.traces.error[:, :, :2], axis=-1)
            for i, start in enumerate(result.start_rows):
                rows.append(
                    {
                        "reference": config.reference.name,
                        "outer": run.outer,
                        "inner": run.inner,
                        "plant": run.plant,
                        "torque_setting": run.torque_setting,
                        "start": start,
                        "final_position_error_m": distance[-1, i],
                        "max_position_error_second_half_m": np.max(distance[late, i]),
                        "diverged_at": run.diverged_at[i],
                        "divergence": divergence(run.traces, i, run.plant),
                        "mujoco_warnings": robot_warnings(run.traces, i),
                    }
                )
    return rows
