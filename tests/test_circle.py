"""The circle experiment: the study and its report directly, one end-to-end run per CLI, bad input."""

import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest
from browser import assert_report_opens, screenshot  # test support (tests/ on sys.path)

import ddmr_mj as dd
from ddmr_mj.cli import run_main
from ddmr_mj.core.config import ExperimentConfig, FeasibleConfig, ReferencesConfig, SmcStepConfig
from ddmr_mj.core.disturbance import DisturbanceConfig
from ddmr_mj.core.schema import to_dict, with_overrides
from ddmr_mj.reports.circle import report_payload, write_report
from ddmr_mj.reports.format import json_ready
from ddmr_mj.studies.circle import run_circle
from experiments.circle import main

ARTIFACTS = pathlib.Path(__file__).resolve().parents[1] / "test-artifacts"  # kept after the run (not in git)

# the seed acts from t = 0
SHORT = ExperimentConfig(
    duration=0.4, disturbance=DisturbanceConfig(start=0.0), feasible=FeasibleConfig(laws=("gftsmc",), duration=0.4)
)


def _run(tmp_path, *flags):
    main(["--out", str(tmp_path), "--no-progress", *flags])
    (run,) = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    return run


@pytest.fixture(scope="module")
def short_result():
    return run_circle(SHORT)


def test_paper_setup_converges_on_the_analytic_plant():
    params = dd.paper_table1()
    plant = dd.AnalyticPlant(params, timestep=1e-3, batch_size=2)
    reference = dd.sample_reference("circle", duration=10.0, timestep=plant.timestep)
    gaussian, rho = dd.disturbance_samples(DisturbanceConfig(), reference.time, np.random.default_rng(0))
    cascade = dd.Cascade.from_names(params, outer="paper", inner="gftsmc", period=plant.timestep)
    traces = dd.simulate(plant, cascade, reference, [[1, -1, 0], [0, 0, 0]], gaussian + rho)
    np.testing.assert_allclose(traces.error[0], [[1, 2, np.pi / 6], [2, 1, np.pi / 6]], atol=1e-12)  # the paper's
    assert np.abs(traces.error[-2000:]).max() < 1e-3  # last 2 s, under disturbance


def test_every_combination_is_run_from_every_start(short_result):
    runs = {(r.plant, r.torque_setting, r.outer, r.inner) for r in short_result.runs}
    assert runs == {
        (p, s, "paper", i) for p in ("analytic", "mujoco") for s in ("unlimited", "motor") for i in ("gftsmc", "smc")
    }
    # the paper's two starts at rest, then one on the reference moving with it (its own velocity)
    np.testing.assert_allclose(short_result.starts[:2], [[1, -1, 0, 0, 0], [0, 0, 0, 0, 0]])
    np.testing.assert_allclose(short_result.starts[2], [2, 1, np.pi / 6, 2, 2])
    motor = short_result.run(plant="mujoco", torque_setting="motor", outer="paper", inner="gftsmc")
    assert np.nanmax(np.abs(motor.traces.torque)) <= short_result.torque_limits["motor"] + 1e-12


def test_on_reference_start_moves_with_the_chosen_reference():
    config = with_overrides(SHORT, {"reference.speed": "0.2", "reference.turn_rate": "1", "inner_laws": "gftsmc"})
    reference = dd.sample_reference(config.reference, duration=config.duration, timestep=1e-3)
    from ddmr_mj.studies.circle import experiment_starts

    np.testing.assert_allclose(experiment_starts(config, reference)[-1, 3:], [0.2, 1.0])


@pytest.mark.slow
def test_same_seed_same_report(short_result):
    again = json.dumps(json_ready(report_payload(run_circle(SHORT))))
    assert json.dumps(json_ready(report_payload(short_result))) == again
    other = run_circle(dataclasses.replace(SHORT, seed=1, inner_laws=("gftsmc",)))
    first = short_result.run(plant="analytic", torque_setting="unlimited", outer="paper", inner="gftsmc")
    second = other.run(plant="analytic", torque_setting="unlimited", outer="paper", inner="gftsmc")
    assert not np.array_equal(first.traces.pose, second.traces.pose)


