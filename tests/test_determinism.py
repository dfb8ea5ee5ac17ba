"""The same command and seed give the same results files, byte for byte; wall times live in timings.json.

Each experiment runs in this process and is run again from its own folder's ``config.json``
(``--config``, the rerun a reader of the results makes; the circle experiment's is its CLI test's,
tests/test_circle.py), and every file of the two run folders but ``timings.json`` is compared byte
for byte: the JSON reports, the Markdown,
the figures (PNG), the traces (``.npz``), the video (``.mp4``) and the sweep's Parquet. The
benchmark is left out: its results are timings. A ``--config`` rerun of an older version's
folder is read back where it fits, refused with the version named where it does not.
"""

import importlib
import json
import pathlib

import pytest
from browser import assert_report_opens  # test support beside this file (tests/ on sys.path)

from ddmr_mj.cli import run_main

HTML_REPORTS = (
    "validate",
    "references",
    "grid",
    "sweep",
    "scorecard",
    "as_built",
)  # and the circle: tests/test_circle.py

# The circle experiment's case is tests/test_circle.py::test_circle_cli_writes_video_and_reruns_from_its_config:
# its --config rerun writes every file byte for byte again, its video included.
RUNS = {
    "validate": ["--duration", "0.3", "--study", "false"],
    "references": ["--experiment.duration", "0.2", "--references", "circle,line", "--no-progress"],
    "smc_step": ["--timesteps", "1e-3,5e-4", "--duration", "0.2"],
    "grid": ["--references", "circle", "--distances", "1", "--bearings", "1", "--heading-errors", "0",
             "--feasible.duration", "0.5", "--converge-by", "0.5", "--no-progress"],
    "sweep": ["--seeds", "2", "--cascades", "paper", "--duration", "0.3", "--executor", "serial", "--no-progress"],
    "claims": ["--duration", "0.1"],
    "scorecard": ["--quick", "--robots", "ddmr", "--references", "circle", "--duration", "0.3", "--executor", "serial",
                  "--no-progress"],
    "as_built": ["--robots", "ddmr", "--items", "rate,supply", "--seeds", "1", "--start-count", "1", "--duration", "0.2",
                 "--plants", "analytic", "--rates", "100", "--supply-shares", "1", "--executor", "serial", "--no-progress"],
}  # fmt: skip


def _files(folder: pathlib.Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and path.name != "timings.json"
    }


@pytest.mark.slow
@pytest.mark.parametrize("experiment", list(RUNS))
def test_the_same_command_writes_the_same_bytes(experiment, tmp_path, capsys):
    main = importlib.import_module(f"experiments.{experiment}").main
    assert run_main(main, ["--out", str(tmp_path / "runs"), *RUNS[experiment]]) == 0, capsys.readouterr().err
    (first,) = (tmp_path / "runs").iterdir()
    again = ["--out", str(tmp_path / "again"), "--config", str(first / "config.json")]
    assert run_main(main, again) == 0, capsys.readouterr().err
    (second,) = (tmp_path / "again").iterdir()
    a, b = _files(first), _files(second)
    assert a.keys() == b.keys() and "config.json" in a
    assert [name for name in a if a[name] != b[name]] == []
    if experiment in ("validate", "sweep", "scorecard"):  # the wall times were measured, and kept apart
        assert (first / "timings.json").is_file()
    if experiment in HTML_REPORTS:  # the page to open: in a browser, every figure resolves
        assert_report_opens(first)


def test_an_older_folder_is_read_back_or_refused_naming_its_version(tmp_path, capsys):
    from experiments.smc_step import main

    argv = ["--out", str(tmp_path / "runs"), "--timesteps", "1e-3", "--duration", "0.1"]
    assert run_main(main, argv) == 0
    (run,) = (tmp_path / "runs").iterdir()
    saved = json.loads((run / "config.json").read_text())

    older = dict(saved, config={k: v for k, v in saved["config"].items() if k != "disturbance"})
    (tmp_path / "older.json").write_text(json.dumps(older))  # a version before the field: its default
    assert run_main(main, ["--out", str(tmp_path / "again"), "--config", str(tmp_path / "older.json")]) == 0

    other = dict(saved, config={**saved["config"], "gone": 1})
    other["provenance"] = {**saved["provenance"], "ddmr_mj": "0.0.1", "git_commit": "0123456789abcdef"}
    (tmp_path / "other.json").write_text(json.dumps(other))  # a field this version no longer has
    capsys.readouterr()
    assert run_main(main, ["--out", str(tmp_path / "never"), "--config", str(tmp_path / "other.json")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "(written by ddmr-mj 0.0.1, commit 0123456789, not this version): unknown config field 'gone'" in line
    assert not (tmp_path / "never").exists()

    bad = dict(saved, config={**saved["config"], "duration": -1})  # this version's own file, a bad value
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert run_main(main, ["--out", str(tmp_path / "never"), "--config", str(tmp_path / "bad.json")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "bad.json: duration must be a positive number of seconds, got -1.0" in line and "version" not in line
