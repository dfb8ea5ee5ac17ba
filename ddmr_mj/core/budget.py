"""What a run will hold in memory, checked before it starts, so a huge duration fails in a second, not an hour. Pure Python.

A run records every signal at every sample (:class:`~ddmr_mj.core.traces.Traces`), so its
memory grows with its robot-steps: robots times samples. The experiments call
:func:`check_robot_steps` with their total before their first step, and the reference sampler
checks its own arrays, so a duration whose records cannot fit is a one-line error naming the
flags to change instead of an out-of-memory crash partway through.
"""

from __future__ import annotations

import math
import os

from ddmr_mj.core.errors import DdmrError

MAX_SAMPLES = 10**12  # more samples than any memory holds; keeps the count a finite integer

# Bytes one robot-step keeps: the closed-loop Traces' 24 floats (pose 3, wheel speeds 2, torque 2,
# command torque 2, error 3, command 2, surface 2, wheel reference 2, disturbance 2, slip 2,
# normal force 2) and as much again for the metrics and figures computed from them.
TRACE_BYTES_PER_ROBOT_STEP = 2 * 8 * 24
REFERENCE_BYTES_PER_SAMPLE = 8 * 8  # time, pose (3), velocity (2) and the integer grid


def sample_count(duration: float, timestep: float, what: str = "a duration") -> int:
    """Samples of the grid 0, timestep, ..., duration: round(duration / timestep) + 1, at least two.

    Raises:
        DdmrError: fewer than two samples (the duration is shorter than a step), or more than
            :data:`MAX_SAMPLES` (or a ratio that is not finite).
    """
    ratio = duration / timestep
    if not math.isfinite(ratio) or ratio > MAX_SAMPLES:
        raise DdmrError(
            f"{what} of {duration:g} s at a {timestep:g} s timestep is more than {MAX_SAMPLES:.0e} steps;"
            " shorten the duration or raise the timestep"
        )
    samples = int(round(ratio)) + 1
    if samples < 2:
        raise DdmrError(f"{what} of {duration:g} s is shorter than one {timestep:g} s step; lengthen it")
    return samples


def available_memory() -> int:
    """Memory this process may still take [bytes]: Linux's MemAvailable, else the physical memory."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory(needed: float, what: str, remedy: str) -> None:
    """Raise :class:`DdmrError` if ``needed`` bytes exceed :func:`available_memory`."""
    free = available_memory()
    if needed > free:
        raise DdmrError(f"{what} would need about {_gib(needed)} of memory and {_gib(free)} is free; {remedy}")


def check_robot_steps(
    robot_steps: int,
    what: str = "this run",
    remedy: str = "shorten --duration, raise --timestep or run fewer starts and laws",
) -> None:
    """Refuse a run of ``robot_steps`` (robots x samples) whose traces cannot fit in memory."""
    check_memory(robot_steps * TRACE_BYTES_PER_ROBOT_STEP, f"{what}: {robot_steps:.3g} robot-steps", remedy)


def check_samples(samples: int, duration: float, timestep: float) -> None:
    """Refuse a reference of ``samples`` (``duration`` [s] at ``timestep`` [s]) that cannot fit in memory."""
    check_memory(
        samples * REFERENCE_BYTES_PER_SAMPLE,
        f"a duration of {duration:g} s at a {timestep:g} s timestep ({samples:.3g} samples)",
        "shorten the duration or raise the timestep",
    )


def _gib(size: float) -> str:
    return f"{size / 2**30:.3g} GiB"
