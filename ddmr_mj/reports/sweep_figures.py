"""The figures of a sweep, each read at a glance: distributions per law, the map of converged
starts, time to converge against the initial error, and the sensitivity ranking."""

from __future__ import annotations

import pathlib

import numpy as np

from ddmr_mj.reports.plots import plt, save
from ddmr_mj.studies.sweep_stats import converged

LAW_COLOURS = {"gftsmc": "tab:blue", "smc": "tab:orange"}
DISTRIBUTION_METRICS = (
    ("ITAE_x", "ITAE x_e [m s²]"),
    ("ITAE_y", "ITAE y_e [m s²]"),
    ("ITAE_theta", "ITAE θ_e [rad s²]"),
    ("IAE_right", "IAE right wheel [rad]"),
    ("peak_torque", "peak torque [N m]"),
    ("torque_variation", "torque variation [N m]"),
)


def _cells(rows):
    """(cascade, plant) pairs in the order they appear."""
    seen = []
    for row in rows:
        cell = (row["cascade"], row["plant"])
        if cell not in seen:
            seen.append(cell)
    return seen


def _ok(rows, **match):
    return [r for r in rows if r["status"] == "ok" and all(r[k] == v for k, v in match.items())]


def _failed(rows, **match) -> int:
    return sum(r["status"] != "ok" and all(r[k] == v for k, v in match.items()) for r in rows)


def _note_failures(ax, rows, laws, **match):
    """Write under each law's place how many of its runs failed (diverged or raised): they have no values."""
    for i, law in enumerate(laws):
        failed = _failed(rows, law=law, **match)
        if failed:
            total = failed + len(_ok(rows, law=law, **match))
            ax.text(
                i + 1,
                0.96,
                f"{failed} of {total} failed",
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="top",
                fontsize=7,
                color="tab:red",
                bbox=dict(facecolor="white", alpha=0.8, edgecolor="none"),
            )


def _note_unmeasured(ax, rows, laws, metric, **match):
    """Write under each law's place where its runs ended but give no value of ``metric`` (a controller
    of yours reports no wheel-speed reference, so no wheel-speed error)."""
    unmeasured = 0
    for i, law in enumerate(laws):
        values = [r[metric] for r in _ok(rows, law=law, **match)]
        if values and not any(np.isfinite(v) for v in values):
            unmeasured += 1
            ax.text(i + 1, 0.5, "not measured", transform=ax.get_xaxis_transform(), ha="center", va="center",
                    fontsize=7, color="0.4")  # fmt: skip
    if laws and unmeasured == len(laws):
        ax.set_yticks([])  # an axis with no value on it has no scale either


def write_figures(folder: pathlib.Path, config, rows: list[dict], ranking: list[dict]) -> list[tuple[str, str]]:
    """Write the figures; returns (file name, caption) of each."""
    nominal = [row for row in rows if row["model_error"] == "nominal"]
    laws = sorted({row["law"] for row in rows})
    figures = [_distributions(folder, nominal, laws), _convergence_vs_error(folder, config, nominal, laws)]
    if config.starts != "paper":
        figures.append(_start_map(folder, config, nominal, laws))
    if ranking:
        figures.append(_sensitivity(folder, ranking))
    return figures


def _distributions(folder, rows, laws):
    cells = _cells(rows)
    figure, axes = plt.subplots(
        len(DISTRIBUTION_METRICS),
        len(cells),
        figsize=(3.2 * len(cells), 2.1 * len(DISTRIBUTION_METRICS)),
        squeeze=False,
    )
    for j, (cascade, plant) in enumerate(cells):
        ran = [
            law
            for law in laws
            if any(r["cascade"] == cascade and r["plant"] == plant and r["law"] == law for r in rows)
        ]
        for i, (metric, label) in enumerate(DISTRIBUTION_METRICS):
            ax = axes[i, j]
            data = [[r[metric] for r in _ok(rows, cascade=cascade, plant=plant, law=law)] for law in ran]
            data = [np.asarray(d, dtype=float)[np.isfinite(d)] if len(d) else np.array([np.nan]) for d in data]
            parts = ax.boxplot(data, tick_labels=ran, patch_artist=True, widths=0.6, showfliers=True)
            for patch, law in zip(parts["boxes"], ran):
                patch.set_facecolor(LAW_COLOURS.get(law, "tab:gray"))
                patch.set_alpha(0.6)
            if all(len(d) and np.all(d > 0) for d in data):
                ax.set_yscale("log")
            _note_failures(ax, rows, ran, cascade=cascade, plant=plant)
            _note_unmeasured(ax, rows, ran, metric, cascade=cascade, plant=plant)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
            if i == 0:
                ax.set_title(f"{cascade} cascade, {plant}", fontsize=9)
            ax.tick_params(labelsize=7)
    figure.suptitle(
        "Distribution over seeds and starts, per law (nominal model; failed runs have no values)", fontsize=10
    )
    save(figure, folder / "sweep_distributions.png")
    return (
        "sweep_distributions.png",
        "Each metric's distribution per law, over every seed and start (box: quartiles; whiskers: 1.5 IQR).",
    )


