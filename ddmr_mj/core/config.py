"""The configuration of every experiment, nested like the thing it configures. Pure Python.

Defaults live here and in the section classes beside the code they configure
(:class:`~ddmr_mj.core.references.ReferenceConfig`,
:class:`~ddmr_mj.core.controllers.OuterLawConfig`, :class:`~ddmr_mj.core.controllers.InnerLawConfig`,
:class:`~ddmr_mj.core.disturbance.DisturbanceConfig`), and nowhere else: the command lines are
built from these fields (:mod:`ddmr_mj.cli`), and every run folder saves the configuration it ran
as ``config.json``, which ``--config`` reads back. The paper's Section 4 values are the defaults;
each value the paper does not give is marked *ours* and explained in ``docs/paper-notes.md``.
"""

from __future__ import annotations

import dataclasses
import math

from ddmr_mj.core.analytic import CORIOLIS_MODELS
from ddmr_mj.core.contact_config import ContactConfig
from ddmr_mj.core.controllers import INNER_LAWS, OUTER_LAWS, InnerLawConfig, OuterLawConfig
from ddmr_mj.core.disturbance import DisturbanceConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import FEASIBLE_LAWS, BoundedLawSettings, GovernorSettings
from ddmr_mj.core.plant import MAX_VALUE
from ddmr_mj.core.plugins import controller_settings_field, load_factory, settings_by_controller
from ddmr_mj.core.realism import REALISMS, RealismConfig, check_tyre_contact
from ddmr_mj.core.references import REFERENCES, ReferenceConfig
from ddmr_mj.core.schema import setting

# The paper's two starts (Figs. 10 and 14), robot at rest: with the reference start of
# ReferenceConfig they give the stated initial errors (1, 2, pi/6) and (2, 1, pi/6) (paper-notes 23).
PAPER_STARTS = ((1.0, -1.0, 0.0), (0.0, 0.0, 0.0))
PLANTS = ("analytic", "mujoco")
MIN_TIMESTEP = 1e-6  # [s] the finest MuJoCo step accepted: 1 s of simulation is then a million steps
TORQUE_SETTINGS = ("unlimited", "motor")


@dataclasses.dataclass(frozen=True)
class RobotConfig:
    """Which MJCF robot, its wheels, and the physics and control step."""

    model: str = setting("ddmr", "MJCF scene or robot file, or a shipped robot's folder name", flag="--model")
    wheels: tuple[str, str] = setting(
        ("right_wheel", "left_wheel"), "RIGHT_JOINT,LEFT_JOINT hinge names", flag="--wheels"
    )
    timestep: float | None = setting(None, "physics and control step [s]; none keeps the MJCF's", flag="--timestep")
    wheel_shape: str | None = setting(
        None, "tyre collision: sphere (point contact) or cylinder; none keeps the MJCF's", flag="--wheel-shape"
    )

    def __post_init__(self):
        if not self.model:
            raise DdmrError("robot model must name an MJCF file or a shipped robot")
        if not all(self.wheels):
            raise DdmrError(f"robot wheels take two joint names RIGHT,LEFT, got {','.join(self.wheels)!r}")
        if self.timestep is not None and not self.timestep > 0:
            raise DdmrError(f"timestep must be a positive number of seconds, got {self.timestep}")
        if self.timestep is not None and self.timestep < MIN_TIMESTEP:
            raise DdmrError(f"timestep must be at least {MIN_TIMESTEP:g} s, got {self.timestep:g}")
        if self.wheel_shape is not None and self.wheel_shape not in ("sphere", "cylinder"):
            raise DdmrError(f"wheel shape must be sphere or cylinder, got {self.wheel_shape!r}")


@dataclasses.dataclass(frozen=True)
class TorqueLimitConfig:
    """The wheel-torque limit of the ``motor`` setting (ours: the paper's torques are unlimited)."""

    motor: float | None = setting(
        None, "motor limit [N m]; none takes grip_fraction of the tyres' grip mu N R at rest", flag="--torque-limit"
    )
    grip_fraction: float = setting(
        0.75, "share of the grip at rest the default motor limit takes, with margin for load transfer"
    )

    def __post_init__(self):
        if self.motor is not None and not self.motor > 0:
            raise DdmrError(f"motor torque limit must be positive, got {self.motor}")
        if not 0 < self.grip_fraction <= 1:
            raise DdmrError(f"grip fraction must be in (0, 1], got {self.grip_fraction}")


