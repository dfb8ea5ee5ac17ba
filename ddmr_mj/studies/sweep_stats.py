"""The statistics of a sweep's rows: intervals, paired comparisons between laws, sensitivity to model errors.

Rows are those of :func:`ddmr_mj.studies.sweep.run_batch` (one dict per run). A *group* is one
point, model error, reference, cascade and plant; within it the laws ran from the same starts
under the same disturbance seeds, so they are compared in pairs (same start, same seed). Every
interval is a 95 % bootstrap interval (``scipy.stats.bootstrap``, BCa, seeded, so that the
summary is the same at every rerun); a metric that is the same in every run has that value as its
interval. Lower is better for every metric compared here. Nothing here writes a file.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

GROUP = ("point", "model_error", "reference", "cascade", "plant")
PAIR = ("start_index", "seed_index")
# The metrics the summary compares, with the words the report uses for them.
METRICS = {
    "ITAE_x": "ITAE of x_e [m s^2]",
    "ITAE_y": "ITAE of y_e [m s^2]",
    "ITAE_theta": "ITAE of theta_e [rad s^2]",
    "IAE_right": "IAE of the right wheel's speed error [rad]",
    "IAE_left": "IAE of the left wheel's speed error [rad]",
    "converged_at": "time to converge (1 cm, 0.01 rad) [s]",
    "peak_torque": "peak wheel torque [N m]",
    "time_over_grip": "time over the tyres' grip [s]",
    "torque_variation": "total variation of the torque [N m]",
}
CONFIDENCE = 0.95
RESAMPLES = 2000


def interval(values, statistic=np.mean, seed: int = 0) -> tuple[float, float, float]:
    """(statistic, low, high) of ``values`` with its 95 % bootstrap interval; NaN where there are none."""
    from scipy import stats

    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return math.nan, math.nan, math.nan
    centre = float(statistic(values))
    if values.size < 3 or np.ptp(values) == 0:
        return centre, (centre if np.ptp(values) == 0 else math.nan), (centre if np.ptp(values) == 0 else math.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BCa warns on (near-)degenerate resamples; percentile is the fallback
        for method in ("BCa", "percentile"):
            result = stats.bootstrap(
                (values,),
                statistic,
                confidence_level=CONFIDENCE,
                n_resamples=RESAMPLES,
                method=method,
                rng=np.random.default_rng(seed),
            )
            low, high = result.confidence_interval
            if np.isfinite(low) and np.isfinite(high):
                return centre, float(low), float(high)
    return centre, math.nan, math.nan


def _key(row, names) -> tuple:
    return tuple(row[name] for name in names)


def groups(rows: list[dict]) -> dict[tuple, list[dict]]:
    found: dict[tuple, list[dict]] = {}
    for row in rows:
        found.setdefault(_key(row, GROUP), []).append(row)
    return found


def law_summaries(rows: list[dict], duration_of) -> list[dict]:
    """Per group and law: runs, failures, converged share, and each metric's mean with its interval.

    ``duration_of(cascade)`` is the length of that cascade's runs [s] (converged means before its end).
    """
    out = []
    for key, members in groups(rows).items():
        for law in sorted({row["law"] for row in members}):
            runs = [row for row in members if row["law"] == law]
            ok = [row for row in runs if row["status"] == "ok"]
            converged = np.array([row["converged_at"] < duration_of(row["cascade"]) for row in ok], dtype=float)
            entry = dict(zip(GROUP, key), law=law, runs=len(runs), failed=len(runs) - len(ok))
            entry["converged"] = interval(converged) if len(ok) else (math.nan,) * 3
            finite = [row["converged_at"] for row in ok if math.isfinite(row["converged_at"])]
            entry["median_converged_at"] = interval(finite, np.median)
            entry["metrics"] = {name: interval([row[name] for row in ok]) for name in METRICS if name != "converged_at"}
            out.append(entry)
    return out


def paired_comparisons(rows: list[dict], first: str = "gftsmc", second: str = "smc") -> list[dict]:
    """Per group: ``first`` minus ``second`` on the same starts and seeds, per metric: the mean
    difference with its interval, and the share of pairs each law wins (lower value; ties to neither)."""
    out = []
    for key, members in groups(rows).items():
        by_law = {
            law: {_key(row, PAIR): row for row in members if row["law"] == law and row["status"] == "ok"}
            for law in (first, second)
        }
        common = sorted(set(by_law[first]) & set(by_law[second]))
        if not common:
            continue
        entry = dict(zip(GROUP, key), first=first, second=second, pairs=len(common), metrics={})
        for name in METRICS:
            a = np.array([by_law[first][k][name] for k in common], dtype=float)
            b = np.array([by_law[second][k][name] for k in common], dtype=float)
            both = np.isfinite(a) & np.isfinite(b)
            difference = interval(a[both] - b[both])
            entry["metrics"][name] = {
                "difference": difference,
                "first_wins": float(np.mean(a < b)) if len(a) else math.nan,  # inf (never converged) loses
                "second_wins": float(np.mean(b < a)) if len(a) else math.nan,
                "pairs": int(both.sum()),
            }
        out.append(entry)
    return out


def itae_total(row: dict) -> float:
    """ITAE of x_e + y_e + theta_e: the posture-tracking score the sensitivity ranking uses."""
    return row["ITAE_x"] + row["ITAE_y"] + row["ITAE_theta"]


def sensitivity(rows: list[dict]) -> list[dict]:
    """Each model error against the nominal model, paired (same law, cascade, plant, start, seed):
    the mean relative change of :func:`itae_total` with its interval, and the change in converged
    share; sorted by the size of the change, largest first."""
    nominal = {
        _key(row, ("point", "reference", "cascade", "plant", "law") + PAIR): row
        for row in rows
        if row["model_error"] == "nominal" and row["status"] == "ok"
    }
    errors = sorted({row["model_error"] for row in rows} - {"nominal"})
    out = []
    for error in errors:
        change, converged = [], []
        for row in rows:
            if row["model_error"] != error or row["status"] != "ok":
                continue
            base = nominal.get(_key(row, ("point", "reference", "cascade", "plant", "law") + PAIR))
            if base is None:
                continue
            change.append(itae_total(row) / itae_total(base) - 1.0)
            converged.append(float(math.isfinite(row["converged_at"])) - float(math.isfinite(base["converged_at"])))
        if change:
            out.append(
                {
                    "model_error": error,
                    "pairs": len(change),
                    "itae_change": interval(change),
                    "converged_change": float(np.mean(converged)),
                }
            )
    return sorted(out, key=lambda entry: -abs(entry["itae_change"][0]) if math.isfinite(entry["itae_change"][0]) else 0)


def status_counts(rows: list[dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts
