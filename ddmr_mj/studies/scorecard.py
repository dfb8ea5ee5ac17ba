"""The scorecard: one fixed benchmark every controller, built-in or yours, is scored on. Its definition is here.

``scorecard v1``: the three shipped robots x the four shipped references x a design of starts x
disturbance seeds, on both plants, every controller under its robot's motor limit for 20 s:

* the paper's cascade as printed (its outer law with the GFTSMC and with the SMC inner law) on the
  reference as given;
* the feasible cascade with the GFTSMC and with the SMC inner law, and Kanayama + computed torque,
  on the reference slowed to what the robot's limits allow where they do not allow it as given
  (the factor computed, not chosen);
* each controller of yours (``--controller``) on that same reference.

Each robot runs the references at its own scale, with the settings ``docs/robots.md`` gives it
(:data:`ROBOTS`): the paper's robot at the paper's 2 m/s and 2 rad/s; the Pioneer at 0.2 m/s and
1 rad/s; the TurtleBot at 0.1 m/s and 1 rad/s on point-contact tyres, with the disturbance scaled
by its wheel-space inertia (as given, its 0.2 N m std exceeds the TurtleBot's motor limit). The
starts are a Latin hypercube (seeded) over distances up to 2 reference radii r = v/omega from the
reference's start, any bearing and heading errors up to pi, at rest: the full card 8 starts x 4
seeds, ``--quick`` 2 starts x 1 seed. Everything else is the sweep's default (its disturbance,
contact and tolerance settings), so a scorecard row is a sweep row (:mod:`ddmr_mj.studies.sweep`)
with its robot; this module makes one :class:`~ddmr_mj.core.config.SweepConfig` per robot and
scores the rows.

Per controller, robot and reference (over both plants): the share converged (within 1 cm and
0.01 rad to the end of the run), the median and 95th-percentile time to converge, the mean ITAE of
x_e, y_e and theta_e, the peak torque over the motor limit, the time over grip, the peak slip, the
torque's total variation, the largest MuJoCo-vs-analytic path gap of a start and seed, and the
divergences. A card whose settings differ from v1 is scored the same way and says that it is not v1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.config import FeasibleConfig, RobotConfig, SweepConfig
from ddmr_mj.core.disturbance import DisturbanceConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plugins import controller_settings_field, load_factory, settings_by_controller
from ddmr_mj.core.recorded import RECORDED_PACE, is_recorded
from ddmr_mj.core.references import REFERENCES, ReferenceConfig
from ddmr_mj.core.schema import setting
from ddmr_mj.studies.sweep_stats import controller_label, converged

VERSION = "scorecard v1"


@dataclasses.dataclass(frozen=True)
class CardRobot:
    """How the card runs one robot: its wheels, its references' speed [m/s] and turn rate [rad/s],
    its tyres (``None``: the file's) and how the disturbance is sized for it."""

    wheels: tuple[str, str] = RobotConfig.wheels
    speed: float = 2.0
    turn_rate: float = 2.0
    wheel_shape: str | None = None
    disturbance_scaling: str = "none"


ROBOTS = {
    "ddmr": CardRobot(),
    "pioneer3dx": CardRobot(speed=0.2, turn_rate=1.0),
    "turtlebot3_burger": CardRobot(
        ("wheel_right_joint", "wheel_left_joint"), 0.1, 1.0, wheel_shape="sphere", disturbance_scaling="inertia"
    ),
}
DURATION = 20.0  # [s] every run
START_RADII = 2.0  # the starts lie within this many reference radii of the reference's start
FULL = {"start_count": 8, "seeds": 4}
QUICK = {"start_count": 2, "seeds": 1}
BUILT_IN = ("paper-gftsmc", "paper-smc", "feasible-gftsmc", "feasible-smc", "feasible-kanayama")


@dataclasses.dataclass(frozen=True)
class ScorecardConfig:
    """A scorecard run: ``scorecard v1`` as defined in :mod:`ddmr_mj.studies.scorecard`, with your controllers."""

    controllers: tuple[str, ...] = setting(
        (),
        "a controller of yours, MODULE:FACTORY or an installed name (repeat for several)",
        flag="--controller",
        repeat=True,
    )
    quick: bool = setting(False, "the quick card: the paper's two starts x one seed (about 3 minutes)", flag="--quick")
    robots: tuple[str, ...] = setting(tuple(ROBOTS), "robots (v1: the three shipped ones)", flag="--robots")
    references: tuple[str, ...] = setting(
        tuple(REFERENCES), "references (v1: the four shipped ones)", flag="--references"
    )
    paths: tuple[str, ...] = setting(
        (),
        "a recorded path of yours (PATH.csv) beside the card's references, at its recorded pace on every robot "
        "(slowed where the robot's limits ask; repeat for several)",
        flag="--reference",
        repeat=True,
    )
    controller_settings: tuple[str, ...] = controller_settings_field()
    duration: float = setting(DURATION, "simulated time of every run [s] (v1: 20)", flag="--duration")
    seed: int = setting(0, "root of the disturbance seeds (v1: 0)", flag="--seed")

    def __post_init__(self):
        for spec in self.controllers:
            load_factory(spec)
        if len(set(self.controllers)) != len(self.controllers):
            raise DdmrError("--controller: each controller once")
        settings_by_controller(self.controller_settings, self.controllers)
        if not self.robots or not self.references:
            raise DdmrError("a scorecard needs at least one robot and one reference")
        for name in self.references:
            REFERENCES.check(name)
        for name in self.paths:
            if not is_recorded(name):
                raise DdmrError(
                    f"--reference {name!r}: a path of yours is a CSV file (PATH.csv); the shipped ones: --references"
                )
            REFERENCES.check(name)
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise DdmrError(f"duration must be a positive number of seconds, got {self.duration!r}")

    @property
    def is_v1(self) -> bool:
        """Whether this card is ``scorecard v1`` (full or quick) and its numbers comparable with another's."""
        return (self.robots, self.references, self.duration, self.seed) == (
            tuple(ROBOTS),
            tuple(REFERENCES),
            DURATION,
            0,
        )

    @property
    def title(self) -> str:
        kind = "quick" if self.quick else "full"
        yours = f" with {len(self.paths)} path{'s' if len(self.paths) > 1 else ''} of yours" if self.paths else ""
        return f"{VERSION} ({kind}){yours}" if self.is_v1 else f"a custom card ({kind} design; not {VERSION}){yours}"


def sweeps(config: ScorecardConfig) -> list[SweepConfig]:
    """The sweeps the card runs, in its order: per robot, one over the shipped references at the
    robot's scale and, with paths of yours, one over them at their recorded pace (a robot not in
    :data:`ROBOTS`: the paper's robot's settings)."""
    cards = []
    for robot in config.robots:
        card = ROBOTS.get(robot, CardRobot())
        cards.append(
            _sweep(config, robot, card, config.references, ReferenceConfig(speed=card.speed, turn_rate=card.turn_rate))
        )
        if config.paths:
            pace = ReferenceConfig(name=config.paths[0], speed=RECORDED_PACE, turn_rate=card.turn_rate)
            cards.append(_sweep(config, robot, card, config.paths, pace))
    return cards


def _sweep(config: ScorecardConfig, robot: str, card: CardRobot, references, reference: ReferenceConfig) -> SweepConfig:
    design = QUICK if config.quick else FULL
    return card_sweep(
        robot, card, config, reference=reference, references=references, seeds=design["seeds"],
        start_count=design["start_count"], paths=True,
    )  # fmt: skip


def card_sweep(robot: str, card: CardRobot, config, *, tolerance: dict | None = None, **fields) -> SweepConfig:
    """The sweep a card runs of ``robot`` as ``card`` says (its wheels, tyres, references' scale and
    disturbance): every controller under the motor limit, from a Latin hypercube of starts within
    :data:`START_RADII` reference radii, for ``config.duration``, with ``config``'s seed and
    controllers of yours; ``tolerance``: the feasible cascades' (default the sweep's); ``fields``:
    the sweep's other fields (seeds, start count, ...). The scorecard's and the as-built study's."""
    feasible = FeasibleConfig(
        laws=("gftsmc",), controllers=config.controllers, controller_settings=config.controller_settings,
        duration=config.duration, **(tolerance or {}),
    )  # fmt: skip
    fields.setdefault("reference", ReferenceConfig(speed=card.speed, turn_rate=card.turn_rate))
    return SweepConfig(
        robot=RobotConfig(model=robot, wheels=card.wheels, wheel_shape=card.wheel_shape),
        seed=config.seed,
        cascades=("paper", "feasible"),
        paper_torque="motor",
        inner_laws=("gftsmc", "smc", "kanayama"),
        starts="lhs",
        max_position_error=START_RADII * card.speed / card.turn_rate,
        duration=config.duration,
        disturbance=DisturbanceConfig(scaling=card.disturbance_scaling),
        feasible=feasible,
        **fields,
    )


def controllers(config: ScorecardConfig) -> tuple[str, ...]:
    """Every controller of the card, the built-in ones first."""
    return BUILT_IN + config.controllers


SCORE_COLUMNS = {  # name -> (heading, whether lower is better)
    "converged": ("converged", False),
    "median_converged_at": ("median time to converge [s]", True),
    "p95_converged_at": ("95th pct time to converge [s]", True),
    "ITAE_x": ("ITAE x_e [m s^2]", True),
    "ITAE_y": ("ITAE y_e [m s^2]", True),
    "ITAE_theta": ("ITAE θ_e [rad s^2]", True),
    "peak_torque_over_limit": ("peak torque / motor limit", True),
    "time_over_grip": ("time over grip [s]", True),
    "peak_slip": ("peak slip [m/s]", True),
    "torque_variation": ("torque variation [N m]", True),
    "path_gap": ("MuJoCo–analytic path gap [m]", True),
    "failed": ("diverged or failed", True),
}


def score(rows: list[dict], gaps: dict[str, float], motor_limits: dict[str, float]) -> list[dict]:
    """One entry per controller, robot and reference (over both plants and every start and seed).

    Args:
        rows: the card's sweep rows, each with its ``robot``.
        gaps: the largest |MuJoCo - analytic| position over a run [m], by the analytic run's id.
        motor_limits: each robot's motor limit [N m].
    """
    cells: dict[tuple[str, str, str], list[dict]] = {}
    for row in rows:
        cells.setdefault((controller_label(row), row["robot"], row["reference"]), []).append(row)
    out = []
    for (controller, robot, reference), members in sorted(cells.items()):
        ok = [row for row in members if row["status"] == "ok"]
        times = [row["converged_at"] for row in members if converged(row)]
        gap = [gaps[row["run_id"]] for row in members if row["run_id"] in gaps]
        entry = {"controller": controller, "robot": robot, "reference": reference, "runs": len(members)}
        entry.update(
            converged=sum(converged(row) for row in members) / len(members),
            median_converged_at=float(np.median(times)) if times else math.inf,
            p95_converged_at=float(np.percentile(times, 95)) if times else math.inf,
            peak_torque_over_limit=_peak(ok, "peak_torque") / motor_limits[robot],
            path_gap=max(gap) if gap else math.nan,
            failed=len(members) - len(ok),
        )
        for name in ("ITAE_x", "ITAE_y", "ITAE_theta", "time_over_grip", "torque_variation"):
            entry[name] = _mean(ok, name)
        entry["peak_slip"] = _peak(ok, "peak_slip")
        out.append(entry)
    return out


def _mean(rows: list[dict], name: str) -> float:
    values = [row[name] for row in rows if math.isfinite(row[name])]
    return float(np.mean(values)) if values else math.nan


def _peak(rows: list[dict], name: str) -> float:
    values = [row[name] for row in rows if math.isfinite(row[name])]
    return float(max(values)) if values else math.nan


def path_gaps(rows: list[dict], paths: dict[str, np.ndarray]) -> dict[str, float]:
    """The largest |MuJoCo - analytic| position [m] of each pair of runs that differ only in their
    plant (same robot, controller, reference, start and seed), by the analytic run's id; a pair
    with a failed run has none. ``paths``: each run's (K, 2) x, y every 0.1 s."""
    match = ("robot", "reference", "cascade", "law", "start_index", "seed_index")
    mujoco = {tuple(row[k] for k in match): row for row in rows if row["plant"] == "mujoco" and row["status"] == "ok"}
    gaps = {}
    for row in rows:
        twin = (
            mujoco.get(tuple(row[k] for k in match)) if row["plant"] == "analytic" and row["status"] == "ok" else None
        )
        if twin is not None and row["run_id"] in paths and twin["run_id"] in paths:
            gap = np.hypot(*(paths[row["run_id"]] - paths[twin["run_id"]]).T)
            gaps[row["run_id"]] = float(np.max(gap))
            gaps[twin["run_id"]] = gaps[row["run_id"]]
    return gaps


def best_of_columns(entries: list[dict]) -> dict[tuple[str, str, str], str]:
    """{(robot, reference, column): the controller best in that column} among the entries of each
    robot and reference (highest converged share, lowest otherwise; ties: none marked)."""
    best = {}
    for robot, reference in sorted({(e["robot"], e["reference"]) for e in entries}):
        cell = [e for e in entries if (e["robot"], e["reference"]) == (robot, reference)]
        for column, (_, lower) in SCORE_COLUMNS.items():
            values = [(e[column], e["controller"]) for e in cell if math.isfinite(e[column])]
            if not values:
                continue
            target = min(v for v, _ in values) if lower else max(v for v, _ in values)
            winners = [name for v, name in values if v == target]
            if len(winners) == 1:
                best[robot, reference, column] = winners[0]
    return best