def _check_names(kind: str, names: tuple[str, ...], registry, *, allow_none: bool = False) -> None:
    if not names and not allow_none:
        raise DdmrError(f"give at least one {kind}")
    for name in names:
        registry.check(name)


@dataclasses.dataclass(frozen=True)
class FeasibleConfig:
    """The traction-feasible cascades (ours: docs/feasible-cascade.md), run under the motor limit.

    Their gains and limits are derived from the robot (motor limit, grip, friction, inertias), not
    set here; a reference the limits cannot follow at full speed runs slowed by the factor they allow.
    """

    laws: tuple[str, ...] = setting(
        ("gftsmc", "smc", "kanayama"),
        "feasible cascades to run: gftsmc, smc (bounded inner laws), kanayama (the baseline); empty for none",
        flag="--feasible",
    )
    controllers: tuple[str, ...] = setting(
        (),
        "a controller of yours, MODULE:FACTORY or an installed name: run beside the feasible cascades, under the "
        "motor limit on their reference (repeat for several)",
        flag="--controller",
        repeat=True,
    )
    controller_settings: tuple[str, ...] = controller_settings_field()
    duration: float = setting(20.0, "simulated time of the feasible runs [s] (they converge within it)")
    governor: GovernorSettings = GovernorSettings()
    bounded: BoundedLawSettings = BoundedLawSettings()
    position_tolerance: float = setting(0.01, "converged: position error below this [m] ...")
    heading_tolerance: float = setting(0.01, "... and heading error below this [rad], to the end of the run")

    def __post_init__(self):
        _check_names("feasible cascade", self.laws, FEASIBLE_LAWS, allow_none=True)
        for spec in self.controllers:
            load_factory(spec)  # a spec that does not import is refused here, in one line
        if len(set(self.controllers)) != len(self.controllers) or set(self.controllers) & set(self.laws):
            raise DdmrError("--controller: each controller once, and none named as a feasible cascade")
        settings_by_controller(self.controller_settings, self.controllers)
        for name in ("duration", "position_tolerance", "heading_tolerance"):
            if not getattr(self, name) > 0:
                raise DdmrError(f"feasible {name.replace('_', ' ')} must be positive, got {getattr(self, name)}")

    def settings_of(self, spec: str) -> dict[str, str]:
        """{field: value text} of the settings given to controller ``spec`` (none: its factory's defaults)."""
        return settings_by_controller(self.controller_settings, self.controllers).get(spec, {})

    @property
    def names(self) -> tuple[str, ...]:
        """Every controller these runs hold: the feasible cascades, then yours."""
        return self.laws + self.controllers


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """The paper's Section 4 experiment, run on both plants with and without a motor torque limit."""

    robot: RobotConfig = RobotConfig()
    reference: ReferenceConfig = ReferenceConfig()
    starts: tuple[tuple[float, ...], ...] = setting(
        PAPER_STARTS,
        "robot start X,Y,THETA (at rest) or X,Y,THETA,V,OMEGA; repeat the flag for several",
        flag="--start",
        repeat=True,
    )
    start_on_reference: bool = setting(
        True, "add a start on the reference, moving with it (ours: only the disturbances act)"
    )
    duration: float = setting(10.0, "simulated time [s] (ours: the paper's figures show 10 s)", flag="--duration")
    seed: int = setting(0, "seed of the Gaussian disturbance", flag="--seed")
    outer_laws: tuple[str, ...] = setting(
        ("paper",), f"outer laws to run: {', '.join(OUTER_LAWS)}, or MODULE:CLASS of yours", flag="--outer"
    )
    inner_laws: tuple[str, ...] = setting(
        ("gftsmc", "smc"), f"inner laws to run: {', '.join(INNER_LAWS)}, or MODULE:CLASS of yours", flag="--inner"
    )
    outer: OuterLawConfig = OuterLawConfig()
    inner: InnerLawConfig = InnerLawConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    torque_limit: TorqueLimitConfig = TorqueLimitConfig()
    feasible: FeasibleConfig = FeasibleConfig()
    analytic_coriolis: str = setting("derived", "Coriolis term of the analytic plant: derived, eq10, eq33")
    realism: RealismConfig = RealismConfig()

    def __post_init__(self):
        if not self.duration > 0 or not math.isfinite(self.duration):
            raise DdmrError(f"duration must be a positive number of seconds, got {self.duration}")
        if not self.starts and not self.start_on_reference:
            raise DdmrError("give at least one start pose")
        for start in self.starts:
            if len(start) not in (3, 5):
                raise DdmrError(f"a start is x,y,theta or x,y,theta,v,omega, got {start}")
            if not all(abs(v) <= MAX_VALUE for v in start):
                raise DdmrError(f"a start's numbers must be within +-1e10 (MuJoCo's bound), got {start}")
        _check_names("outer law", self.outer_laws, OUTER_LAWS)
        _check_names("inner law", self.inner_laws, INNER_LAWS)
        CORIOLIS_MODELS.check(self.analytic_coriolis)


