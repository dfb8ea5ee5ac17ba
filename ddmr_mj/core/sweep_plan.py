"""What a sweep runs: every run named, seeded and grouped into batches before anything runs. Pure NumPy.

A run is one start under one disturbance seed at one point of the sweep (``vary`` values, model
error, reference, cascade, inner law, plant). Its id is a hash of everything that determines its
numbers (the configuration less the seed count, the point, the start and the seed), so a resumed
sweep recognises the runs it has, and the same run has the same id in a sweep with more seeds. Seeds come from
``numpy.random.SeedSequence(config.seed)``: its first child spawns one sequence per disturbance
seed, its second the Latin hypercube of starts. Which batch, worker or executor runs a run does
not change its numbers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math

import numpy as np

from ddmr_mj.core.config import CONTROLLER, SweepConfig
from ddmr_mj.core.controllers import INNER_LAWS
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import FEASIBLE_LAWS
from ddmr_mj.core.params import RobotParams
from ddmr_mj.core.plugins import controller_settings
from ddmr_mj.core.schema import leaves, to_dict, with_overrides

# Model errors: the controller's parameter that is off, by its short name.
MODEL_ERROR_FIELDS = {
    "m": "chassis_mass",
    "I": "chassis_yaw_inertia",
    "a": "com_offset",
    "R": "wheel_radius",
    "Iw": "wheel_axle_inertia",
}
NOMINAL = "nominal"


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of a sweep."""

    run_id: str
    point: tuple[tuple[str, str], ...]  # the ``vary`` values of this run: (dotted field, value text)
    model_error: str  # "nominal", "m=+0.1", "coriolis=eq33", ...
    reference: str
    cascade: str  # "paper", "feasible" or "controller" (one of yours)
    law: str  # inner law, or the spec of a controller of yours
    plant: str
    start_index: int
    start: tuple[float, float, float, float, float]  # x [m], y [m], theta [rad], v [m/s], omega [rad/s]
    seed_index: int

    @property
    def batch_key(self) -> tuple:
        """Runs that can share one plant and one cascade: all but the start and the seed alike."""
        return (self.point, self.model_error, self.reference, self.cascade, self.law, self.plant)


@dataclasses.dataclass(frozen=True)
class BatchTask:
    """The unit a worker runs: runs of one batch key, with the configuration to rebuild everything from."""

    config: dict  # to_dict(SweepConfig)
    runs: tuple[RunSpec, ...]
    nthread: int = 1  # threads of the worker's MuJoCo rollout pool


# Fields that define the plan itself (which runs exist), not a run: each has its own flag.
PLAN_FIELDS = (
    "seeds", "seed", "vary", "model_errors", "references", "cascades", "inner_laws", "feasible.controllers", "plants", "starts",
    "start_count", "max_position_error", "max_heading_error", "traces", "paths", "compare", "reference.name",
    "reference.start",
)  # fmt: skip
# Fields that no run's numbers depend on (the plan, what is kept, the report): left out of the run ids.
NOT_IN_A_RUN = (
    "seeds", "vary", "model_errors", "references", "cascades", "inner_laws", "plants", "traces", "paths", "compare",
)  # fmt: skip


# --vary feasible.controller_settings.SPEC.FIELD=V1,V2: one setting of a controller of yours, the others
# as --controller-set gives them.
SETTING_PREFIX = "feasible.controller_settings."


def parse_vary(config: SweepConfig) -> list[tuple[str, list[str]]]:
    """(dotted field, values) of each ``--vary``, checked against the configuration's fields.

    Values are separated by commas, or by semicolons for a field that holds several numbers
    (``contact.solref=0.02,1;0.004,1``). A setting of a controller of yours is reached by its
    dotted path, :data:`SETTING_PREFIX` + ``SPEC.FIELD`` (see :func:`point_overrides`).
    """
    import typing

    kinds = {leaf.path: leaf.type for leaf in leaves(SweepConfig)}
    parsed, seen = [], set()
    for text in config.vary:
        field, sep, values = text.partition("=")
        field = field.strip()
        setting = field.startswith(SETTING_PREFIX)
        field = field if setting else field.replace("-", "_")
        if not sep or not values.strip():
            raise DdmrError(f"--vary {text!r}: write FIELD=V1,V2,...")
        if field not in kinds and not setting:
            raise DdmrError(f"--vary {text!r}: no config field {field!r}")
        if field in PLAN_FIELDS:
            raise DdmrError(f"--vary {text!r}: {field} defines which runs the sweep has; give it as its own flag")
        if field in seen:
            raise DdmrError(f"--vary {text!r}: {field} is varied twice")
        whole = SETTING_PREFIX.rstrip(".")
        if (setting and whole in seen) or (field == whole and any(f.startswith(SETTING_PREFIX) for f in seen)):
            raise DdmrError(f"--vary {text!r}: vary {whole} as a whole or its settings one by one, not both")
        seen.add(field)
        kind = kinds.get(field, str)
        several = "tuple" in str(kind) or any(typing.get_origin(a) is tuple for a in typing.get_args(kind))
        values = [v.strip() for v in values.split(";" if several and not setting else ",")]
        if len(set(values)) != len(values):
            raise DdmrError(f"--vary {text!r}: a value is given twice")
        for value in values:
            try:  # a bad value fails here, before any run
                at_point = with_overrides(config, point_overrides(config, ((field, value),)))
                if setting:
                    spec = field[len(SETTING_PREFIX) :].rpartition(".")[0]
                    controller_settings(spec, at_point.feasible.settings_of(spec))
            except DdmrError as error:
                raise DdmrError(f"--vary {text!r}: {error}") from None
        parsed.append((field, values))
    return parsed


