"""The as-built study from configuration to finished run folder, resumable at any moment.

Every robot's item sweeps (:func:`ddmr_mj.studies.as_built_study.sweeps`) run in one pool as the
scorecard's do; the folder (``as_built-<stamp>``, hidden as ``.as_built-<stamp>.partial`` with an
``INCOMPLETE`` file until the last run is in) holds ``config.json``, ``parts/`` (each finished
batch's rows, as a sweep's) and, once done, ``as_built.md``, ``as_built.json``, one figure per
robot and ``runs.parquet``. ``--resume FOLDER`` skips every run already in a part.
"""

from __future__ import annotations

import itertools
import pathlib
import shutil

from ddmr_mj.app.sweep import Execution, run_tasks
from ddmr_mj.core.errors import DdmrError, Interrupted
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.core.sweep_plan import batch_tasks, plan_runs, point_overrides, sweep_points
from ddmr_mj.mj.as_built import load_as_built
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.reports.as_built_study import write_study
from ddmr_mj.reports.rundir import finish_run_dir, read_config, reserve_run_dir, write_config
from ddmr_mj.reports.sweep import PARTS, read_rows
from ddmr_mj.studies.as_built_study import AsBuiltStudyConfig, profile_values, sweeps
from ddmr_mj.studies.sweep import check_loop, plant_settings

EXPERIMENT = "as_built"


def _profiles(config: AsBuiltStudyConfig) -> dict[str, dict]:
    """Each robot's profile values (a robot without a profile is refused here, in one line)."""
    return {robot: profile_values(load_as_built(resolve_model(robot))) for robot in config.robots}


def run_as_built_study(
    config: AsBuiltStudyConfig | None, *, out="runs", resume=None, execution: Execution = Execution(), progress=True
) -> pathlib.Path:
    """Run (or resume) the study; returns its finished folder."""
    if resume is not None:
        folder = pathlib.Path(resume)
        if not (folder / "config.json").is_file():
            raise DdmrError(f"--resume {folder}: no config.json there (is it an as-built study's folder?)")
        config = read_config(folder, AsBuiltStudyConfig, EXPERIMENT, flag="--resume")
    profiles = _profiles(config)
    cards = sweeps(config, profiles)
    plans = [plan_runs(card) for _, _, card in cards]  # a bad plan fails here, before any folder
    for robot in config.robots:  # and a loop that does not fit a robot's physics step or its runs
        card = next(card for name, _, card in cards if name == robot)
        timestep = load_robot(card.robot.model, wheels=card.robot.wheels, settings=plant_settings(card)).timestep
        for _, _, point_config in (entry for entry in cards if entry[0] == robot):
            for point in sweep_points(point_config):
                check_loop(with_overrides(point_config, point_overrides(point_config, point)), timestep)
    if resume is None:
        run = reserve_run_dir(out, EXPERIMENT, "this study did not finish: resume it with --resume\n")
        try:
            (run.work / PARTS).mkdir()
            write_config(run.work, EXPERIMENT, config)
        except BaseException:
            shutil.rmtree(run.work, ignore_errors=True)
            raise
        folder = run.work
    tags = {run.run_id: (robot, item) for (robot, item, _), runs in zip(cards, plans) for run in runs}
    done = {row["run_id"] for row in read_rows(folder)}
    todo = [[run for run in runs if run.run_id not in done] for runs in plans]
    tasks = itertools.chain.from_iterable(
        batch_tasks(card, runs, execution.batch_size, execution.threads) for (_, _, card), runs in zip(cards, todo) if runs
    )  # fmt: skip
    try:
        run_tasks(tasks, folder, len(tags), len(done & set(tags)), execution, progress)
        order = {run_id: i for i, run_id in enumerate(tags)}
        rows = sorted(
            (row for row in read_rows(folder) if row["run_id"] in order), key=lambda row: order[row["run_id"]]
        )
        rows = [dict(row, robot=tags[row["run_id"]][0], item=tags[row["run_id"]][1]) for row in rows]
        write_study(folder, config, rows, profiles)
        final = folder.with_name(folder.name[1 : -len(".partial")]) if folder.name.endswith(".partial") else folder
        finish_run_dir(folder, final)
    except Interrupted as stop:  # from here on, the folder is kept for --resume
        if folder.exists():
            stop.note = f"the finished runs are kept; resume with --resume {folder}"
        raise
    return final
