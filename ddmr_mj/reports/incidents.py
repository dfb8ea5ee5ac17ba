"""The report section every experiment shares: each run that diverged, and each MuJoCo warning.

A run that diverges stops with its time, plant, reason and last state that is a result
(:func:`ddmr_mj.core.traces.divergence`); a MuJoCo warning is listed also when its run went on
(:func:`ddmr_mj.core.traces.robot_warnings`). The rows handed in are those of a report's JSON
("runs", "rows"): each carries ``divergence`` and ``mujoco_warnings`` beside what identifies it.
"""

from __future__ import annotations

from ddmr_mj.core.traces import Traces, divergence, robot_warnings
from ddmr_mj.reports.format import number, pose, table

_LABEL_KEYS = ("reference", "profile", "plant", "torque_setting", "outer", "inner", "law")


def run_label(row: dict) -> str:
    """What identifies a run in a table: its reference, plant, torque setting, laws and start."""
    parts = [str(row[key]) for key in _LABEL_KEYS if row.get(key) is not None]
    if row.get("start") is not None:
        parts.append(f"start {pose(row['start'])}")
    return ", ".join(parts)


def incident_rows(label: dict, traces: Traces, plant: str, starts) -> list[dict]:
    """One row per start of a batch (a start may be none: an open-loop profile): ``label``, the
    start, its divergence and its MuJoCo warnings."""
    return [
        {
            **label,
            "plant": plant,
            "start": None if start is None else [float(v) for v in start],
            "divergence": divergence(traces, i, plant),
            "mujoco_warnings": robot_warnings(traces, i),
        }
        for i, start in enumerate(starts)
    ]


def incident_lines(rows: list[dict], runs: int | None = None) -> list[str]:
    """The Markdown section: a table of divergences and one of MuJoCo warnings (or a sentence saying there were none).

    ``runs``: how many runs there were, where ``rows`` holds only those with an incident (default: ``len(rows)``).
    """
    runs = len(rows) if runs is None else runs
    diverged = [row for row in rows if row.get("divergence")]
    warned = [(row, w) for row in rows for w in row.get("mujoco_warnings") or ()]
    lines = ["## Divergences and MuJoCo warnings", ""]
    if diverged:
        body = [
            [
                run_label(row),
                number(d["time_s"], 4),
                d["reason"] or "–",
                f"{pose(d['last_pose'])} at {number(d['last_time_s'], 4)} s" if d["last_pose"] else "none: its start",
                ", ".join(number(v, 4) for v in d["last_wheel_speeds_rad_s"] or ()) or "–",
            ]
            for row in diverged
            for d in (row["divergence"],)
        ]
        header = ["run", "stopped at [s]", "why", "last state that is a result", "its wheel speeds [rad/s]"]
        lines += [f"{len(diverged)} of {runs} runs diverged and stopped there:", "", *table(header, body), ""]
    else:
        lines += [f"None of the {runs} runs diverged.", ""]
    if warned:
        body = [
            [run_label(row), w["warning"], str(w["count"]), number(w["first_s"], 4), number(w["last_s"], 4)]
            for row, w in warned
        ]
        header = ["run", "MuJoCo warning", "times", "first at [s]", "last at [s]"]
        lines += ["MuJoCo warned, in these runs:", "", *table(header, body), ""]
    else:
        lines += ["MuJoCo raised no warning in any run.", ""]
    return lines
