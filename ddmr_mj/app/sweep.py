"""A sweep from configuration to finished run folder, resumable at any moment.

The folder (``sweep-<stamp>``, hidden as ``.sweep-<stamp>.partial`` with an ``INCOMPLETE`` file
until the last run is in) holds

* ``config.json``: the configuration and versions (written first: it defines the plan);
* ``parts/part-<run id>.parquet``: the rows of one finished batch (:mod:`ddmr_mj.reports.sweep`);
* once every run is in: the report (:func:`ddmr_mj.reports.sweep.write_report`) and
  ``timings.json`` (wall times, kept out of the result files so that those are the same at every rerun).

``--resume FOLDER`` reads the configuration back, skips every run whose id is in a part, and
runs the rest; a finished folder has nothing left and is not touched.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import shutil
import time

from ddmr_mj.core.budget import check_robot_steps, check_samples, sample_count
from ddmr_mj.core.config import SweepConfig
from ddmr_mj.core.errors import DdmrError, Interrupted
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.core.sweep_plan import batch_tasks, plan_runs, point_overrides, sweep_points
from ddmr_mj.reports.format import write_json
from ddmr_mj.reports.rundir import INCOMPLETE, finish_run_dir, read_config, reserve_run_dir, write_config
from ddmr_mj.reports.sweep import PARTS, TRACES, read_rows, write_report, write_rows, write_traces
from ddmr_mj.studies.sweep import check_controllers, check_loop, plant_settings
from ddmr_mj.workers import SerialExecutor, executor, run_batch_task


@dataclasses.dataclass(frozen=True)
class Execution:
    """How a sweep runs (not what it computes: none of this changes a number)."""

    executor: str = "process"
    workers: int | None = None  # processes; default every core
    batch_size: int = 128  # runs per task
    threads: int = 1  # rollout threads per worker
    scheduler: str | None = None  # a Dask scheduler's address

    def __post_init__(self):
        from ddmr_mj.workers import EXECUTORS

        if self.executor not in EXECUTORS:
            raise DdmrError(f"--executor {self.executor!r}: choose from {', '.join(EXECUTORS)}")
        for name, value, least in (
            ("workers", self.workers, 1),
            ("batch-size", self.batch_size, 1),
            ("threads", self.threads, 0),
        ):
            if value is not None and (not isinstance(value, int) or value < least):
                raise DdmrError(f"--{name} must be an integer of at least {least}, got {value!r}")


def _new_folder(out, config: SweepConfig) -> pathlib.Path:
    """A new sweep folder holding its ``config.json`` (so that ``--resume`` can go on from it), or
    nothing at all where that fails or is interrupted."""
    run = reserve_run_dir(out, "sweep", "this sweep did not finish: its parts are kept; resume it with --resume\n")
    try:
        (run.work / PARTS).mkdir()
        write_config(run.work, "sweep", config)
    except OSError as error:
        shutil.rmtree(run.work, ignore_errors=True)
        raise DdmrError(f"--out {out} cannot be written: {error.strerror or error}") from None
    except BaseException:
        shutil.rmtree(run.work, ignore_errors=True)
        raise
    return run.work


def open_resume(folder) -> tuple[pathlib.Path, SweepConfig]:
    """(the folder, its configuration) of a sweep to resume; one-line errors for anything else."""
    folder = pathlib.Path(folder)
    if not (folder / "config.json").is_file():
        raise DdmrError(f"--resume {folder}: no config.json there (is it a sweep's run folder?)")
    config = read_config(folder, SweepConfig, "sweep", flag="--resume")
    (folder / PARTS).mkdir(exist_ok=True)
    return folder, config


def _final_name(folder: pathlib.Path) -> pathlib.Path:
    name = folder.name
    if name.startswith(".") and name.endswith(".partial"):
        return folder.with_name(name[1 : -len(".partial")])
    return folder


def run_sweep(
    config: SweepConfig | None,
    *,
    out="runs",
    resume=None,
    execution: Execution = Execution(),
    progress: bool = True,
) -> tuple[pathlib.Path, int]:
    """Run (or resume) a sweep; returns (its finished folder, the number of runs this call ran).

    A run that fails is a row with its status and reason. Interrupted (Ctrl-C, SIGTERM, kill -9),
    the folder keeps every finished batch and ``--resume`` goes on from there.
    """
    if resume is not None:
        folder, config = open_resume(resume)
    else:
        from ddmr_mj.mj.analysis import grip_torque, tyre_friction
        from ddmr_mj.mj.loading import load_robot
        from ddmr_mj.studies.feasible import traction_limits
        from ddmr_mj.studies.robots import torque_limits

        plan_runs(config)  # a bad plan fails here, before any run
        points = [with_overrides(config, point_overrides(config, point)) for point in sweep_points(config)]
        robots = {}
        for point in points:  # a bad robot of any point fails here, one that cannot stand or step (arena,
            settings = plant_settings(point)  # timestep), and a duration too long to sample
            if (point.robot, settings) not in robots:
                robots[point.robot, settings] = load_robot(
                    point.robot.model, wheels=point.robot.wheels, settings=settings
                )
                grip = grip_torque(robots[point.robot, settings])
                check_controllers(point, robots[point.robot, settings], grip)  # a broken controller of yours
                if "feasible" in point.cascades:  # a motor limit that leaves nothing to turn with
                    robot = robots[point.robot, settings]
                    traction_limits(robot, torque_limits(point, robot, grip)["motor"], grip, tyre_friction(robot))
            timestep = robots[point.robot, settings].timestep
            check_loop(point, timestep)  # its loop as built fits the step and the runs
            for cascade, duration in (("paper", point.duration), ("feasible", point.feasible.duration)):
                if cascade in point.cascades:
                    samples = sample_count(duration, timestep)
                    check_samples(samples, duration, timestep)
                    if point.traces:  # each worker holds up to two batches' traces
                        in_flight = 2 * execution.batch_size * (execution.workers or os.cpu_count() or 1)
                        check_robot_steps(
                            in_flight * samples, "--traces", "shorten --duration, or lower --batch-size or --workers"
                        )
        folder = _new_folder(out, config)
    try:
        return _complete(folder, config, execution, progress)
    except Interrupted as stop:  # at any moment from here on, the folder is kept for --resume
        if folder.exists():  # not when the stop came as it was published (its note says so)
            stop.note = f"the finished runs are kept; resume with --resume {folder}"
        raise


def _complete(
    folder: pathlib.Path, config: SweepConfig, execution: Execution, progress: bool
) -> tuple[pathlib.Path, int]:
    """Run what ``folder`` lacks of ``config``'s plan, write the report, and rename the folder into place."""
    runs = plan_runs(config)
    done = {row["run_id"] for row in read_rows(folder)}
    planned = {run.run_id for run in runs}
    if done - planned:
        raise DdmrError(
            f"--resume {folder}: {len(done - planned)} of its runs are not in the plan of its config.json "
            "(written by another version of ddmr-mj?); start a new sweep"
        )
    todo = [run for run in runs if run.run_id not in done]
    if not todo and not (folder / INCOMPLETE).exists():
        final = _final_name(folder)  # finished (a kill may have come before its rename): touched at most by that
        finish_run_dir(folder, final)
        return final, 0
    started = time.perf_counter()
    tasks = batch_tasks(config, todo, execution.batch_size, execution.threads)
    run_tasks(tasks, folder, len(runs), len(done), execution, progress)
    wall = time.perf_counter() - started
    rows = read_rows(folder)
    order = {run.run_id: i for i, run in enumerate(runs)}
    rows = sorted((row for row in rows if row["run_id"] in order), key=lambda row: order[row["run_id"]])
    write_report(folder, config, rows)
    write_json(
        folder / "timings.json",
        {
            "runs_this_call": len(todo),
            "wall_s": wall,
            "runs_per_s": len(todo) / wall if wall > 0 else None,
            "execution": dataclasses.asdict(execution),
        },
    )
    final = _final_name(folder)
    finish_run_dir(folder, final)
    return final, len(todo)