@dataclasses.dataclass(frozen=True)
class ReferencesConfig:
    """The outer laws on several references: the experiment's settings, one reference at a time."""

    experiment: ExperimentConfig = ExperimentConfig(
        outer_laws=("paper", "corrected"),
        inner_laws=("gftsmc",),
        start_on_reference=False,
        feasible=FeasibleConfig(laws=()),
    )
    references: tuple[str, ...] = setting(tuple(REFERENCES), "references to run", flag="--references")

    def __post_init__(self):
        _check_names("reference", self.references, REFERENCES)


@dataclasses.dataclass(frozen=True)
class ValidationConfig:
    """Open-loop torque profiles on both plants, the structural check and the settings study."""

    robot: RobotConfig = RobotConfig()
    duration: float = setting(5.0, "length of each torque profile [s]", flag="--duration")
    torque_scale: float | None = setting(
        None, "profile torque scale [N m]; none takes a third of the friction and tipping limits", flag="--torque-scale"
    )
    study: bool = setting(True, "run the study of contact and solver settings")
    budget: bool = setting(True, "the gap budget: each cause of the gap switched off on its own (3 more MuJoCo runs)")
    realism: str = setting(
        "ideal",
        "ideal, or as-built and lab: the DC motor of the robot's as_built.json on both plants"
        " (and its tyres' contact, where it gives one)",
    )
    tyre_contact: str | None = setting(
        None, "as built, the floor contact of tyres and castor: file (the robot file's) or profile (the"
        " as_built.json's tyres, where it gives them); none: file (this is the motor model's check; the planar"
        " analytic plant has no contact compliance)",
        flag="--tyre-contact",
    )  # fmt: skip

    def __post_init__(self):
        if not self.duration > 0:
            raise DdmrError(f"duration must be a positive number of seconds, got {self.duration}")
        if self.torque_scale is not None and not self.torque_scale > 0:
            raise DdmrError(f"torque scale must be positive, got {self.torque_scale}")
        if self.realism not in REALISMS:
            raise DdmrError(f"unknown realism {self.realism!r}; choose one of {', '.join(REALISMS)}")
        check_tyre_contact(self.tyre_contact, self.realism)


@dataclasses.dataclass(frozen=True)
class SmcStepConfig:
    """The SMC's chattering against the control step, on the analytic plant (the paper gives no step)."""

    robot: RobotConfig = RobotConfig()
    reference: ReferenceConfig = ReferenceConfig()
    outer: OuterLawConfig = OuterLawConfig()
    inner: InnerLawConfig = InnerLawConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    timesteps: tuple[float, ...] = setting((1e-3, 1e-4, 1e-5), "control and integration steps [s]", flag="--timesteps")
    duration: float = setting(0.5, "simulated time per step [s]", flag="--duration")

    def __post_init__(self):
        if not self.timesteps or not all(step > 0 for step in self.timesteps):
            raise DdmrError(f"timesteps must be positive numbers of seconds, got {self.timesteps}")
        if not self.duration > 0:
            raise DdmrError(f"duration must be a positive number of seconds, got {self.duration}")


