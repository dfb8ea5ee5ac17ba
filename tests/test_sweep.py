"""A small sweep (32 short runs): its rows do not depend on the executor, the batch size or an
interruption; a killed sweep resumes with no run lost or counted twice; failures are rows."""

import dataclasses
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from ddmr_mj.app.sweep import Execution, run_sweep
from ddmr_mj.cli import run_main
from ddmr_mj.core.config import FeasibleConfig, SweepConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.sweep_plan import batch_tasks, plan_runs
from ddmr_mj.reports.rundir import INCOMPLETE
from ddmr_mj.reports.sweep import read_rows
from ddmr_mj.studies import sweep_stats
from ddmr_mj.studies.sweep import run_batch

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMALL = SweepConfig(seeds=2, duration=1.0, feasible=FeasibleConfig(laws=("gftsmc",), duration=1.0))
SMALL_FLAGS = ["--seeds", "2", "--duration", "1", "--feasible.duration", "1"]


def _rows(folder: pathlib.Path) -> list[dict]:
    return pq.read_table(folder / "runs.parquet").to_pylist()


def _same(a: list[dict], b: list[dict]) -> bool:
    """Row for row, value for value (NaN equal to NaN)."""
    if [r["run_id"] for r in a] != [r["run_id"] for r in b]:
        return False
    for x, y in zip(a, b):
        for key in x:
            u, v = x[key], y[key]
            if not (u == v or (isinstance(u, float) and math.isnan(u) and math.isnan(v))):
                return False
    return True


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    folder, ran = run_sweep(
        SMALL, out=tmp_path_factory.mktemp("serial"), execution=Execution("serial", batch_size=3), progress=False
    )
    return folder, ran


def test_the_plan_names_every_run_once_and_pairs_the_laws():
    runs = plan_runs(SMALL)
    assert len(runs) == 2 * 2 * 2 * 2 * 2  # seeds x starts x cascades x laws x plants
    assert len({run.run_id for run in runs}) == len(runs)
    more = {run.run_id for run in plan_runs(dataclasses.replace(SMALL, seeds=3))}
    assert {run.run_id for run in runs} < more  # a sweep extended by a seed keeps its runs' ids
    tasks = batch_tasks(SMALL, runs, 3)
    assert all(len({run.batch_key for run in task.runs}) == 1 and len(task.runs) <= 3 for task in tasks)


def test_a_sweep_keeps_its_run_ids_when_a_setting_it_does_not_use_is_added():
    """Resuming a sweep finds its finished runs by id: an ideal sweep keeps the ids it had before
    --realism (as 8033987 gave them). A lab sweep does not keep those it had before --back-emf
    (8033987's first: cef0c92f92955d3d), since its default, the back-EMF compensated at the
    wheel-speed reference, changed its numbers; the default and --back-emf reference are one run,
    --back-emf measured and --predict each another. Nor those it had before --tyre-contact
    (df20ee4's first: 7fabdb9a7e405fbd): the tyres as built and the envelope's margin changed
    them; the default and --tyre-contact profile are one run, --tyre-contact file another."""
    from ddmr_mj.core.realism import RealismConfig

    def ids(**realism):
        return {run.run_id for run in plan_runs(SweepConfig(seeds=1, realism=RealismConfig(**realism)))}

    assert plan_runs(SweepConfig(seeds=1))[0].run_id == "208703581484f426"
    lab = ids(level="lab")
    assert "cef0c92f92955d3d" not in lab and lab == ids(level="lab", back_emf="reference")
    assert lab.isdisjoint(ids(level="lab", back_emf="measured")) and lab.isdisjoint(ids(level="lab", predict=True))
    assert "7fabdb9a7e405fbd" not in lab and lab == ids(level="lab", tyre_contact="profile")
    assert lab.isdisjoint(ids(level="lab", tyre_contact="file"))


@pytest.mark.slow
def test_serial_sweep_writes_every_run_and_a_summary(serial):
    folder, ran = serial
    rows = _rows(folder)
    assert ran == len(rows) == 32 and not (folder / INCOMPLETE).exists() and not folder.name.startswith(".")
    assert {row["status"] for row in rows} == {"ok"}
    for name in ("runs.csv", "summary.json", "sweep.md", "sweep_distributions.png", "sweep_convergence.png"):
        assert (folder / name).is_file(), name
    paired = sweep_stats.paired_comparisons(rows)
    assert len(paired) == 4 and all(entry["pairs"] == 4 for entry in paired)  # 2 starts x 2 seeds per group
    # the paper cascade's SMC inner loop chatters: its torque varies far more than the GFTSMC's
    paper = [e for e in paired if e["cascade"] == "paper" and e["plant"] == "analytic"][0]
    assert paper["metrics"]["torque_variation"]["first_wins"] == 1.0