@pytest.mark.slow
def test_report_writes_tables_figures_and_json(short_result, tmp_path):
    payload = write_report(tmp_path, short_result, video=None, command="python -m experiments.circle")
    names = {p.name for p in tmp_path.iterdir()}
    assert {
        "report.md",
        "report.json",
        "traces.npz",
        "fig04_disturbance.png",
        "fig10_xy_start_0.png",
        "fig14_xy_start_1.png",
    } <= names
    row = payload["runs"][0]
    assert set(row["indices"]) == {"theta", "x", "y", "right", "left"} and set(row["indices"]["theta"]) == {
        "ITSE",
        "IAE",
        "ITAE",
    }
    assert json.loads((tmp_path / "report.json").read_text())["config"]["duration"] == SHORT.duration
    # an ideal run's report.json is as before --realism: no realism section, no as-built one
    assert "realism" not in payload["config"] and "as_built" not in payload and "realism" in to_dict(SHORT)
    assert "loop_gains" not in payload["feasible"]  # nor the gains a loop as built makes for itself
    assert "no_load_wheel_speed" not in payload["feasible"]["limits"]  # nor a motor's no-load speed
    text = (tmp_path / "report.md").read_text()
    for expected in (
        "Table 2",
        "Table 3",
        "| paper | GFTSMC | 0.000686 |",
        "| paper | SMC | 4.081 |",
        "| ours, analytic | GFTSMC |",
        "Eq. (35)",
    ):
        assert expected in text, expected
    assert "from t = 0 s" in text  # the disturbance is described from the configuration
    assert "at full speed it needs" in text  # what the reference needs, against the budgets


@pytest.mark.slow
def test_circle_cli_writes_video_and_reruns_from_its_config(tmp_path, monkeypatch):
    """With a controller of yours beside the feasible cascades (the example plugin: its own tile in
    the video, its rows in the report), rerun from its config.json byte for byte."""
    import imageio_ffmpeg

    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).resolve().parents[1] / "examples" / "ddmr-mj-dfl" / "src"))
    video = ["--renderer", "egl", "--width", "320", "--height", "240"]
    run = _run(
        tmp_path / "a",
        "--duration",
        "0.5",
        "--feasible.duration",
        "1.0",
        "--feasible",
        "gftsmc",
        "--controller",
        "ddmr_mj_dfl:make",
        "--seed",
        "3",
        *video,
    )
    assert {"circle.mp4", "config.json", "report.md", "report.json", "traces.npz"} <= {p.name for p in run.iterdir()}
    reader = imageio_ffmpeg.read_frames(str(run / "circle.mp4"))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3).astype(int) for f in reader]
    assert meta["fps"] >= 25 and len(frames) >= 25
    assert np.abs(frames[-1] - frames[0]).mean() > 1.0  # the robots moved
    # report.html: in a browser every figure resolves and the video plays; its screenshot is kept
    assert_report_opens(run, videos=1)
    screenshot(run, ARTIFACTS / "circle-report.png")
    saved = json.loads((run / "config.json").read_text())
    assert saved["experiment"] == "circle" and saved["config"]["seed"] == 3 and saved["provenance"]["mujoco"]
    assert saved["config"]["feasible"]["controllers"] == ["ddmr_mj_dfl:make"]
    assert "ddmr_mj_dfl:make" in (run / "report.md").read_text()
    # Rerun from its config: every file the same bytes (the video, figures, traces and JSON; the
    # Markdown but for the command it quotes). This is also the circle case of test_determinism.py.
    again = _run(tmp_path / "b", "--config", str(run), *video)
    first, second = _files(run), _files(again)
    assert first.keys() == second.keys()
    quoting = ("config.json", "report.md", "report.html")  # the files that quote the command line
    assert [name for name in first if name not in quoting and first[name] != second[name]] == []
    assert _without_command(first["report.md"]) == _without_command(second["report.md"])
    assert _without_command(first["report.html"]) == _without_command(second["report.html"])
    assert b"Reproduce with `python -m experiments.circle --out" in first["report.md"]


def _files(folder):
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.is_file()}


def _without_command(text: bytes) -> list[bytes]:
    """Its lines but the one quoting the command line (report.md's, or report.html's paragraph)."""
    quoted = (b"Reproduce with `python -m experiments.circle", b"<p>Reproduce with <code>python -m experiments.circle")
    return [line for line in text.splitlines() if not line.startswith(quoted)]


