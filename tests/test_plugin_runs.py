"""A controller and laws of yours through the experiments: circle's CLI test runs the example
plugin (tests/test_circle.py); here references and grid rerun from their config.json, laws of
yours join the paper's in circle and sweep, and the example package is pip-installed as a user
would. (Split from tests/test_plugins.py so that the two halves run on two workers.)"""

import importlib
import json
import sys

import pytest
from test_plugins import EXAMPLE

from ddmr_mj.cli import run_main
from ddmr_mj.core.plugins import installed_controllers, load_factory

# experiment -> its tiny flags, and the report that --config reproduces byte for byte (the circle
# experiment's case: its CLI test, tests/test_circle.py, runs the example plugin too)
PLUGIN_RUNS = {
    "references": (["--experiment.duration", "0.2", "--references", "circle,line", "--experiment.feasible.duration", "0.4",
                    "--controller-set", "ddmr_mj_dfl:make.turn_gain=5"], "references.json"),
    "grid": (["--references", "circle", "--distances", "1", "--bearings", "1", "--heading-errors", "0",
              "--feasible.duration", "0.4", "--converge-by", "0.4"], "grid.json"),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("experiment", list(PLUGIN_RUNS))
def test_a_plugin_runs_through_each_experiment_and_reruns_from_its_config(experiment, plugin_folder, capsys):
    main = importlib.import_module(f"experiments.{experiment}").main
    flags, report = PLUGIN_RUNS[experiment]
    argv = ["--out", str(plugin_folder / "runs"), "--controller", "ddmr_mj_dfl:make", "--no-progress", *flags]
    assert run_main(main, argv) == 0, capsys.readouterr().err
    (first,) = (plugin_folder / "runs").iterdir()
    payload = (first / report).read_text()
    assert "ddmr_mj_dfl:make" in payload and "ddmr_mj_dfl:make" in (first / "config.json").read_text()
    assert ("ddmr_mj_dfl:make.turn_gain=5" in (first / "config.json").read_text()) == ("--controller-set" in flags)
    again = ["--out", str(plugin_folder / "again"), "--config", str(first / "config.json"), "--no-progress"]
    assert run_main(main, again) == 0, capsys.readouterr().err
    (second,) = (plugin_folder / "again").iterdir()
    assert (second / report).read_bytes() == (first / report).read_bytes()


@pytest.mark.slow
def test_a_law_of_yours_joins_a_built_in_one_in_circle_and_sweep(tmp_path, capsys):
    """--outer MODULE:CLASS and --inner MODULE:CLASS (tests/plugin_laws.py, beside this file) run
    in the paper's cascade beside the paper's laws; the paper's numbers stand beside its laws only."""
    from experiments.circle import main as circle
    from experiments.sweep import main as sweep

    argv = ["--out", str(tmp_path / "circle"), "--renderer", "none", "--duration", "0.3", "--feasible", ""]
    argv += ["--outer", "paper,plugin_laws:KanayamaOuter", "--inner", "gftsmc,plugin_laws:ProportionalInner"]
    assert run_main(circle, [*argv, "--no-progress"]) == 0, capsys.readouterr().err
    (run,) = (tmp_path / "circle").iterdir()
    report = (run / "report.md").read_text()
    assert "plugin_laws:ProportionalInner" in report and "| paper | GFTSMC |" in report
    assert "| paper | plugin_laws" not in report  # no paper row for yours
    assert (run / "fig07_tracking_errors_plugin_laws_ProportionalInner.png").is_file()
    outers = {row["outer"] for row in json.loads((run / "report.json").read_text())["runs"]}
    assert outers == {"paper", "plugin_laws:KanayamaOuter"}

    argv = ["--out", str(tmp_path / "sweep"), "--seeds", "1", "--cascades", "paper", "--duration", "0.2"]
    argv += ["--inner", "gftsmc,plugin_laws:ProportionalInner", "--plants", "analytic", "--executor", "serial"]
    assert run_main(sweep, [*argv, "--no-progress"]) == 0, capsys.readouterr().err
    (run,) = (tmp_path / "sweep").iterdir()
    from ddmr_mj.reports.sweep import read_rows

    assert {row["law"] for row in read_rows(run)} == {"gftsmc", "plugin_laws:ProportionalInner"}
    assert "## GFTSMC against plugin_laws:ProportionalInner" not in (run / "sweep.md").read_text()  # default pair


@pytest.mark.parametrize(
    "flag, spec, fragment",
    [
        ("--outer", "plugin_laws:Nowhere", "outer law 'plugin_laws:Nowhere': module 'plugin_laws' has no attribute"),
        ("--inner", "no_such_laws:Inner", "inner law 'no_such_laws:Inner': importing 'no_such_laws' failed"),
        ("--inner", "gftsmc,:Inner", "inner law ':Inner': write MODULE:CLASS"),
    ],
)
def test_a_law_of_yours_that_does_not_load_is_one_error_line(flag, spec, fragment, tmp_path, capsys):
    from experiments.circle import main

    assert run_main(main, ["--out", str(tmp_path / "runs"), "--renderer", "none", flag, spec]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: ") and fragment in line, line
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_the_example_package_pip_installed_names_its_controller(tmp_path, monkeypatch, capsys):
    """``pip install examples/ddmr-mj-dfl`` as a user would (into a folder of its own): its entry
    point makes ``--controller dfl`` work, and --help names it."""
    import subprocess

    from experiments.sweep import main

    site = tmp_path / "site"
    command = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(EXAMPLE.parent)]
    subprocess.run(command, check=True, capture_output=True)
    monkeypatch.syspath_prepend(str(site))
    sys.modules.pop("ddmr_mj_dfl", None)
    importlib.invalidate_caches()
    assert installed_controllers() == {"dfl": "ddmr_mj_dfl:make"}
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "installed: dfl" in capsys.readouterr().out
    # by its name it is the same factory a spec names, which the sweeps above run
    assert load_factory("dfl") is importlib.import_module("ddmr_mj_dfl").make
    assert importlib.import_module("ddmr_mj_dfl").__file__.startswith(str(site))  # the installed copy
