"""The statistics of a sweep's rows: intervals, paired comparisons between laws, sensitivity to model errors.

Rows are those of :func:`ddmr_mj.studies.sweep.run_batch` (one dict per run). A *group* is one
point, model error, reference, cascade and plant; within it the laws ran from the same starts
under the same disturbance seeds, so they are compared in pairs (same start, same seed). Every
interval is a 95 % bootstrap interval (``scipy.stats.bootstrap``, BCa, seeded, so that the
summary is the same at every rerun) that resamples disturbance seeds, each with all its starts
(:func:`by_seed`); a metric that is the same in every run has that value as its interval. Lower
is better for every metric compared here. Failed runs (diverged, raised) count as not converged
and as lost pairs, and are left out of the means. Nothing here writes a file.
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
    "peak_torque": "peak wheel torque given to the plant [N m]",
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
    if np.ptp(values) == 0:
        return centre, centre, centre
    if values.size < 3:
        return centre, math.nan, math.nan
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


def by_seed(rows: list[dict], value) -> np.ndarray:
    """The mean of ``value(row)`` over each seed's rows (its starts), one per seed, finite values only.

    Rows of one seed share one disturbance draw, so they are not independent samples: the
    intervals resample seeds, each with all its starts (a cluster bootstrap), and are conditional
    on the starts, which are a design, not a sample.
    """
    seeds: dict[int, list[float]] = {}
    for row in rows:
        v = value(row)
        if v is not None and math.isfinite(v):
            seeds.setdefault(row["seed_index"], []).append(v)
    return np.array([np.mean(v) for _, v in sorted(seeds.items())])


def _key(row, names) -> tuple:
    return tuple(row[name] for name in names)


def groups(rows: list[dict]) -> dict[tuple, list[dict]]:
    found: dict[tuple, list[dict]] = {}
    for row in rows:
        found.setdefault(_key(row, GROUP), []).append(row)
    return found


def converged(row: dict) -> bool:
    """Ran to the end and ended within the tolerances (a failed run has not converged)."""
    return row["status"] == "ok" and math.isfinite(row["converged_at"])


def law_summaries(rows: list[dict]) -> list[dict]:
    """Per group and law: runs, failures, the converged share (failures count as not converged),
    the median time to converge among the runs that did, and each metric's mean over the runs
    that ran to the end; intervals resample seeds (:func:`by_seed`)."""
    out = []
    for key, members in groups(rows).items():
        for law in sorted({row["law"] for row in members}):
            runs = [row for row in members if row["law"] == law]
            ok = [row for row in runs if row["status"] == "ok"]
            entry = dict(zip(GROUP, key), law=law, runs=len(runs), failed=len(runs) - len(ok))
            entry["converged"] = interval(by_seed(runs, lambda r: float(converged(r))))
            entry["median_converged_at"] = interval([r["converged_at"] for r in ok if converged(r)], np.median)
            entry["metrics"] = {
                name: interval(by_seed(ok, lambda r, n=name: r[n])) for name in METRICS if name != "converged_at"
            }
            out.append(entry)
    return out


def controller_label(row: dict) -> str:
    """The controller a row ran: ``paper-gftsmc``, ``feasible-smc``, ``feasible-kanayama``, or the
    spec of one of yours (``my_controller:make``)."""
    return row["law"] if row["cascade"] == "controller" else f"{row['cascade']}-{row['law']}"


def paired_comparisons(rows: list[dict], first: str = "gftsmc", second: str = "smc") -> list[dict]:
    """Per group: ``first`` against ``second`` on the same starts and seeds, per metric.

    ``first`` and ``second`` are inner-law names (``gftsmc``: compared within each cascade) or
    controllers as :func:`controller_label` names them (``feasible-gftsmc``, ``my_controller:make``:
    compared across cascades, on the same point, model error, reference and plant).

    ``difference``: the mean of first − second over the pairs in which both ran to the end and the
    metric is finite (``pairs``), with its interval (resampling seeds). ``first_wins`` /
    ``second_wins``: the share of all pairs in which that law has the lower value, a run that
    failed or never converged losing to one that did not (ties, and pairs where both failed, count
    for neither).
    """
    laws = {row["law"] for row in rows if row["cascade"] != "controller"}
    if not (first in laws and second in laws):  # controllers, across cascades
        rows = [dict(row, cascade="across cascades", law=controller_label(row)) for row in rows]
    out = []
    for key, members in groups(rows).items():
        by_law = {law: {_key(row, PAIR): row for row in members if row["law"] == law} for law in (first, second)}
        common = sorted(set(by_law[first]) & set(by_law[second]))
        if not common:
            continue
        entry = dict(zip(GROUP, key), first=first, second=second, pairs=len(common), metrics={})
        for name in METRICS:

            def value(row, name=name):
                return row[name] if row["status"] == "ok" else math.inf  # a failed run loses

            a = np.array([value(by_law[first][k]) for k in common], dtype=float)
            b = np.array([value(by_law[second][k]) for k in common], dtype=float)
            both = np.isfinite(a) & np.isfinite(b)
            pairs = [{"seed_index": k[1], "d": a[i] - b[i]} for i, k in enumerate(common) if both[i]]
            entry["metrics"][name] = {
                "difference": interval(by_seed(pairs, lambda r: r["d"])),
                "pairs": int(both.sum()),
                "first_wins": float(np.mean(a < b)),
                "second_wins": float(np.mean(b < a)),
            }
        out.append(entry)
    return out


def itae_total(row: dict) -> float:
    """ITAE of x_e + y_e + theta_e: the posture-tracking score the sensitivity ranking uses."""
    return row["ITAE_x"] + row["ITAE_y"] + row["ITAE_theta"]


def sensitivity(rows: list[dict]) -> list[dict]:
    """Each model error against the nominal model, per cascade, plant and law, paired (same
    reference, point, start and seed): the relative change of the mean of :func:`itae_total`
    (a ratio of means, over the pairs where both ran, with its interval resampling seeds), and the
    change in the shares that converged and that failed; largest change first."""
    from scipy import stats

    match = ("point", "reference", "cascade", "plant", "law") + PAIR
    nominal = {_key(row, match): row for row in rows if row["model_error"] == "nominal"}
    out = []
    for error in sorted({row["model_error"] for row in rows} - {"nominal"}):
        cells: dict[tuple, list[tuple[dict, dict]]] = {}
        for row in rows:
            base = nominal.get(_key(row, match)) if row["model_error"] == error else None
            if base is not None:
                cells.setdefault((row["cascade"], row["plant"], row["law"]), []).append((row, base))
        for (cascade, plant, law), pairs in sorted(cells.items()):
            both = [(r, b) for r, b in pairs if r["status"] == "ok" and b["status"] == "ok"]
            seeds: dict[int, list[float]] = {}
            for r, b in both:
                seeds.setdefault(r["seed_index"], [0.0, 0.0])
                seeds[r["seed_index"]][0] += itae_total(r)
                seeds[r["seed_index"]][1] += itae_total(b)
            with_error, without = (np.array(v) for v in zip(*seeds.values())) if seeds else (np.array([]), np.array([]))
            change = (math.nan,) * 3
            if len(with_error):
                centre = float(with_error.sum() / without.sum() - 1.0)
                change = (centre, centre, centre) if np.ptp(with_error / without) == 0 else (centre, math.nan, math.nan)
                if len(with_error) >= 3 and np.ptp(with_error / without) > 0:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        ci = stats.bootstrap(
                            (with_error, without),
                            lambda x, y, axis=-1: np.mean(x, axis=axis) / np.mean(y, axis=axis) - 1.0,
                            paired=True,
                            vectorized=True,
                            confidence_level=CONFIDENCE,
                            n_resamples=RESAMPLES,
                            method="percentile",
                            rng=np.random.default_rng(0),
                        ).confidence_interval
                    change = (centre, float(ci.low), float(ci.high))
            out.append(
                {
                    "model_error": error,
                    "cascade": cascade,
                    "plant": plant,
                    "law": law,
                    "pairs": len(pairs),
                    "itae_change": change,
                    "converged_change": float(np.mean([converged(r) - converged(b) for r, b in pairs])),
                    "failed_change": float(np.mean([(r["status"] != "ok") - (b["status"] != "ok") for r, b in pairs])),
                }
            )
    return sorted(out, key=lambda e: -abs(e["itae_change"][0]) if math.isfinite(e["itae_change"][0]) else 0.0)


def status_counts(rows: list[dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts
