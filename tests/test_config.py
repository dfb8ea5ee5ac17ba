"""The configuration: one source of defaults, strict reading, dotted overrides, and a CLI built from it."""

import dataclasses
import json

import numpy as np
import pytest

from ddmr_mj.cli import config_from_args, config_parser
from ddmr_mj.core.config import ExperimentConfig, ReferencesConfig, SmcStepConfig, ValidationConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.schema import from_dict, leaves, to_dict, with_overrides

CLASSES = (ExperimentConfig, ReferencesConfig, SmcStepConfig, ValidationConfig)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_json_round_trip_is_exact(cls):
    config = cls()
    assert from_dict(cls, json.loads(json.dumps(to_dict(config)))) == config


def test_dotted_overrides_reach_nested_fields_and_parse_text():
    config = with_overrides(
        ExperimentConfig(),
        {
            "outer.alpha": "5",
            "reference.name": "line",
            "starts": "1,2,0;0,0,0.5,1,0",
            "torque_limit.motor": "none",
            "seed": 4,
        },
    )
    assert config.outer.alpha == 5.0 and config.reference.name == "line" and config.seed == 4
    assert config.starts == ((1.0, 2.0, 0.0), (0.0, 0.0, 0.5, 1.0, 0.0)) and config.torque_limit.motor is None
    assert ExperimentConfig().outer.alpha == 10.0  # the defaults are untouched


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"outer.alpah": "5"}, "unknown config field 'outer.alpah'; outer has alpha, beta, p, q, corrected"),
        ({"outer": "5"}, "config field 'outer' is a section; name one of its fields"),
        ({"seed.x": "5"}, "config field 'seed' has no field 'x'"),
        ({"seed": "1.5"}, "seed must be a whole number, got '1.5'"),
        ({"outer.p": 5.0}, "outer.p must be a whole number, got 5.0"),
        ({"duration": "inf"}, "duration must be a finite number"),
        ({"start_on_reference": "maybe"}, "start_on_reference must be true or false"),
        ({"robot.wheels": "a,b,c"}, "robot.wheels takes 2 values, got 3"),
    ],
)
def test_bad_overrides_name_the_field(overrides, message):
    with pytest.raises(DdmrError, match=message.replace("(", r"\(").replace(")", r"\)")):
        with_overrides(ExperimentConfig(), overrides)


def test_unknown_fields_in_a_file_are_refused():
    data = to_dict(ExperimentConfig())
    data["disturbance"]["sdt"] = 0.1
    with pytest.raises(DdmrError, match="unknown config field 'disturbance.sdt'; disturbance has std, start"):
        from_dict(ExperimentConfig, data)


def test_every_field_is_a_flag_with_its_default_in_the_help():
    parser = config_parser("prog", "test", ExperimentConfig)
    text = parser.format_help()
    for leaf in leaves(ExperimentConfig):
        assert "--" + leaf.path.replace("_", "-") in text, leaf.path
    assert "--outer.alpha" in text and "(default: 10)" in text and "--speed" in text


def test_flags_override_a_saved_config(tmp_path):
    saved = dataclasses.replace(ExperimentConfig(), seed=9, duration=3.0)
    (tmp_path / "config.json").write_text(json.dumps({"experiment": "circle", "config": to_dict(saved)}))
    parser = config_parser("prog", "test", ExperimentConfig)
    args = parser.parse_args(["--config", str(tmp_path), "--duration", "2", "--start", "1,1,0", "--start", "0,0,0"])
    config = config_from_args(args, ExperimentConfig, "circle")
    assert (config.seed, config.duration, config.starts) == (9, 2.0, ((1.0, 1.0, 0.0), (0.0, 0.0, 0.0)))


def test_overrides_of_related_fields_are_checked_together():
    from ddmr_mj.core.config import GridConfig

    config = with_overrides(GridConfig(), {"feasible.duration": "5", "converge_by": "4"})
    assert (config.feasible.duration, config.converge_by) == (5.0, 4.0)
    with pytest.raises(DdmrError, match="converge_by must be in"):
        with_overrides(GridConfig(), {"feasible.duration": "5"})


def test_the_governors_and_the_bounded_laws_settings_are_settings_and_reach_their_cascade(robot):
    """--feasible.governor.share and --feasible.bounded.inner-beta (every GovernorSettings and
    BoundedLawSettings field) by dotted path, checked, and handed to the feasible cascades'
    governor, outer law and inner laws."""
    from ddmr_mj.core.config import ExperimentConfig
    from ddmr_mj.core.feasible import ReferenceFunction, TractionLimits, stacked_feasible
    from ddmr_mj.core.references import REFERENCES, sample_reference
    from ddmr_mj.core.schema import with_overrides

    config = with_overrides(
        ExperimentConfig(),
        {
            "feasible.governor.share": "0.5",
            "feasible.governor.plan_window": "-1,3",
            "feasible.bounded.inner_beta": "4",
            "feasible.bounded.outer_alpha": "2",
            "feasible.bounded.filter_time": "0.05",
        },
    )
    assert config.feasible.governor.share == 0.5 and config.feasible.governor.plan_window == (-1.0, 3.0)
    with pytest.raises(DdmrError, match="governor share must be in"):
        with_overrides(ExperimentConfig(), {"feasible.governor.share": "1.5"})
    limits = TractionLimits.from_robot(robot.params, 1.0, np.array([1.3, 1.3]), 1.0, 9.81)
    function = ReferenceFunction(sample_reference, "circle", speed=1.0, turn_rate=1.0, start=(0.0, 0.0, 0.0),
                                 period=REFERENCES["circle"].period, row=REFERENCES["circle"].row)  # fmt: skip
    feasible = config.feasible
    stacked, _ = stacked_feasible(
        ("gftsmc", "smc", "kanayama"), robot.params, limits, function, 1e-3, 2, feasible.governor, feasible.bounded
    )
    cascade = stacked.cascades[0]
    assert cascade.governor.settings.share == 0.5
    assert [law.beta for law in cascade.inner_laws] == [4.0, 4.0] and cascade.outer.alpha == 2.0
    assert cascade.filter_time == 0.05


def test_a_field_an_older_version_kept_elsewhere_is_read_where_it_is_now(tmp_path):
    """k_y was among the outer laws' shared gains (outer.lateral_gain); an older config.json keeps
    its value, now under outer.corrected, for the circle and the references (nested) alike."""
    from ddmr_mj.reports.rundir import read_config

    old = {"outer": {"alpha": 8.0, "lateral_gain": 3.5}}
    (tmp_path / "circle.json").write_text(json.dumps({"experiment": "circle", "config": old}))
    (tmp_path / "references.json").write_text(json.dumps({"experiment": "references", "config": {"experiment": old}}))
    circle = read_config(tmp_path / "circle.json", ExperimentConfig, "circle", flag="--config")
    assert (circle.outer.alpha, circle.outer.corrected.lateral_gain) == (8.0, 3.5)
    references = read_config(tmp_path / "references.json", ReferencesConfig, "references", flag="--config")
    assert references.experiment.outer.corrected.lateral_gain == 3.5
    from ddmr_mj.core.config import SweepConfig

    (tmp_path / "sweep.json").write_text(
        json.dumps({"experiment": "sweep", "config": {"vary": ["outer.lateral_gain=2,4"]}})
    )
    sweep = read_config(tmp_path / "sweep.json", SweepConfig, "sweep", flag="--resume")
    assert sweep.vary == ("outer.corrected.lateral_gain=2,4",)