@dataclasses.dataclass(frozen=True)
class GridConfig:
    """A grid of starts around the reference's start, every reference, one feasible cascade, both plants."""

    robot: RobotConfig = RobotConfig()
    reference: ReferenceConfig = ReferenceConfig()
    references: tuple[str, ...] = setting(tuple(REFERENCES), "references to run", flag="--references")
    distances: tuple[float, ...] = setting(
        (0.75, 1.5, 2.25, 3.0),
        "start distances from the reference's start, in units of its radius v/omega",
        flag="--distances",
    )
    bearings: int = setting(5, "directions of the start from the reference's start, evenly spread")
    heading_errors: tuple[float, ...] = setting(
        (0.0, 1.5707963267948966, -1.5707963267948966, 2.356194490192345, -2.356194490192345, 3.131592653589793),
        "heading errors theta_e of the starts [rad] (pi - 0.01 for the nearly reversed one)",
        flag="--heading-errors",
    )
    seed: int = setting(0, "seed of the Gaussian disturbance", flag="--seed")
    disturbance: DisturbanceConfig = DisturbanceConfig()
    torque_limit: TorqueLimitConfig = TorqueLimitConfig()
    feasible: FeasibleConfig = FeasibleConfig(laws=("gftsmc",), duration=25.0)
    converge_by: float = setting(
        20.0, "a start counts as converged if it is within tolerance by this time and stays to the end [s]"
    )
    analytic_coriolis: str = setting("derived", "Coriolis term of the analytic plant: derived, eq10, eq33")

    def __post_init__(self):
        _check_names("reference", self.references, REFERENCES)
        if not 0 < self.converge_by <= self.feasible.duration:
            raise DdmrError(f"converge_by must be in (0, feasible duration], got {self.converge_by}")
        if len(self.feasible.laws) != 1:
            raise DdmrError(f"the grid runs one feasible cascade, got {', '.join(self.feasible.laws) or 'none'}")
        if not self.distances or not all(d > 0 for d in self.distances):
            raise DdmrError(f"grid distances must be positive, got {self.distances}")
        if self.bearings < 1 or not self.heading_errors:
            raise DdmrError("the grid needs at least one bearing and one heading error")
        CORIOLIS_MODELS.check(self.analytic_coriolis)


