"""One place per experiment: the registry (:mod:`ddmr_mj.app.registry`) and everything that lists
the experiments name the same ones: the ``experiments/`` command lines, the README's table, the
catalogue of bad inputs, and the interruption and determinism tables."""

import importlib
import pathlib
import re

import pytest

from ddmr_mj.app.registry import EXPERIMENTS
from ddmr_mj.core.errors import DdmrError

ROOT = pathlib.Path(__file__).resolve().parents[1]
NAMES = set(EXPERIMENTS)


def test_every_command_line_is_registered_and_every_entry_has_one():
    modules = {path.stem for path in (ROOT / "experiments").glob("*.py") if path.stem != "__init__"}
    assert modules == NAMES
    for name, experiment in EXPERIMENTS.items():
        cli = importlib.import_module(f"experiments.{name}")
        assert cli.EXPERIMENT is experiment and callable(cli.main), name


def test_each_entry_names_a_configuration_with_defaults():
    for experiment in EXPERIMENTS.values():
        experiment.config_class()  # every field has its default


def test_the_readmes_table_lists_exactly_the_registered_experiments():
    """A README row of an experiment that does not exist, or a registered one without a row, fails here."""
    text = (ROOT / "README.md").read_text()
    table = text.split("## Experiments", 1)[1].split("\n\n", 2)[1]
    rows = re.findall(r"^\| `python -m experiments\.(\w+)[ `]", table, re.M)
    assert len(rows) == len(set(rows)) and set(rows) == NAMES


def test_the_catalogue_and_the_interruption_and_determinism_tables_cover_every_experiment():
    from test_catalogue import CATALOGUE  # the test modules, as pytest imports them (tests/ on sys.path)
    from test_determinism import RUNS
    from test_interruptions import EXPERIMENTS as INTERRUPTED

    assert {name for name, _, _ in CATALOGUE} == NAMES
    assert set(INTERRUPTED) == NAMES
    # the circle experiment's byte-for-byte rerun is its CLI test's (tests/test_circle.py); the
    # bench's results are timings
    deterministic = {name for name, experiment in EXPERIMENTS.items() if experiment.deterministic}
    assert set(RUNS) | {"circle"} == deterministic and "circle" not in RUNS


def test_an_unknown_experiment_is_refused_naming_the_known_ones():
    with pytest.raises(DdmrError, match="unknown experiment 'spiral'; choose one of circle, grid"):
        EXPERIMENTS["spiral"]


def test_the_installed_command_runs_every_registered_experiment(tmp_path, capsys):
    """``ddmr-mj EXPERIMENT [flags]`` (pyproject's [project.scripts]) dispatches to the same main."""
    import tomllib

    from ddmr_mj.app.command import main

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"] == {"ddmr-mj": "ddmr_mj.app.command:main"}
    assert "experiments" in tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert main(["--help"]) == 0
    listed = capsys.readouterr().out
    assert all(f"  {name} " in listed for name in NAMES)
    assert main(["smc_step", "--timesteps", "1e-3", "--duration", "0.05", "--out", str(tmp_path)]) == 0
    assert [p.name.split("-")[0] for p in tmp_path.iterdir()] == ["smc_step"]
    assert main(["spiral"]) == 2
    assert capsys.readouterr().err.strip().startswith("error: unknown experiment 'spiral'; choose one of circle")
