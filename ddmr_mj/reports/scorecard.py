"""The scorecard's files: every row with its robot, the card as Markdown, JSON and a figure, and the page to open."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from ddmr_mj.core.references import reference_label
from ddmr_mj.reports.format import number, table, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.sweep import TRACES, _schema
from ddmr_mj.studies.scorecard import (
    ROBOTS,
    SCORE_COLUMNS,
    CardRobot,
    ScorecardConfig,
    best_of_columns,
    controllers,
    path_gaps,
    score,
)


def read_paths(folder: pathlib.Path) -> dict[str, np.ndarray]:
    """Each run's (K, 2) x, y [m] every 0.1 s, by run id, from the folder's traces parts."""
    paths = {}
    for part in sorted((folder / TRACES).glob("part-*.npz")):
        with np.load(part) as arrays:
            for run_id, path in zip(arrays["run_id"], arrays["path"]):
                paths[str(run_id)] = path
    return paths


def write_scorecard(folder: pathlib.Path, config: ScorecardConfig, rows: list[dict], paths, motor_limits) -> dict:
    """runs.parquet, scorecard.json, scorecard.md, scorecard.png and report.html; returns the JSON payload."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema().append(pa.field("robot", pa.string()))
    pq.write_table(pa.Table.from_pylist(rows, schema=schema), folder / "runs.parquet")
    entries = score(rows, path_gaps(rows, paths), motor_limits)
    best = best_of_columns(entries)
    payload = {"card": config.title, "is_v1": config.is_v1, "controllers": list(controllers(config))}
    payload.update(motor_limits_Nm=motor_limits, scores=entries, best=[list(k) + [v] for k, v in sorted(best.items())])
    write_json(folder / "scorecard.json", payload)
    figure = _figure(folder / "scorecard.png", config, entries)
    text = "\n".join(_markdown(config, rows, entries, best, figure, motor_limits))
    (folder / "scorecard.md").write_text(text)
    write_report_html(folder, text, title="scorecard")
    return payload


def _markdown(config: ScorecardConfig, rows, entries, best, figure: str, motor_limits) -> list[str]:
    names = controllers(config)
    lines = [
        f"# Scorecard: {config.title}",
        "",
        f"{len(rows)} runs: {len(config.robots)} robots ({', '.join(config.robots)}) x {len(config.references)} "
        f"references ({', '.join(config.references)})"
        + (f" and {len(config.paths)} of yours ({', '.join(config.paths)})" if config.paths else "")
        + f" x {len(names)} controllers x both plants, "
        f"{'2 starts x 1 seed' if config.quick else '8 starts x 4 seeds'} (a Latin hypercube within 2 reference radii, any heading), {config.duration:g} s each, "
        "under each robot's motor limit (definition: `ddmr_mj/studies/scorecard.py`). Converged: within 1 cm and "
        "0.01 rad to the end of the run. The paper's cascades track the reference as printed; the feasible ones, "
        "Kanayama and yours the reference slowed to what the robot can do where it cannot follow it as given.",
        "",
        *_robots(config, motor_limits),
        "",
        "## Each controller, over every robot and reference",
        "",
        *_overall(entries, names),
        "",
        "## Each robot and reference",
        "",
        "**Bold**: the best of the column among the controllers of that robot and reference (no mark on a tie).",
        "",
        *_cells(entries, best),
        "",
        f"![Converged share and median time to converge]({figure})",
        "",
        "Every run is a row of `runs.parquet` (the sweep's columns and its robot); `scorecard.json` holds these "
        "tables as numbers.",
        "",
    ]
    return lines


def _robots(config: ScorecardConfig, motor_limits) -> list[str]:
    header = ["robot", "v_d [m/s]", "omega_d [rad/s]", "motor limit [N m]", "tyres", "disturbance"]
    body = []
    for robot in config.robots:
        card = ROBOTS.get(robot, CardRobot())
        tyres = f"{card.wheel_shape} (the card's)" if card.wheel_shape else "the file's"
        scaled = "as given" if card.disturbance_scaling == "none" else f"scaled by {card.disturbance_scaling}"
        body.append([robot, f"{card.speed:g}", f"{card.turn_rate:g}", number(motor_limits[robot], 3), tyres, scaled])
    return table(header, body)


def _overall(entries, names) -> list[str]:
    header = ["controller", "cells converged everywhere", "converged", "median time to converge [s]"]
    header += ["worst peak torque / motor limit", "diverged or failed"]
    body = []
    for name in names:
        mine = [e for e in entries if e["controller"] == name]
        if not mine:
            continue
        runs = sum(e["runs"] for e in mine)
        share = sum(e["converged"] * e["runs"] for e in mine) / runs
        times = [e["median_converged_at"] for e in mine if math.isfinite(e["median_converged_at"])]
        everywhere = sum(e["converged"] == 1.0 for e in mine)
        body.append(
            [name, f"{everywhere} / {len(mine)}", f"{share:.0%}", number(np.median(times) if times else None, 3)]
            + [number(max(e["peak_torque_over_limit"] for e in mine), 3), sum(e["failed"] for e in mine)]
        )
    return table(header, body)


def _cells(entries, best) -> list[str]:
    header = ["robot", "reference", "controller"] + [heading for heading, _ in SCORE_COLUMNS.values()]
    body = []
    for e in entries:
        cells = [e["robot"], reference_label(e["reference"]), e["controller"]]
        for column in SCORE_COLUMNS:
            text = (
                f"{e[column]:.0%}"
                if column == "converged"
                else str(e[column])
                if column == "failed"
                else number(e[column], 3)
            )
            marked = best.get((e["robot"], e["reference"], column)) == e["controller"]
            cells.append(f"**{text}**" if marked else text)
        body.append(cells)
    return table(header, body)


def _figure(path: pathlib.Path, config: ScorecardConfig, entries) -> str:
    """Converged share and median time to converge: controller x (robot, reference) maps."""
    from ddmr_mj.reports.plots import plt, save

    names = [n for n in controllers(config) if any(e["controller"] == n for e in entries)]
    cells = sorted({(e["robot"], e["reference"]) for e in entries})
    share, median = np.full((len(names), len(cells)), np.nan), np.full((len(names), len(cells)), np.nan)
    for e in entries:
        i, j = names.index(e["controller"]), cells.index((e["robot"], e["reference"]))
        share[i, j], median[i, j] = e["converged"], e["median_converged_at"]
    median[~np.isfinite(median)] = np.nan
    fig, axes = plt.subplots(
        2, 1, figsize=(max(8, 0.7 * len(cells) + 3), 1.1 * len(names) + 4), constrained_layout=True
    )
    for ax, values, title, colours in (
        (axes[0], share, "converged share", "RdYlGn"),
        (axes[1], median, "median time to converge [s] (blank: none converged)", "viridis_r"),
    ):
        image = ax.imshow(values, cmap=colours, aspect="auto", vmin=0 if values is share else None)
        ax.set_title(title)
        ax.set_yticks(range(len(names)), names)
        labels = [f"{r.replace('_', chr(10))}\n{reference_label(ref)}" for r, ref in cells]
        ax.set_xticks(range(len(cells)), labels, fontsize=7)
        for i in range(len(names)):
            for j in range(len(cells)):
                if np.isfinite(values[i, j]):
                    label = f"{values[i, j]:.0%}" if values is share else f"{values[i, j]:.3g}"
                    ax.text(j, i, label, ha="center", va="center", fontsize=7)
        fig.colorbar(image, ax=ax)
    return save(fig, path).name