def run_tasks(tasks, folder: pathlib.Path, total: int, done: int, execution: Execution, progress: bool) -> None:
    """Run the batch ``tasks`` (:class:`~ddmr_mj.core.sweep_plan.BatchTask`), a bounded number in
    flight, each part (and its traces) written into ``folder`` as its batch ends; ``total`` and
    ``done``: the runs of the whole plan and those already done, for the progress bar.

    At most two batches per worker (Dask: per worker thread) are submitted at a time (one for the
    serial executor, which runs a batch when it is submitted), so that a part is on disk as soon as its batch is done and
    the driver holds no more than those batches' results.
    """
    import concurrent.futures

    from tqdm import tqdm

    tasks = iter(tasks)
    with (
        executor(execution.executor, workers=execution.workers, scheduler=execution.scheduler) as pool,
        tqdm(total=total, initial=done, unit="run", desc="sweep", disable=not progress, smoothing=0.1) as bar,
    ):
        running = set()
        window = 1 if isinstance(pool, SerialExecutor) else 2 * pool.parallelism
        try:
            while True:
                while len(running) < window:
                    task = next(tasks, None)
                    if task is None:
                        break
                    running.add(pool.submit(run_batch_task, task))
                if not running:
                    break
                finished, running = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in finished:
                    rows, traces = future.result()
                    name = f"part-{rows[0]['run_id']}"
                    if traces is not None:  # before the rows: a part on disk means its traces are too
                        write_traces(folder / TRACES / f"{name}.npz", traces)
                    write_rows(folder / PARTS / f"{name}.parquet", rows)
                    bar.update(len(rows))
        finally:
            for future in running:
                future.cancel()