def test_runs_never_overwrite_and_a_failed_run_leaves_nothing(tmp_path):
    from ddmr_mj.reports.rundir import new_run_dir

    for text in ("first", "second"):
        with new_run_dir(tmp_path, "circle") as run:
            (run.work / "report.md").write_text(text)
    with pytest.raises(RuntimeError), new_run_dir(tmp_path, "circle") as run:
        (run.work / "report.md").write_text("half")
        raise RuntimeError("the run failed")
    assert sorted((p / "report.md").read_text() for p in tmp_path.iterdir()) == ["first", "second"]


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--outer.p", "3", "--outer.q", "5"], "outer p must exceed outer q"),
        (["--inner.p", "4"], "inner p must be a positive odd integer, got 4"),
        (["--inner.q", "2"], "inner q must be a positive odd integer, got 2"),
        (["--outer.alpha", "0"], "outer alpha must be a positive number, got 0.0"),
        (["--inner.beta", "-1"], "inner beta must be a positive number, got -1.0"),
        (["--inner.eta", "0"], "smc eta must be a positive number, got 0.0"),
        (["--outer.alpha", "fast"], "outer.alpha must be a number, got 'fast'"),
        (["--outer.alpha", "nan"], "outer.alpha must be a finite number"),
        (["--reference", "spiral"], "unknown reference 'spiral'; choose one of circle, circle-cw, line, figure8"),
        (["--outer", "paper,pid"], "unknown outer law 'pid'; choose one of paper, corrected"),
        (["--renderer", "vulkan"], "unknown renderer 'vulkan'; choose one of egl, osmesa, none"),
        (["--duration", "0"], "duration must be a positive number of seconds, got 0.0"),
        (["--duration", "-1"], "duration must be a positive number of seconds, got -1.0"),
        (["--timestep", "0"], "timestep must be a positive number of seconds, got 0.0"),
        (["--start", "1,2"], "a start is x,y,theta or x,y,theta,v,omega"),
        (
            ["--model", "nowhere.xml"],
            "MJCF file not found: nowhere.xml (shipped robots: ddmr, pioneer3dx, turtlebot3_burger)",
        ),
        (["--config", "missing.json"], "--config missing.json: no such file"),
        (["--out", "/proc/x", "--renderer", "none"], "--out /proc/x cannot be written"),
    ],
)
def test_bad_input_is_one_line_and_leaves_no_run_folder(tmp_path, capsys, flags, message):
    code = run_main(
        main, ["--out", str(tmp_path / "runs"), "--no-progress", "--duration", "0.2", "--feasible", "", *flags]
    )
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: ") and message in line
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


def test_config_of_another_experiment_is_refused(tmp_path, capsys):
    (tmp_path / "config.json").write_text(json.dumps({"experiment": "validate", "config": {}}))
    assert run_main(main, ["--out", str(tmp_path / "runs"), "--config", str(tmp_path)]) == 2
    assert "is the configuration of 'validate', not of 'circle'" in capsys.readouterr().err