def point_overrides(config: SweepConfig, point) -> dict[str, object]:
    """The overrides (:func:`~ddmr_mj.core.schema.with_overrides`) of a sweep point ((field, value
    text), ...): a varied setting of a controller of yours (:data:`SETTING_PREFIX` +
    ``SPEC.FIELD``) joins the settings ``--controller-set`` gives, in place of that setting's value
    there."""
    overrides, entries = {}, None
    for field, value in point:
        if not field.startswith(SETTING_PREFIX):
            overrides[field] = value
            continue
        entry = field[len(SETTING_PREFIX) :]
        entries = list(config.feasible.controller_settings if entries is None else entries)
        entries = [given for given in entries if given.partition("=")[0].strip() != entry] + [f"{entry}={value}"]
    if entries is not None:
        overrides[SETTING_PREFIX.rstrip(".")] = tuple(entries)
    return overrides


def sweep_points(config: SweepConfig) -> list[tuple[tuple[str, str], ...]]:
    """Every combination of the ``--vary`` values, as ((field, value text), ...)."""
    vary = parse_vary(config)
    return [tuple(zip([f for f, _ in vary], values)) for values in itertools.product(*[v for _, v in vary])]


def parse_model_error(text: str) -> tuple[str, float | str]:
    """("m", 0.1) from "m=0.1", ("coriolis", "eq33") from "coriolis=eq33"; one-line errors otherwise."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if name == "coriolis":
        from ddmr_mj.core.analytic import CORIOLIS_MODELS

        CORIOLIS_MODELS.check(value)
        return name, value
    if not sep or name not in MODEL_ERROR_FIELDS:
        raise DdmrError(
            f"--model-error {text!r}: write NAME=FRACTION with NAME one of {', '.join(MODEL_ERROR_FIELDS)}, or coriolis=eq10|eq33"
        )
    try:
        fraction = float(value)
    except ValueError:
        raise DdmrError(f"--model-error {text!r}: {value!r} is not a number") from None
    if not math.isfinite(fraction) or fraction <= -1:
        raise DdmrError(f"--model-error {text!r}: the fraction must be finite and above -1")
    return name, fraction


def model_error_label(text: str) -> str:
    name, value = parse_model_error(text)
    return f"{name}={value}" if isinstance(value, str) else f"{name}={value:+}"  # every digit: the label is re-parsed


def controller_params(params: RobotParams, model_error: str) -> RobotParams:
    """The controller's model: the plant's parameters with ``model_error`` applied (``nominal``: as they are)."""
    if model_error == NOMINAL:
        return params
    name, value = parse_model_error(model_error)
    if name == "coriolis":
        return params
    field = MODEL_ERROR_FIELDS[name]
    return dataclasses.replace(params, **{field: getattr(params, field) * (1.0 + value)})


def seed_sequences(config: SweepConfig) -> tuple[list[np.random.SeedSequence], np.random.SeedSequence]:
    """(one SeedSequence per disturbance seed, the one of the start design)."""
    disturbance_root, start_root = np.random.SeedSequence(config.seed).spawn(2)
    return disturbance_root.spawn(config.seeds), start_root


def sweep_starts(config: SweepConfig, reference_start) -> np.ndarray:
    """(n, 5) starts of the design around the reference's start.

    ``paper``: the paper's two starts, at rest. ``grid``: a square grid over position offsets of
    up to ``max_position_error`` in x and y, times headings evenly spread over
    +-``max_heading_error``. ``lhs``: a Latin hypercube (scipy.stats.qmc) over distance in
    [0, max_position_error], bearing and heading error in [-max, max].
    """
    from ddmr_mj.core.config import PAPER_STARTS

    x0, y0, theta0 = reference_start
    if config.starts == "paper":
        return np.array([tuple(s) + (0.0, 0.0) for s in PAPER_STARTS])
    if config.starts == "grid":
        side = max(1, round(config.start_count ** (1 / 3)))
        offsets = np.linspace(-config.max_position_error, config.max_position_error, side) if side > 1 else [0.0]
        headings = np.linspace(-config.max_heading_error, config.max_heading_error, side) if side > 1 else [0.0]
        rows = [(x0 + dx, y0 + dy, theta0 - h, 0.0, 0.0) for dx in offsets for dy in offsets for h in headings]
        return np.array(rows)
    from scipy.stats import qmc

    _, start_root = seed_sequences(config)
    sample = qmc.LatinHypercube(d=3, rng=np.random.default_rng(start_root)).random(config.start_count)
    distance = sample[:, 0] * config.max_position_error
    bearing = 2 * np.pi * sample[:, 1]
    heading_error = (2 * sample[:, 2] - 1) * config.max_heading_error
    return np.stack(
        [
            x0 + distance * np.cos(bearing),
            y0 + distance * np.sin(bearing),
            theta0 - heading_error,
            0 * distance,
            0 * distance,
        ],
        axis=1,
    )


def run_identity(config: SweepConfig) -> dict:
    """The part of the configuration that determines a run's numbers (all but the seed count and the plan fields)."""
    table = to_dict(config)
    for name in NOT_IN_A_RUN:
        table.pop(name)
    table["feasible"].pop("controllers")  # a run of one is keyed by its spec (its law) ...
    table["feasible"].pop("controller_settings")  # ... and its settings (plan_runs), not the others' runs
    if config.realism == type(config.realism)():  # an ideal run keeps the id it had before --realism
        table.pop("realism")
    else:
        if not config.realism.predict:  # ... a run as built the id it had before --predict ...
            table["realism"].pop("predict")
        # ... but not before --back-emf: the default became the compensation at the reference, and
        # the numbers with it; the default and "reference" are one run
        table["realism"]["back_emf"] = config.realism.back_emf or "reference"
        # ... nor before --tyre-contact and the envelope's margin: the TurtleBot's numbers changed
        # with its tyres as built, a DC motor's wherever its wheels near no-load with the margin, so
        # every run as built has a new id (on a robot without tyres, profile and file are one run
        # under two ids; like the motor's, the profile's numbers themselves are not in the id)
        table["realism"]["tyre_contact"] = config.realism.tyre_contact or "profile"
    return table


