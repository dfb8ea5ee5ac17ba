"""The robot as built, swept: how far each controller's loop can be slowed, delayed and degraded and still converge.

For each robot, each item of its loop is varied on its own about the robot's as-built profile
(``--realism lab``, the default, or ``as-built``), the others held at the profile's: the control rate, the
delay, the encoders' counts per revolution, the gyro's noise (density, bias and walk together, by
a factor) and the motor's supply voltage (a share of the profile's). Each item is one sweep
(:class:`~ddmr_mj.core.config.SweepConfig` with ``--vary realism.<item>=...``), so a row of this
study is a sweep row, run on the sweep's engine (resumable, Dask) with its robot and item.

Each robot runs as the scorecard runs it (:data:`ddmr_mj.studies.scorecard.ROBOTS`: its references'
scale, tyres and disturbance) on its reference, from a Latin hypercube of starts within two
reference radii, every controller under the motor's limit: the paper's cascade (its outer law with
the GFTSMC and the SMC inner laws), the feasible GFTSMC and SMC, Kanayama + computed torque, and
any controller of yours.

**Margins.** Each item's values include the profile's own. A point *converges* when every run of it (every seed and start) ends within 2 cm and
0.02 rad of the reference on its true pose (:data:`~ddmr_mj.core.realism.AS_BUILT_TOLERANCE`). The
default loop is ``lab``'s: on odometry and gyro alone (``as-built``) the estimate drifts, and the
true pose with it, so that a long run ends outside any fixed bar whatever the controller. A
controller's margin on an item is the most degraded value it reaches from the profile's, converging
at every value tested on the way (the lowest rate, the largest delay, the fewest counts, the largest
noise factor, the lowest supply). A less degraded value need not converge: at 1 kHz a wheel speed
taken as the difference of two counts over one period is quantised to 2 pi / (counts x period), 6
rad/s on 1024 counts (the figures show every value's converged share). A margin's interval is the
2.5-97.5 % range of that margin over bootstrap resamples of the seeds (each with all its starts). A
margin is one of the values tested, never interpolated; "none" where the profile's own value does
not converge. A run that
failed (diverged, raised) counts as not converged, and the report says how many did.
"""

from __future__ import annotations

import dataclasses
import math
import zlib

import numpy as np

from ddmr_mj.core.config import PLANTS, SweepConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plugins import controller_settings_field, load_factory, settings_by_controller
from ddmr_mj.core.realism import AS_BUILT_TOLERANCE, RealismConfig
from ddmr_mj.core.schema import setting
from ddmr_mj.studies.scorecard import ROBOTS, CardRobot, card_sweep
from ddmr_mj.studies.sweep_stats import controller_label, converged

# Each item: (its realism field, whether a larger value is the less degraded one, its heading).
ITEMS = {
    "rate": ("control_rate", True, "control rate [Hz]"),
    "delay": ("delay", False, "delay [s]"),
    "encoders": ("encoder_ticks", True, "encoder counts per revolution"),
    "gyro": ("gyro_noise_scale", False, "gyro noise x the profile's"),
    "supply": ("supply_voltage", True, "supply [V]"),
}
RESAMPLES = 1000


