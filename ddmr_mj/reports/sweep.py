"""A sweep's files: its rows as Parquet parts and tables, its traces, and its report.

The folder a sweep runs in (:mod:`ddmr_mj.app.sweep`) holds ``parts/part-<run id>.parquet`` (the
rows of one finished batch, written to a temporary name and renamed, so a part is whole or
absent whenever the sweep is killed; with ``--traces``, ``traces/part-<run id>.npz`` beside it)
and, once every run is in, ``runs.parquet`` and ``runs.csv`` (one row per run, in plan order),
``summary.json``, ``sweep.md``, ``report.html`` and the figures.
"""

from __future__ import annotations

import math
import os
import pathlib

from ddmr_mj.core.config import SweepConfig
from ddmr_mj.reports.format import table, write_json, write_npz
from ddmr_mj.reports.html import write_report_html
from ddmr_mj.studies import sweep_stats
from ddmr_mj.studies.sweep import COLUMNS

PARTS = "parts"
TRACES = "traces"
_INTEGER_COLUMNS = ("start_index", "seed_index")
_TEXT_COLUMNS = ("run_id", "status", "reason", "point", "model_error", "reference", "cascade", "law", "plant")


def _schema():
    import pyarrow as pa

    def kind(name):
        if name in _INTEGER_COLUMNS:
            return pa.int64()
        return pa.string() if name in _TEXT_COLUMNS else pa.float64()

    return pa.schema([(name, kind(name)) for name in COLUMNS])


def write_rows(path: pathlib.Path, rows: list[dict]) -> None:
    """``rows`` as a Parquet file at ``path``, written whole or not at all."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow_table = pa.Table.from_pylist(rows, schema=_schema())
    temporary = path.with_name(path.name + ".tmp")
    pq.write_table(arrow_table, temporary)
    os.replace(temporary, path)


def write_traces(path: pathlib.Path, traces: dict) -> None:
    """One batch's traces (``run_id``, ``time`` and (T, B, ...) arrays) as .npz, whole or not at all."""
    path.parent.mkdir(exist_ok=True)
    temporary = path.with_name(path.name + ".tmp.npz")
    write_npz(temporary, traces)
    os.replace(temporary, path)


def read_rows(folder: pathlib.Path) -> list[dict]:
    """Every row in the folder's parts, each run once (a temporary file left by a kill is removed)."""
    import pyarrow.parquet as pq

    parts = folder / PARTS
    rows, seen = [], set()
    for stray in sorted(parts.glob("*.tmp")) + sorted((folder / TRACES).glob("*.tmp.npz")):
        stray.unlink()
    for orphan in sorted((folder / TRACES).glob("part-*.npz")):  # killed between its traces and its part
        if not (parts / (orphan.stem + ".parquet")).exists():
            orphan.unlink()
    for path in sorted(parts.glob("part-*.parquet")):
        for row in pq.read_table(path).to_pylist():
            if row["run_id"] not in seen:
                seen.add(row["run_id"])
                rows.append(row)
    return rows


# --- the report -------------------------------------------------------------------------------


def write_report(folder: pathlib.Path, config: SweepConfig, rows: list[dict]) -> None:
    """runs.parquet, runs.csv, summary.json, sweep.md and the figures."""
    import pyarrow as pa
    import pyarrow.csv

    write_rows(folder / "runs.parquet", rows)
    pyarrow.csv.write_csv(pa.Table.from_pylist(rows, schema=_schema()), folder / "runs.csv")
    laws = sweep_stats.law_summaries(rows)
    pairs = sweep_stats.paired_comparisons(rows, *config.compare)
    ranking = sweep_stats.sensitivity(rows)
    write_json(
        folder / "summary.json",
        {"status": sweep_stats.status_counts(rows), "laws": laws, "paired": pairs, "sensitivity": ranking},
    )
    from ddmr_mj.reports import sweep_figures

    figures = sweep_figures.write_figures(folder, config, rows, ranking)
    text = _markdown(config, rows, laws, pairs, ranking, figures)
    (folder / "sweep.md").write_text(text)
    write_report_html(folder, text, title="Monte Carlo sweep")


def _ci(value: tuple[float, float, float], fmt: str = ".4g") -> str:
    centre, low, high = value
    if not math.isfinite(centre):
        return "–"
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{centre:{fmt}}"
    return f"{centre:{fmt}} [{low:{fmt}}, {high:{fmt}}]"


def _group_name(entry: dict) -> str:
    parts = [entry["cascade"], entry["plant"], entry["reference"]]
    if entry["model_error"] != "nominal":
        parts.append(f"model error {entry['model_error']}")
    if entry["point"]:
        parts.append(entry["point"])
    return ", ".join(parts)


def _markdown(config: SweepConfig, rows, laws, pairs, ranking, figures) -> str:
    sections = [
        _header(config, rows),
        _laws_section(laws),
        _pairs_section(pairs, *config.compare) if pairs else [],
        _ranking_section(ranking) if ranking else [],
        _failed_section([row for row in rows if row["status"] != "ok"]),
        ["", "## Figures", ""] + [f"![{caption}]({name})\n\n{caption}\n" for name, caption in figures],
        ["", "Every row is in `runs.parquet` / `runs.csv`; `summary.json` holds these tables as numbers.", ""],
    ]
    return "\n".join(line for section in sections for line in section)


