"""The as-built study's files: as_built.md, as_built.json, runs.parquet and one figure per robot."""

from __future__ import annotations

import math
import pathlib

from ddmr_mj.core.schema import to_dict
from ddmr_mj.reports.format import table, write_json
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.reports.plots import plt, save
from ddmr_mj.reports.sweep import write_rows
from ddmr_mj.studies.as_built_study import ITEMS, AsBuiltStudyConfig, item_values, margins, text_of


def _margin_text(entry: dict) -> str:
    failed = f" ({entry['failed_runs']} runs failed)" if entry["failed_runs"] else ""
    if not math.isfinite(entry["margin"]):
        return "none" + failed
    interval = "" if not math.isfinite(entry["low"]) else f" [{entry['low']:g}, {entry['high']:g}]"
    return f"{entry['margin']:g}{interval}{failed}"


def write_study(folder: pathlib.Path, config: AsBuiltStudyConfig, rows: list[dict], profiles: dict[str, dict]) -> dict:
    found = margins(rows, config, profiles)
    payload = {"config": to_dict(config), "profiles": profiles, "margins": found, "runs": len(rows)}
    write_json(folder / "as_built.json", payload)
    write_rows(folder / "runs.parquet", rows)
    figures = [_figure(folder, config, robot, found, profiles[robot]) for robot in config.robots]
    lines = [
        f"# The robot as built, swept (`--realism {config.level}`)",
        "",
        f"{len(rows)} runs: {', '.join(config.robots)}; {config.seeds} seeds x {config.starts} starts; "
        f"{', '.join(config.plants)}; {config.duration:g} s each. Each item of the loop varies on its own about the "
        "robot's profile (`models/<robot>/as_built.json`), the others at the profile's. A point converges when every "
        "run of it ends within 2 cm and 0.02 rad of the reference (true pose); the margin is the most degraded value "
        "the controller reaches from the profile's, converging at every value on the way, with its 2.5-97.5 % range "
        "over bootstrap resamples of the seeds (`ddmr_mj/studies/as_built_study.py`). A less degraded value need not "
        "converge (the figures show each value's share, the profile's value dotted).",
        "",
    ]
    for robot in config.robots:
        profile = ", ".join(f"{ITEMS[item][2]} {profiles[robot][item]:g}" for item in config.items)
        lines += [f"## {robot}", "", f"Its profile: {profile}.", ""]
        header = ["plant", "controller"] + [f"{ITEMS[item][2]}: margin" for item in config.items]
        body = []
        keys = sorted({(e["plant"], e["controller"]) for e in found if e["robot"] == robot})
        for plant, controller in keys:
            cells = []
            for item in config.items:
                entry = next((e for e in found if (e["robot"], e["item"], e["plant"], e["controller"]) == (robot, item, plant, controller)), None)  # fmt: skip
                cells.append("-" if entry is None else _margin_text(entry))
            body.append([plant, controller, *cells])
        lines += [*table(header, body), "", f"![{robot}]({figures[config.robots.index(robot)]})", ""]
    text = "\n".join(lines) + "\n"
    (folder / "as_built.md").write_text(text)
    write_report_html(folder, text, title="the robot as built, swept")
    return payload


def _figure(folder, config, robot: str, found: list[dict], profile: dict) -> str:
    fig, axes = plt.subplots(1, len(config.items), figsize=(3.2 * len(config.items) + 1.0, 3.4), squeeze=False)
    axes = axes[0]
    controllers = sorted({e["controller"] for e in found if e["robot"] == robot})
    colours = {name: plt.cm.tab10(i % 10) for i, name in enumerate(controllers)}  # one colour a controller
    for ax, item in zip(axes, config.items):
        values = item_values(config, item, profile)
        for entry in sorted((e for e in found if e["robot"] == robot and e["item"] == item), key=lambda e: e["plant"]):
            shares = [entry["converged_share"][text_of(v)] for v in values]
            mujoco = entry["plant"] == "mujoco"
            ax.plot(
                values, shares, "-" if mujoco else "--", marker="o" if mujoco else "x", color=colours[entry["controller"]],
                label=entry["controller"] if mujoco or "mujoco" not in config.plants else None, alpha=0.85,
            )  # fmt: skip
        ax.set_xlabel(ITEMS[item][2])
        ax.set_ylim(-0.05, 1.05)
        ax.axvline(profile[item], color="0.6", lw=0.8, ls=":")  # the profile's value
        if item in ("rate", "encoders") and len(values) > 1:
            ax.set_xscale("log")
    axes[0].set_ylabel("converged share")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=len(controllers), fontsize=7)
    fig.suptitle(
        f"{robot}: converged share against each item of the loop (solid, o: MuJoCo; dashed, x: analytic; dotted: the profile's)"
    )
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    name = f"as_built_{pathlib.Path(robot).stem}.png"
    save(fig, folder / name)
    return name