@pytest.mark.slow
def test_unavailable_renderer_names_the_alternatives(tmp_path):
    """In a fresh process, since the GL backend is bound when mujoco is first imported."""
    import subprocess
    import sys

    script = "import os; os.environ.pop('MUJOCO_GL', None); import sys; from ddmr_mj.cli import run_main; from experiments.circle import main; sys.exit(run_main(main, sys.argv[1:]))"
    result = subprocess.run(
        [sys.executable, "-c", script, "--renderer", "osmesa", "--out", str(tmp_path / "runs"), "--duration", "0.2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if result.returncode == 0:
        pytest.skip("OSMesa is installed here, so it is not unavailable")
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert "renderer 'osmesa' is not available here" in line and "--renderer egl" in line and "--renderer none" in line
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_references_experiment_writes_its_report(tmp_path):
    from experiments.references import main as references

    references(["--out", str(tmp_path), "--no-progress", "--experiment.duration", "0.3"])
    (run,) = tmp_path.iterdir()
    assert {p.name for p in run.iterdir()} == {
        "config.json",
        "references.md",
        "report.html",
        "references.json",
        "references.png",
    }
    rows = json.loads((run / "references.json").read_text())["rows"]
    assert (
        {r["reference"] for r in rows}
        == set(ReferencesConfig().references)
        == {"circle", "circle-cw", "line", "figure8"}
    )
    assert {r["outer"] for r in rows} == {"paper", "corrected"}


def test_smc_chattering_scales_with_the_step(tmp_path):
    from experiments.smc_step import main as smc_step

    smc_step(["--out", str(tmp_path), "--timesteps", "1e-3,2e-4", "--duration", "0.2"])
    (run,) = tmp_path.iterdir()
    assert json.loads((run / "config.json").read_text())["config"]["timesteps"] == [1e-3, 2e-4]
    coarse, fine = json.loads((run / "smc_step.json").read_text())["rows"]
    # the limit cycle of e' = -eta sign(e) in discrete time has amplitude eta*dt
    assert coarse["eta_dt_rad_s"] == pytest.approx(SmcStepConfig().inner.eta * 1e-3)
    assert coarse["smc_max_wheel_error_rad_s"] == pytest.approx(coarse["eta_dt_rad_s"], rel=0.1)
    assert fine["smc_max_wheel_error_rad_s"] == pytest.approx(fine["eta_dt_rad_s"], rel=0.1)
    assert coarse["gftsmc_rms_wheel_error_rad_s"] < 0.01 * coarse["smc_rms_wheel_error_rad_s"]


def test_an_as_built_run_takes_each_rows_drift_apart():
    """--realism as-built: each feasible row has its estimate's drift, the sensors' part and the
    slip's; the analytic plant's slip part is its integration's error only, and each MuJoCo row says
    what of the plants' difference the slip leaves unexplained; the report's "As built" section shows
    them. With exact sensors the sensors' parts vanish, and what is left unexplained of MuJoCo's is
    the analytic plant's own integration error."""
    from ddmr_mj.reports.as_built import as_built_lines

    config = with_overrides(SHORT, {"realism.level": "as-built", "inner_laws": "gftsmc", "feasible.duration": "1"})
    payload = report_payload(run_circle(config))
    rows = payload["feasible"]["rows"]
    assert {row["plant"] for row in rows} == {"analytic", "mujoco"}
    for row in rows:
        drift, sensors, slip = (row[f"{name}_drift_per_metre"] for name in ("position", "sensor", "slip"))
        assert 0 < drift and 0 < sensors and 0 <= slip, row
        assert ("drift_beyond_slip_per_metre" in row) == (row["plant"] == "mujoco")
        if row["plant"] == "analytic":  # it cannot slip: the integration's error, far below the sensors'
            assert slip < 0.05 * sensors, row
    text = "\n".join(as_built_lines(payload))
    assert "Drift on the two plants, taken apart" in text and "left unexplained" in text
    # the gains made for its 100 Hz, 10 ms loop on the 1 ms plant (BoundedLawSettings.for_loop)
    assert payload["feasible"]["limits"]["no_load_wheel_speed"] > payload["feasible"]["limits"]["max_wheel_speed"]
    gains = payload["feasible"]["loop_gains"]
    governor = {
        name: gains.pop(name)
        for name in ("governor_far_field_m", "governor_wheel_budget", "governor_substeps", "envelope_margin_rad_s")
    }
    assert gains == pytest.approx({"filter_time_s": 0.02, "tracking_time_s": 0.4, "inner_alpha_per_s": 25.0, "scrub_compensated_Nm": 0.0})  # fmt: skip
    assert "the inner GFTSMC's alpha 25/s; no scrub to compensate" in text
    # its motor's top speed: the governor's wheel budget (0.9 of it), far field and substeps (section 2)
    near, far = governor["governor_far_field_m"]
    assert (
        0 < near < far and governor["governor_substeps"] >= 1 and all(v > 0 for v in governor["governor_wheel_budget"])
    )
    assert f"handing over within {near:.4g} m" in text
    # one count of the paper's robot's 1024 a revolution per 10 ms period: its envelope's margin
    assert governor["envelope_margin_rad_s"] == pytest.approx(2 * math.pi / 1024 / 0.01)
    assert payload["feasible"]["limits"]["wheel_speed_margin"] == governor["envelope_margin_rad_s"]
    assert f"envelope {governor['envelope_margin_rad_s']:.4g} rad/s beyond the measured speed" in text
    exact = with_overrides(config, {"realism.encoder_ticks": "100000000", "realism.gyro_noise_scale": "0"})
    rows = report_payload(run_circle(exact))["feasible"]["rows"]
    analytic = {tuple(row["start"]): row for row in rows if row["plant"] == "analytic"}
    for row in (row for row in rows if row["plant"] == "mujoco"):
        ticks = 5e-8  # [m/m] a few counts of 1e8 a revolution over the path
        assert row["sensor_drift_per_metre"] < ticks < 0.1 * row["slip_drift_per_metre"], row
        integration = analytic[tuple(row["start"])]["slip_drift_per_metre"]
        assert row["drift_beyond_slip_per_metre"] == pytest.approx(integration, abs=ticks)
