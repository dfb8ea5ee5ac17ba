"""The scorecard from configuration to finished run folder: every robot's sweep in one pool, then the card.

The folder (``scorecard-<stamp>``, hidden and marked unfinished until done, removed if interrupted)
holds ``config.json``, ``parts/`` and ``traces/`` (each batch's rows and paths, as a sweep's),
``runs.parquet`` (every row, with its robot), ``scorecard.md``, ``scorecard.json``,
``scorecard.png``, ``report.html`` and ``timings.json`` (wall times, kept apart).
"""

from __future__ import annotations

import itertools
import time

from ddmr_mj.app.sweep import Execution, run_tasks
from ddmr_mj.core.sweep_plan import batch_tasks, plan_runs
from ddmr_mj.mj.analysis import grip_torque
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.reports.format import write_json
from ddmr_mj.reports.rundir import new_run_dir, write_config
from ddmr_mj.reports.scorecard import read_paths, write_scorecard
from ddmr_mj.reports.sweep import PARTS, read_rows
from ddmr_mj.studies.robots import torque_limits
from ddmr_mj.studies.scorecard import ScorecardConfig, sweeps
from ddmr_mj.studies.sweep import check_controllers, plant_settings


def run_scorecard(config: ScorecardConfig, *, out="runs", execution: Execution = Execution(), progress: bool = True):
    """Run the card; returns its finished folder. Every robot loads, stands and takes each of your
    controllers (a dry call) before the folder appears."""
    cards = sweeps(config)
    plans, motor_limits = [], {}
    for card in cards:
        if card.robot.model not in motor_limits:  # each robot loads, stands and meets your controllers once
            robot = load_robot(card.robot.model, wheels=card.robot.wheels, settings=plant_settings(card))
            grip = grip_torque(robot)
            check_controllers(card, robot, grip)
            motor_limits[card.robot.model] = torque_limits(card, robot, grip)["motor"]
        plans.append(plan_runs(card))
    robot_of = {run.run_id: card.robot.model for card, runs in zip(cards, plans) for run in runs}
    total = sum(len(runs) for runs in plans)
    with new_run_dir(out, "scorecard") as run:
        write_config(run.work, "scorecard", config)
        (run.work / PARTS).mkdir()
        tasks = itertools.chain.from_iterable(
            batch_tasks(card, runs, execution.batch_size, execution.threads) for card, runs in zip(cards, plans)
        )
        started = time.perf_counter()
        run_tasks(tasks, run.work, total, 0, execution, progress)
        wall = time.perf_counter() - started
        order = {run_id: i for i, run_id in enumerate(robot_of)}
        rows = sorted(read_rows(run.work), key=lambda row: order[row["run_id"]])
        rows = [dict(row, robot=robot_of[row["run_id"]]) for row in rows]
        write_scorecard(run.work, config, rows, read_paths(run.work), motor_limits)
        write_json(run.work / "timings.json", {"runs": total, "wall_s": wall, "runs_per_s": total / wall})
    return run.final