def _run_id(identity: dict, run: dict) -> str:
    text = json.dumps({"config": identity, "run": run}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_runs(config: SweepConfig) -> list[RunSpec]:
    """Every run of the sweep, in a fixed order."""
    errors = [NOMINAL] + [model_error_label(text) for text in config.model_errors]
    if len(set(errors)) != len(errors):
        raise DdmrError("--model-error: each model error once")
    starts = sweep_starts(config, config.reference.start)
    seeds, _ = seed_sequences(config)
    runs = []
    for point in sweep_points(config):
        at_point = with_overrides(config, point_overrides(config, point))
        identity = run_identity(at_point)
        own_settings = {
            spec: _settings_key(spec, at_point.feasible.settings_of(spec)) for spec in at_point.feasible.controllers
        }
        for error, reference, (cascade, law), plant in itertools.product(
            errors, config.references, _cascade_laws(config), config.plants
        ):
            if cascade != "paper" and error.startswith("coriolis="):
                continue  # only the paper's cascade has a Coriolis term to choose
            for start_index, start in enumerate(starts):
                for seed_index, seed in enumerate(seeds):
                    key = dict(point=point, model_error=error, reference=reference, cascade=cascade, law=law)
                    if cascade == CONTROLLER and own_settings[law]:
                        key["settings"] = own_settings[law]
                    key.update(plant=plant, start=[float(v) for v in start], seed=[seed.entropy, list(seed.spawn_key)])
                    runs.append(
                        RunSpec(
                            _run_id(identity, key),
                            point,
                            error,
                            reference,
                            cascade,
                            law,
                            plant,
                            start_index,
                            tuple(float(v) for v in start),
                            seed_index,
                        )
                    )
    return runs


def _settings_key(spec: str, texts: dict[str, str]) -> dict:
    """The settings given to controller ``spec`` as the values they are read as (``gain=1`` and
    ``gain=1.0`` are the same run), for its run ids."""
    if not texts:
        return {}
    values = to_dict(controller_settings(spec, texts))
    return {name: values[name] for name in sorted(texts)}


def _cascade_laws(config: SweepConfig) -> list[tuple[str, str]]:
    """(cascade, law) of every controller the sweep runs: the built-in cascades with each inner law
    they have (the paper's has no kanayama), then each controller of yours (law: its spec)."""

    def has(cascade: str, law: str) -> bool:  # the paper's has no kanayama, the feasible one no law of yours
        return law in (FEASIBLE_LAWS if cascade == "feasible" else INNER_LAWS) and not (
            cascade == "paper" and law == "kanayama"
        )

    pairs = [(c, law) for c in config.cascades for law in config.inner_laws if has(c, law)]
    return pairs + [(CONTROLLER, spec) for spec in config.feasible.controllers]


def batch_tasks(config: SweepConfig, runs: list[RunSpec], batch_size: int, nthread: int = 1) -> list[BatchTask]:
    """``runs`` grouped by batch key into tasks of at most ``batch_size`` runs, in plan order."""
    if not isinstance(batch_size, int) or batch_size < 1:
        raise DdmrError(f"batch size must be a positive integer, got {batch_size!r}")
    groups: dict[tuple, list[RunSpec]] = {}
    for run in runs:
        groups.setdefault(run.batch_key, []).append(run)
    table = to_dict(config)
    return [
        BatchTask(table, tuple(group[i : i + batch_size]), nthread)
        for group in groups.values()
        for i in range(0, len(group), batch_size)
    ]