SWEEP_CASCADES = ("paper", "feasible")
CONTROLLER = "controller"  # the cascade column of a run of a --controller of yours
START_DESIGNS = ("paper", "grid", "lhs")


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A Monte Carlo study: the laws against each other over disturbance seeds, starts and model errors.

    Every combination of ``vary`` point, model error, reference, cascade, inner law and plant is
    run from every start under every disturbance seed. The ``paper`` cascade is the paper's outer
    law with the inner law, unlimited torque (or the motor limit), for ``duration``; the ``feasible`` one is the
    traction-feasible cascade with that inner law under the motor limit, for ``feasible.duration``.
    Runs with the same seed see the same disturbance, so the laws are compared in pairs.
    """

    robot: RobotConfig = RobotConfig()
    contact: ContactConfig = ContactConfig()
    reference: ReferenceConfig = ReferenceConfig()
    references: tuple[str, ...] = setting(("circle",), "references to run", flag="--references")
    seeds: int = setting(20, "number of disturbance seeds (spawned from --seed)", flag="--seeds")
    seed: int = setting(0, "root of the numpy SeedSequence every run's seeds are spawned from", flag="--seed")
    cascades: tuple[str, ...] = setting(SWEEP_CASCADES, "cascades: paper (as printed), feasible", flag="--cascades")
    outer_law: str = setting("paper", f"outer law of the paper cascade: {', '.join(OUTER_LAWS)}")
    paper_torque: str = setting(
        "unlimited", "torque of the paper cascade: unlimited (as the paper ran it) or motor (the motor limit)"
    )
    inner_laws: tuple[str, ...] = setting(
        ("gftsmc", "smc"),
        f"inner laws to compare: {', '.join(INNER_LAWS)} (kanayama: the feasible cascade's baseline)",
        flag="--inner",
    )
    compare: tuple[str, str] = setting(
        ("gftsmc", "smc"),
        "A,B: the two controllers compared pair by pair: inner laws (within each cascade) or controllers "
        "(paper-gftsmc, feasible-smc, feasible-kanayama, MODULE:FACTORY: across cascades)",
        flag="--compare",
    )
    plants: tuple[str, ...] = setting(PLANTS, "plants: analytic, mujoco", flag="--plants")
    starts: str = setting("paper", "start design: paper (its two starts), grid, lhs (Latin hypercube)", flag="--starts")
    start_count: int = setting(
        16, "starts of the Latin hypercube, or of the grid (rounded to a cube: side^2 positions x side headings)"
    )
    max_position_error: float = setting(2.0, "grid/lhs: largest distance from the reference's start [m]")
    max_heading_error: float = setting(3.131592653589793, "grid/lhs: largest |heading error| [rad]")
    duration: float = setting(10.0, "simulated time of the paper cascade's runs [s]", flag="--duration")
    vary: tuple[str, ...] = setting(
        (), "FIELD=V1,V2,...: a dotted config field and its values (repeat: every combination)", flag="--vary", repeat=True
    )  # fmt: skip
    model_errors: tuple[str, ...] = setting(
        (),
        "NAME=FRACTION: the controller's model off from the plant's, one point each beside the nominal: "
        "m, I, a, R, Iw (chassis mass, yaw inertia, COM offset, wheel radius, wheel inertia), or coriolis=eq10|eq33",
        flag="--model-error",
        repeat=True,
    )
    outer: OuterLawConfig = OuterLawConfig()
    inner: InnerLawConfig = InnerLawConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    torque_limit: TorqueLimitConfig = TorqueLimitConfig()
    feasible: FeasibleConfig = FeasibleConfig(laws=("gftsmc",))
    analytic_coriolis: str = setting("derived", "Coriolis term of the analytic plant: derived, eq10, eq33")
    traces: bool = setting(False, "also keep every signal of every run (traces/part-*.npz; large)", flag="--traces")
    paths: bool = setting(False, "also keep every run's x, y every 0.1 s (traces/part-*.npz: path, path_time)")
    realism: RealismConfig = RealismConfig()

    def __post_init__(self):
        _check_names("reference", self.references, REFERENCES)
        for law in self.inner_laws:
            if law != "kanayama":  # the feasible cascade's baseline; every other an inner law (or MODULE:CLASS)
                INNER_LAWS.check(law)
        OUTER_LAWS.check(self.outer_law)
        if len(self.compare) != 2 or self.compare[0] == self.compare[1]:
            raise DdmrError(f"--compare takes two different controllers A,B, got {','.join(self.compare)!r}")
        for kind, names, known in (("cascade", self.cascades, SWEEP_CASCADES), ("plant", self.plants, PLANTS)):
            if not names and not (kind == "cascade" and self.feasible.controllers):
                raise DdmrError(f"give at least one {kind}")
            for name in names:
                if name not in known:
                    raise DdmrError(f"unknown {kind} {name!r}; choose from {', '.join(known)}")
        if self.paper_torque not in TORQUE_SETTINGS:
            raise DdmrError(f"unknown paper torque {self.paper_torque!r}; choose from {', '.join(TORQUE_SETTINGS)}")
        if self.starts not in START_DESIGNS:
            raise DdmrError(f"unknown start design {self.starts!r}; choose from {', '.join(START_DESIGNS)}")
        if not isinstance(self.seeds, int) or self.seeds < 1:
            raise DdmrError(f"seeds must be a positive integer, got {self.seeds!r}")
        if self.start_count < 1:
            raise DdmrError(f"start count must be positive, got {self.start_count}")
        for name in ("duration", "max_position_error", "max_heading_error"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise DdmrError(f"{name.replace('_', ' ')} must be a positive number, got {value}")
        CORIOLIS_MODELS.check(self.analytic_coriolis)