def _header(config: SweepConfig, rows) -> list[str]:
    seeds, starts = config.seeds, len({row["start_index"] for row in rows})
    counts = sweep_stats.status_counts(rows)
    torque = "unlimited torque" if config.paper_torque == "unlimited" else "under the motor limit"
    return [
        "# Sweep",
        "",
        f"{len(rows)} runs: {seeds} disturbance seeds x {starts} starts ({config.starts}) x "
        f"{', '.join(config.cascades)} cascades x {', '.join(config.inner_laws)} x {', '.join(config.plants)}"
        + (f" x {len(config.model_errors)} model errors besides the nominal" if config.model_errors else "")
        + (f" x the points of {'; '.join(config.vary)}" if config.vary else "")
        + ". Status: "
        + ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
        + ".",
        "",
        f"Robot `{config.robot.model}`; paper cascade: outer law `{config.outer_law}` with the inner law, "
        f"{torque}, {config.duration:g} s; feasible cascade: the traction-feasible one under the motor limit, "
        f"{config.feasible.duration:g} s. Disturbance: {config.disturbance.describe()}; the same draw for every law "
        "and plant at one seed. Intervals are 95 % bootstrap intervals (BCa) that resample disturbance seeds, each "
        "with all its starts: they are conditional on the starts. Converged means within "
        f"{config.feasible.position_tolerance * 100:g} cm and {config.feasible.heading_tolerance:g} rad from some time "
        "to the end of the run; a failed run (diverged, raised) has not converged and is left out of the means.",
    ]


_LAW_METRICS = ("ITAE_x", "ITAE_y", "ITAE_theta", "IAE_right", "peak_torque", "time_over_grip", "torque_variation")


def _laws_section(laws) -> list[str]:
    header = ["group", "law", "runs", "failed", "converged", "median time to converge, converged runs [s]"]
    header += ["ITAE x", "ITAE y", "ITAE θ", "IAE right wheel", "peak torque [N m]", "time over grip [s]"]
    header += ["torque variation [N m]"]
    rows = [
        [_group_name(entry), entry["law"], entry["runs"], entry["failed"], _ci(entry["converged"], ".0%")]
        + [_ci(entry["median_converged_at"], ".3g")]
        + [_ci(entry["metrics"][name]) for name in _LAW_METRICS]
        for entry in laws
    ]
    return ["", "## Each law", ""] + table(header, rows)


def _pairs_section(pairs, first: str, second: str) -> list[str]:
    a, b = _law_title(first), _law_title(second)
    header = ["group", "pairs", "metric", "pairs where both ran", f"{a} − {b}", f"{a} wins", f"{b} wins"]
    rows = [
        [_group_name(entry), entry["pairs"], sweep_stats.METRICS[name], value["pairs"], _ci(value["difference"])]
        + [f"{value['first_wins']:.0%}", f"{value['second_wins']:.0%}"]
        for entry in pairs
        for name, value in entry["metrics"].items()
    ]
    return [
        "",
        f"## {a} against {b}, pair by pair",
        "",
        f"The same start and the same disturbance seed. {a} − {b}: the mean difference over the pairs in which "
        f"both ran to the end (negative: {a} lower, i.e. better), with its interval. Wins: the share of all pairs "
        "in which a law has the lower value; a run that failed, or never converged, loses to one that did not.",
        "",
    ] + table(header, rows)


def _ranking_section(ranking) -> list[str]:
    header = ["model error", "cascade", "plant", "law", "pairs", "ITAE change", "converged change", "failed change"]
    rows = [
        [e["model_error"], e["cascade"], e["plant"], e["law"], e["pairs"], _ci(e["itae_change"], "+.2%")]
        + [f"{e['converged_change']:+.1%}", f"{e['failed_change']:+.1%}"]
        for e in ranking
    ]
    return [
        "",
        "## Sensitivity to the controller's model",
        "",
        "Each model error against the nominal model on the same runs (same cascade, plant, law, start and seed): "
        "the relative change of the mean of ITAE(x_e) + ITAE(y_e) + ITAE(θ_e) over the pairs where both ran, "
        "and the change in the shares that converge and that fail; largest change first.",
        "",
    ] + table(header, rows)


def _law_title(name: str) -> str:
    """GFTSMC and SMC as the paper writes them; any other controller as named."""
    return {"gftsmc": "GFTSMC", "smc": "SMC"}.get(name, name)


_FAILED_SHOWN = 50


def _failed_section(failed) -> list[str]:
    if not failed:
        return []
    header = ["run", "group", "law", "start", "seed", "status", "reason"]
    rows = [
        [row["run_id"], _group_name(row), row["law"], row["start_index"], row["seed_index"], row["status"]]
        + [row["reason"]]
        for row in failed[:_FAILED_SHOWN]
    ]
    if len(failed) > _FAILED_SHOWN:
        rows.append(["…", f"{len(failed) - _FAILED_SHOWN} more in runs.csv", "", "", "", "", ""])
    return ["", "## Runs that failed", ""] + table(header, rows)