@pytest.mark.slow
def test_rows_do_not_depend_on_executor_or_batch_size(serial, tmp_path):
    folder, _ = serial
    process, _ = run_sweep(SMALL, out=tmp_path, execution=Execution("process", workers=2, batch_size=5), progress=False)
    assert _same(_rows(folder), _rows(process))


@pytest.mark.slow
def test_a_two_worker_dask_cluster_gives_the_local_rows(serial, tmp_path):
    pytest.importorskip("distributed")
    folder, _ = serial
    dask, _ = run_sweep(SMALL, out=tmp_path, execution=Execution("dask", workers=2, batch_size=4), progress=False)
    assert _same(_rows(folder), _rows(dask))


@pytest.mark.slow
def test_a_finished_sweep_started_again_does_no_work(serial):
    folder, _ = serial
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    again, ran = run_sweep(None, resume=folder, execution=Execution("serial"), progress=False)
    assert again == folder and ran == 0
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == before


def _start(out: pathlib.Path, *extra) -> subprocess.Popen:
    command = [sys.executable, "-m", "experiments.sweep", "--out", str(out), "--no-progress", *SMALL_FLAGS]
    command += ["--executor", "serial", "--batch-size", "2", *extra]
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_parts(process, out: pathlib.Path, count: int, timeout: float = 120.0) -> pathlib.Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for partial in out.glob(".sweep-*.partial"):
            if len(list((partial / "parts").glob("part-*.parquet"))) >= count:
                return partial
        assert process.poll() is None, process.communicate()
        time.sleep(0.02)
    process.kill()
    raise AssertionError("the sweep wrote no parts in time")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill -9", "Ctrl-C"])
def test_a_killed_sweep_resumes_with_no_run_lost_or_counted_twice(serial, tmp_path, sig):
    process = _start(tmp_path)
    partial = _wait_for_parts(process, tmp_path, 3)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == (-sig if sig == signal.SIGKILL else 128 + sig)
    if sig == signal.SIGINT:
        assert stderr.strip().splitlines()[-1] == (
            f"error: interrupted by SIGINT; the finished runs are kept; resume with --resume {partial}"
        )
    assert (partial / INCOMPLETE).is_file() and not (partial / "runs.parquet").exists()
    kept = read_rows(partial)
    assert 6 <= len(kept) < 32
    # resumed by its command line, in this process (the kill needed another one; the resume does not)
    from experiments.sweep import main

    assert run_main(main, ["--resume", str(partial), "--no-progress", "--executor", "serial"]) == 0
    (folder,) = [p for p in tmp_path.iterdir()]
    assert not folder.name.startswith(".") and not (folder / INCOMPLETE).exists()
    rows = _rows(folder)
    assert len(rows) == len({row["run_id"] for row in rows}) == 32
    assert _same(_rows(serial[0]), rows)


def test_resume_refuses_what_is_not_a_sweep_and_configuration_flags(tmp_path):
    from experiments.sweep import main

    with pytest.raises(DdmrError, match="no config.json"):
        main(["--resume", str(tmp_path), "--no-progress"])
    with pytest.raises(DdmrError, match="give no configuration flags"):
        main(["--resume", str(tmp_path), "--seeds", "3"])


def test_a_run_that_raises_is_a_failed_row_and_the_others_go_on(monkeypatch):
    from ddmr_mj.studies import sweep

    runs = [run for run in plan_runs(SMALL) if run.cascade == "paper" and run.plant == "analytic"][:4]
    (task,) = batch_tasks(SMALL, runs, 4)
    real = sweep._run_together

    def fail_the_second(config, batch, nthread):
        if any(run.run_id == runs[1].run_id for run in batch):
            raise FloatingPointError("made to fail")
        return real(config, batch, nthread)

    monkeypatch.setattr(sweep, "_run_together", fail_the_second)
    rows = run_batch(task)
    assert [row["status"] for row in rows] == ["ok", "error", "ok", "ok"]
    assert rows[1]["reason"].startswith("FloatingPointError: made to fail")


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        status = pathlib.Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status


@pytest.mark.slow
def test_kill_9_of_a_process_pool_sweep_leaves_no_worker_running(tmp_path):
    command = [sys.executable, "-m", "experiments.sweep", "--out", str(tmp_path), "--no-progress", *SMALL_FLAGS]
    command += ["--executor", "process", "--workers", "2", "--batch-size", "2"]
    process = subprocess.Popen(command, cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)  # fmt: skip
    _wait_for_parts(process, tmp_path, 1)
    children = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True, text=True).stdout.split()
    workers = [int(pid) for pid in children]
    assert workers, "the pool's workers were not found"
    process.kill()
    process.communicate(timeout=60)
    deadline = time.monotonic() + 15
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in workers), "a worker outlived its killed sweep"