def _convergence_vs_error(folder, config, rows, laws):
    """Time to converge per start: against the initial position error, or start by start where the
    design has few distinct errors (the paper's two starts are both sqrt(5) m away)."""
    cells = _cells(rows)
    figure, axes = plt.subplots(1, len(cells), figsize=(3.6 * len(cells), 3.4), squeeze=False)
    starts = sorted({(r["start_index"], r["start_x"], r["start_y"], r["start_theta"]) for r in rows})
    categorical = len({round(r["initial_position_error"], 6) for r in rows}) < 5
    rng = np.random.default_rng(0)  # jitter only, for a readable strip plot
    for j, (cascade, plant) in enumerate(cells):
        ax = axes[0, j]
        end = config.duration if cascade == "paper" else config.feasible.duration
        for k, law in enumerate(laws):
            runs = _ok(rows, cascade=cascade, plant=plant, law=law)
            if categorical:
                x = np.array([r["start_index"] for r in runs]) + (k - 0.5 * (len(laws) - 1)) * 0.25
                x = x + rng.uniform(-0.06, 0.06, len(x))
            else:
                x = np.array([r["initial_position_error"] for r in runs])
            time = np.array([r["converged_at"] for r in runs])
            converged = np.isfinite(time)
            colour = LAW_COLOURS.get(law)
            ax.scatter(x[converged], time[converged], s=8, alpha=0.4, color=colour, label=law)
            if (~converged).any():
                ax.scatter(
                    x[~converged],
                    np.full((~converged).sum(), end),
                    s=14,
                    marker="x",
                    color=colour,
                    label=f"{law}: not converged ({(~converged).sum()})",
                )
            failed = _failed(rows, cascade=cascade, plant=plant, law=law)
            if failed:
                ax.plot([], [], " ", label=f"{law}: {failed} failed")
        if categorical:
            ax.set_xticks([i for i, *_ in starts], [f"({x:g}, {y:g}, {t:.3g})" for _, x, y, t in starts], fontsize=7)
            ax.set_xlabel("start (x, y, θ)")
        else:
            ax.set_xlabel("initial position error [m]")
        ax.set_ylabel("time to converge [s]")
        ax.set_ylim(0, end * 1.08)
        ax.set_title(f"{cascade} cascade, {plant}", fontsize=9)
        ax.legend(fontsize=7)
    figure.suptitle("Time to converge (1 cm, 0.01 rad); x at the top: not converged by the end of the run", fontsize=10)
    save(figure, folder / "sweep_convergence.png")
    return (
        "sweep_convergence.png",
        "Time to converge per start (or against the initial position error); a cross at the top: not converged by the end of the run.",
    )


def _start_map(folder, config, rows, laws):
    cells = _cells(rows)
    figure, axes = plt.subplots(
        len(cells), len(laws), figsize=(3.0 * len(laws) + 1.2, 2.9 * len(cells)), squeeze=False, layout="constrained"
    )
    x0, y0, _ = config.reference.start
    for i, (cascade, plant) in enumerate(cells):
        for j, law in enumerate(laws):
            ax = axes[i, j]
            runs = [r for r in rows if (r["cascade"], r["plant"], r["law"]) == (cascade, plant, law)]  # failed ones too
            by_start: dict[int, list] = {}
            for r in runs:
                by_start.setdefault(r["start_index"], []).append(r)
            xs = np.array([v[0]["start_x"] for v in by_start.values()])
            ys = np.array([v[0]["start_y"] for v in by_start.values()])
            share = np.array([np.mean([converged(r) for r in v]) for v in by_start.values()])
            points = ax.scatter(xs, ys, c=share, cmap="RdYlGn", vmin=0, vmax=1, s=30, edgecolors="k", linewidths=0.3)
            ax.plot([x0], [y0], "k*", markersize=10)
            ax.set_aspect("equal")
            ax.set_title(f"{cascade}, {plant}, {law}", fontsize=8)
            ax.tick_params(labelsize=7)
    figure.colorbar(points, ax=axes.ravel().tolist(), label="share of seeds converged", shrink=0.6)
    figure.suptitle("Which starts converge (star: the reference's start) [m]", fontsize=10)
    save(figure, folder / "sweep_starts.png")
    return (
        "sweep_starts.png",
        "Each start, coloured by the share of disturbance seeds from which it converged (a failed run has not).",
    )


def _sensitivity(folder, ranking):
    figure, ax = plt.subplots(figsize=(7, 0.4 * len(ranking) + 1.6))
    names = [f"{e['model_error']} ({e['cascade']}, {e['plant']}, {e['law']})" for e in ranking][::-1]
    centre = np.array([e["itae_change"][0] for e in ranking][::-1]) * 100
    low = np.array([e["itae_change"][1] for e in ranking][::-1]) * 100
    high = np.array([e["itae_change"][2] for e in ranking][::-1]) * 100
    errors = np.vstack([np.nan_to_num(centre - low), np.nan_to_num(high - centre)])
    ax.barh(names, centre, xerr=errors, color=np.where(centre > 0, "tab:red", "tab:green"), alpha=0.7, capsize=3)
    ax.axvline(0, color="k", linewidth=0.8)
    ax.set_xlabel("change of mean ITAE(x) + ITAE(y) + ITAE(θ) [%]")
    ax.set_title("Sensitivity to the controller's model (95 % intervals)", fontsize=10)
    save(figure, folder / "sweep_sensitivity.png")
    return (
        "sweep_sensitivity.png",
        "The model errors ranked by how much they change the tracking error, with 95 % intervals.",
    )
