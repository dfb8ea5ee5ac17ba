"""The as-built study's files: as_built.md, as_built.json, runs.parquet and one figure per robot."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from ddmr_mj.core.schema import to_dict
from ddmr_mj.reports.format import table, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.plots import plt, save
from ddmr_mj.reports.sweep import write_rows
from ddmr_mj.studies.as_built_study import ITEMS, AsBuiltStudyConfig, item_values, margins


def _margin_text(entry: dict) -> str:
    if not math.isfinite(entry["margin"]):
        return "none"
    interval = "" if not math.isfinite(entry["low"]) else f" [{entry['low']:g}, {entry['high']:g}]"
    return f"{entry['margin']:g}{interval}"


def write_study(folder: pathlib.Path, config: AsBuiltStudyConfig, rows: list[dict], supplies: dict[str, float]) -> dict:
    found = margins(rows, config, supplies)
    payload = {"config": to_dict(config), "supplies_V": supplies, "margins": found, "runs": len(rows)}
    write_json(folder / "as_built.json", payload)
    write_rows(folder / "runs.parquet", rows)
    figures = [_figure(folder, config, robot, found, supplies) for robot in config.robots]
    lines = [
        f"# The robot as built, swept (`--realism {config.level}`)",
        "",
        f"{len(rows)} runs: {', '.join(config.robots)}; {config.seeds} seeds x {config.starts} starts; "
        f"{', '.join(config.plants)}; {config.duration:g} s each. Each item of the loop varies on its own about the "
        "robot's profile (`models/<robot>/as_built.json`), the others at the profile's. A point converges when every "
        "run of it ends within 2 cm and 0.02 rad of the reference (true pose); the margin is the most degraded value "
        "tested at which the controller, and every less degraded value, converges, with its 2.5-97.5 % range over "
        "bootstrap resamples of the seeds (`ddmr_mj/studies/as_built_study.py`).",
        "",
    ]
    for robot in config.robots:
        lines += [f"## {robot} (supply {supplies[robot]:g} V)", ""]
        header = ["plant", "controller"] + [f"{ITEMS[item][2]}: margin" for item in ITEMS]
        body = []
        keys = sorted({(e["plant"], e["controller"]) for e in found if e["robot"] == robot})
        for plant, controller in keys:
            cells = []
            for item in ITEMS:
                entry = next((e for e in found if (e["robot"], e["item"], e["plant"], e["controller"]) == (robot, item, plant, controller)), None)  # fmt: skip
                cells.append("-" if entry is None else _margin_text(entry))
            body.append([plant, controller, *cells])
        lines += [*table(header, body), "", f"![{robot}]({figures[config.robots.index(robot)]})", ""]
    text = "\n".join(lines) + "\n"
    (folder / "as_built.md").write_text(text)
    write_report_html(folder, text, title="the robot as built, swept")
    return payload


def _figure(folder, config, robot: str, found: list[dict], supplies) -> str:
    fig, axes = plt.subplots(1, len(ITEMS), figsize=(3.2 * len(ITEMS), 3.2))
    for ax, item in zip(np.atleast_1d(axes), ITEMS):
        values = item_values(config, item, supplies[robot])
        for entry in (e for e in found if e["robot"] == robot and e["item"] == item):
            shares = [entry["converged_share"][f"{v:g}"] for v in values]
            style = "-" if entry["plant"] == "mujoco" else "--"
            ax.plot(values, shares, style, marker="o", label=f"{entry['controller']} ({entry['plant']})")
        ax.set_xlabel(ITEMS[item][2])
        ax.set_ylim(-0.05, 1.05)
        if item in ("rate", "encoders"):
            ax.set_xscale("log")
    np.atleast_1d(axes)[0].set_ylabel("converged share")
    np.atleast_1d(axes)[-1].legend(fontsize=6, loc="lower right")
    fig.suptitle(f"{robot}: converged share against each item of the loop (solid: MuJoCo, dashed: analytic)")
    name = f"as_built_{pathlib.Path(robot).stem}.png"
    save(fig, folder / name)
    return name
