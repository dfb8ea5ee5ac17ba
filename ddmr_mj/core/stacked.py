"""Several closed-loop runs as one batch: cascades stacked row by row, traces split back. Pure NumPy.

A batch pays NumPy's and the plant's fixed cost per call once for all its rows, so running every
cascade of an experiment on one plant as one batch costs little more than running one of them.
:class:`StackedCascade` gives each cascade its own block of rows (its runs' starts) and calls it on
that block only, so that every row sees exactly the numbers it would see in a batch of its own:
the laws, the plants and the loop are element-wise in the batch dimension (batched and single runs
agree to the bit, ``tests/test_single.py``, ``tests/test_batch.py``), and
``tests/test_stacked.py`` checks the stacked runs against separate ones, bit for bit.
:func:`split_traces` cuts the batch's :class:`~ddmr_mj.core.traces.Traces` back into one per
cascade, with the divergences and MuJoCo warnings renumbered to each block's own robots.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.contract import ControlStep, Observation, control_step
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.outer import OuterCommand
from ddmr_mj.core.traces import Traces


class StackedCascade:
    """Cascades side by side in one batch: cascade ``i`` drives rows ``offsets[i]:offsets[i + 1]``.

    Args:
        cascades: controllers (:class:`~ddmr_mj.core.contract.Controller`), each called with the
            observation of its own rows.
        sizes: rows (robots) of each cascade, as many as ``cascades``.
    """

    def __init__(self, cascades, sizes):
        cascades, sizes = list(cascades), [int(n) for n in sizes]
        if not cascades or len(cascades) != len(sizes) or min(sizes) < 1:
            raise DdmrError(f"stacked cascades need one positive row count per cascade, got {sizes}")
        self.cascades, self.sizes = cascades, sizes
        self.blocks = [slice(a, b) for a, b in zip(np.cumsum([0] + sizes[:-1]), np.cumsum(sizes))]
        self.batch_size = sum(sizes)

    def reset(self) -> None:
        for cascade in self.cascades:
            cascade.reset()

    def __call__(self, obs: Observation) -> ControlStep:
        """The :class:`~ddmr_mj.core.contract.ControlStep` of every block, in row order."""
        if len(self.cascades) == 1:
            return control_step(self.cascades[0](obs), obs)
        steps = [
            control_step(cascade(obs.rows(rows)), obs.rows(rows)) for cascade, rows in zip(self.cascades, self.blocks)
        ]
        command = OuterCommand(
            np.concatenate([s.command.velocity for s in steps]),
            np.concatenate([s.command.error for s in steps]),
            np.concatenate([s.command.surface for s in steps]),
        )
        return ControlStep(
            np.concatenate([s.torque for s in steps]), command, np.concatenate([s.wheel_reference for s in steps])
        )


_PER_ROBOT = (
    "pose",
    "wheel_speeds",
    "torque",
    "torque_command",
    "error",
    "command",
    "outer_surface",
    "wheel_reference",
    "slip",
    "normal_force",
    "estimate",
    "wheel_angles",
    "gyro_rate",
)


def split_traces(traces: Traces, sizes) -> list[Traces]:
    """``traces`` of a stacked batch cut into blocks of ``sizes`` robots, each renumbered from 0."""
    sizes = [int(n) for n in sizes]
    if sum(sizes) != len(traces.diverged_at):
        raise DdmrError(f"blocks of {sizes} robots do not make a batch of {len(traces.diverged_at)}")
    parts, start = [], 0
    for size in sizes:
        rows = slice(start, start + size)
        fields = {name: _rows(getattr(traces, name), rows) for name in _PER_ROBOT}
        disturbance = traces.disturbance
        if disturbance is not None and disturbance.ndim == 3:
            disturbance = disturbance[:, rows]
        snapshots = traces.snapshots[:, rows] if traces.snapshots is not None else None
        reasons = traces.diverged_reason[rows] if traces.diverged_reason is not None else None
        warnings = None
        if traces.warnings is not None:
            warnings = tuple(
                {**w, "robot": w["robot"] - start} for w in traces.warnings if start <= w["robot"] < start + size
            )
        parts.append(
            dataclasses.replace(
                traces,
                **fields,
                diverged_at=traces.diverged_at[rows].copy(),
                disturbance=disturbance,
                snapshots=snapshots,
                diverged_reason=reasons,
                warnings=warnings,
            )
        )
        start += size
    return parts


def _rows(array, rows: slice):
    return None if array is None else np.ascontiguousarray(array[:, rows])