@dataclasses.dataclass(frozen=True)
class AsBuiltStudyConfig:
    """The study: robots, controllers, plants, seeds, and the values each item of the loop takes."""

    robots: tuple[str, ...] = setting(tuple(ROBOTS), "robots: shipped names or MJCF files", flag="--robots")
    items: tuple[str, ...] = setting(tuple(ITEMS), f"items of the loop to vary: {', '.join(ITEMS)}", flag="--items")
    level: str = setting("lab", "the loop each item varies about: lab (with motion capture), or as-built (odometry and gyro only)", flag="--realism")  # fmt: skip
    controllers: tuple[str, ...] = setting(
        (), "a controller of yours, MODULE:FACTORY (repeat for several)", flag="--controller", repeat=True
    )
    controller_settings: tuple[str, ...] = controller_settings_field()
    plants: tuple[str, ...] = setting(PLANTS, "plants: analytic, mujoco", flag="--plants")
    seeds: int = setting(3, "disturbance and sensor seeds", flag="--seeds")
    starts: int = setting(2, "starts of the Latin hypercube, within two reference radii", flag="--start-count")
    seed: int = setting(0, "root of the seeds", flag="--seed")
    duration: float = setting(20.0, "simulated time of every run [s]", flag="--duration")
    rates: tuple[float, ...] = setting((1000.0, 200.0, 100.0, 50.0, 20.0), "control rates [Hz]", flag="--rates")
    delays: tuple[float, ...] = setting((0.0, 0.01, 0.02, 0.05), "delays [s]", flag="--delays")
    encoder_ticks: tuple[int, ...] = setting((4096, 1024, 256, 64), "encoder counts per revolution", flag="--encoder-ticks")  # fmt: skip
    gyro_noise_scales: tuple[float, ...] = setting((0.1, 1.0, 10.0), "factors on the gyro's noise", flag="--gyro-noise-scales")  # fmt: skip
    supply_shares: tuple[float, ...] = setting((1.0, 0.75, 0.5), "supply voltages as shares of the profile's", flag="--supply-shares")  # fmt: skip

    def __post_init__(self):
        if self.level not in ("as-built", "lab"):
            raise DdmrError(f"unknown realism {self.level!r}: the study varies the loop about as-built or lab")
        if not self.robots or not self.plants or not self.items:
            raise DdmrError("the study needs at least one robot, one plant and one item")
        for item in self.items:
            if item not in ITEMS:
                raise DdmrError(f"unknown item {item!r}; choose from {', '.join(ITEMS)}")
        for plant in self.plants:
            if plant not in PLANTS:
                raise DdmrError(f"unknown plant {plant!r}; choose from {', '.join(PLANTS)}")
        for spec in self.controllers:
            load_factory(spec)
        settings_by_controller(self.controller_settings, self.controllers)
        if not isinstance(self.seeds, int) or self.seeds < 1 or not isinstance(self.starts, int) or self.starts < 1:
            raise DdmrError(f"seeds and starts must be positive integers, got {self.seeds!r} and {self.starts!r}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise DdmrError(f"duration must be a positive number of seconds, got {self.duration}")
        for name, least in (("rates", 0), ("delays", None), ("encoder_ticks", 0), ("gyro_noise_scales", None), ("supply_shares", 0)):  # fmt: skip
            values = getattr(self, name)
            if not values or len(set(values)) != len(values):
                raise DdmrError(f"--{name.replace('_', '-')} takes at least one value, each once")
            if not all(math.isfinite(v) and (v > least if least is not None else v >= 0) for v in values):
                raise DdmrError(f"--{name.replace('_', '-')} values must be finite and {'positive' if least is not None else '>= 0'}, got {values}")  # fmt: skip


def profile_values(profile) -> dict[str, float]:
    """Each item's value in a robot's as-built profile (:class:`~ddmr_mj.mj.as_built.AsBuilt`): the
    point every item varies about."""
    return {
        "rate": profile.control_rate, "delay": profile.delay, "encoders": float(profile.encoder_ticks), "gyro": 1.0,
        "supply": profile.motor.supply_voltage,
    }  # fmt: skip


def item_values(config: AsBuiltStudyConfig, item: str, profile: dict[str, float]) -> tuple:
    """The values item ``item`` takes, the profile's own among them, from the least degraded to the
    most (the supply's in volts, as shares of the profile's)."""
    if item == "supply":
        given = [round(share * profile["supply"], 6) for share in config.supply_shares]
    else:
        given = list({"rate": config.rates, "delay": config.delays, "encoders": config.encoder_ticks, "gyro": config.gyro_noise_scales}[item])  # fmt: skip
    values = {float(text_of(v)) for v in [*given, profile[item]]}
    return tuple(sorted(values, reverse=ITEMS[item][1]))


def sweeps(config: AsBuiltStudyConfig, profiles: dict[str, dict]) -> list[tuple[str, str, SweepConfig]]:
    """(robot, item, its sweep) for every robot and item; ``profiles``: each robot's :func:`profile_values`."""
    out = []
    for robot in config.robots:
        card = ROBOTS.get(robot, CardRobot())
        for item in config.items:
            field = ITEMS[item][0]
            values = ",".join(text_of(v) for v in item_values(config, item, profiles[robot]))
            out.append((robot, item, _sweep(config, robot, card, f"realism.{field}={values}")))
    return out


def _sweep(config: AsBuiltStudyConfig, robot: str, card: CardRobot, vary: str) -> SweepConfig:
    """The scorecard's sweep of ``robot`` (:func:`~ddmr_mj.studies.scorecard.card_sweep`) on ``config``'s
    plants, seeds and starts, judged by the as-built bar, with the loop of ``config.level`` and one item varied."""
    return card_sweep(
        robot, card, config, tolerance=AS_BUILT_TOLERANCE, seeds=config.seeds, plants=config.plants,
        start_count=config.starts, vary=(vary,), realism=RealismConfig(level=config.level),
    )  # fmt: skip


def text_of(value: float) -> str:
    """A value as its sweep point writes it, and as a row is matched to it (12 digits: never rounded away)."""
    return f"{value:.12g}"


def value_of(row: dict) -> str:
    """The varied item's value of a row, as its sweep point wrote it (``realism.<field>=<value>``)."""
    return row["point"].partition("=")[2]


def _converges(rows: list[dict], seeds: np.ndarray | None = None) -> bool:
    """Whether every run of ``rows`` (only those of ``seeds``, with repeats, where given) converged."""
    if seeds is None:
        return bool(rows) and all(converged(row) for row in rows)
    by_seed = {}
    for row in rows:
        by_seed.setdefault(row["seed_index"], []).append(converged(row))
    return all(all(by_seed.get(int(s), [False])) for s in seeds)


def margin(rows: list[dict], values: tuple, larger_is_better: bool, seeds: np.ndarray | None = None, start=None) -> float:  # fmt: skip
    """The most degraded value of ``values`` that ``rows`` reach converging at every value from ``start``
    (the profile's; default the least degraded) on (NaN: not even at ``start``)."""
    order = sorted(values, reverse=larger_is_better)  # the least degraded first
    found = math.nan
    for value in order[order.index(start) if start is not None else 0 :]:
        if not _converges([row for row in rows if value_of(row) == text_of(value)], seeds):
            break
        found = value
    return found


def margins(rows: list[dict], config: AsBuiltStudyConfig, profiles: dict[str, dict]) -> list[dict]:
    """Per robot, item, plant and controller: the margin, its bootstrap interval, and each value's converged share."""
    found: dict[tuple, list[dict]] = {}
    for row in rows:
        found.setdefault((row["robot"], row["item"], row["plant"], controller_label(row)), []).append(row)
    out = []
    for (robot, item, plant, controller), group in found.items():
        key = zlib.crc32(f"{robot}/{item}/{plant}/{controller}".encode())
        rng = np.random.default_rng([config.seed, key])  # each group's own resamples, whatever else the study holds
        values, start = item_values(config, item, profiles[robot]), profiles[robot][item]
        larger = ITEMS[item][1]
        seeds = np.array(sorted({row["seed_index"] for row in group}))
        resampled = [margin(group, values, larger, rng.choice(seeds, len(seeds)), start) for _ in range(RESAMPLES)]
        finite = np.array([m for m in resampled if math.isfinite(m)])
        low, high = (float(np.percentile(finite, 2.5)), float(np.percentile(finite, 97.5))) if finite.size else (math.nan, math.nan)  # fmt: skip
        shares = {
            text_of(v): float(np.mean([converged(r) for r in group if value_of(r) == text_of(v)] or [math.nan]))
            for v in values
        }
        out.append({
            "robot": robot, "item": item, "plant": plant, "controller": controller,
            "profile": start, "margin": margin(group, values, larger, start=start), "low": low, "high": high,
            "none_share": 1.0 - finite.size / RESAMPLES, "converged_share": shares,
            "failed_runs": sum(row["status"] != "ok" for row in group),
        })  # fmt: skip
    return out
