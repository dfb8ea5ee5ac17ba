"""Each experiment from configuration to finished run folder: check, run the study, write its files.

These are what the command lines call. Every check that can fail (the robot file, the renderer,
the video size) runs before any long computation; the run folder appears only when complete
(:func:`~ddmr_mj.reports.rundir.new_run_dir`) and holds ``config.json`` with the configuration
and versions that produced it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import pathlib
import signal

import mujoco
import numpy as np

from ddmr_mj.core.budget import check_robot_steps, sample_count
from ddmr_mj.core.config import ExperimentConfig, GridConfig, ReferencesConfig, SmcStepConfig, ValidationConfig
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.realism import RealismConfig
from ddmr_mj.core.references import reference_label
from ddmr_mj.mj.analysis import grip_torque, tyre_friction
from ddmr_mj.mj.as_built import load_as_built, tyres_as_built
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.reports import circle, grid, references, smc_step, validation
from ddmr_mj.reports.format import pose
from ddmr_mj.reports.plots import law_name
from ddmr_mj.reports.rundir import new_run_dir, write_config
from ddmr_mj.studies.circle import CircleResult, run_circle, total_steps
from ddmr_mj.studies.feasible import traction_limits
from ddmr_mj.studies.gap_budget import gap_budget
from ddmr_mj.studies.grid import grid_steps, run_grid
from ddmr_mj.studies.references import references_steps, run_references
from ddmr_mj.studies.robots import check_loop, robot_settings, torque_limits
from ddmr_mj.studies.smc_step import smc_step_study
from ddmr_mj.studies.validation import settings_study, structural_check, validate, validation_steps

VIDEO_COLOURS = (
    (0.9, 0.25, 0.2, 1.0),
    (0.95, 0.65, 0.1, 1.0),
    (0.9, 0.9, 0.25, 1.0),
    (0.25, 0.6, 0.95, 1.0),
    (0.35, 0.85, 0.35, 1.0),
)


@contextlib.contextmanager
def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    with tqdm(total=total, unit="step", disable=not enabled, desc="simulating") as bar:
        yield bar.update


@contextlib.contextmanager
def _quiet_mujoco_warnings():
    """Collect MuJoCo's warnings instead of printing them over the progress bar; runs flag instability themselves."""
    warnings: list[str] = []
    _set_warning_handler(warnings.append)
    try:
        yield warnings
    finally:
        _set_warning_handler(None)


def _set_warning_handler(handler) -> None:
    """``mujoco.set_mju_user_warning(handler)`` with Ctrl-C and SIGTERM held until it returns: a
    KeyboardInterrupt raised inside the binding's call surfaces as MuJoCo's ``UnexpectedError``
    (seen when the interruption tests' SIGINT met it), instead of the clean stop."""
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        mujoco.set_mju_user_warning(handler)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def run_circle_experiment(
    config: ExperimentConfig,
    *,
    out,
    command: str,
    renderer: str = "egl",
    fps: float = 25.0,
    size: tuple[int, int] = (640, 480),
    video_setting: str = "motor",
    progress: bool = True,
) -> pathlib.Path:
    """The circle experiment into a new run folder under ``out``; returns the folder."""
    robot = load_robot(config.robot.model, wheels=config.robot.wheels, settings=robot_settings(config))
    check_robot_steps(total_steps(config, robot.timestep), "the circle experiment")
    check_stands_and_limits(config, robot)
    check_loop(config, robot.timestep)
    stride = _video_stride(robot, fps, size, renderer)
    with (
        new_run_dir(out, reference_label(config.reference.name)) as run,
        _quiet_mujoco_warnings() as warnings,
        _video_job(config, run.work / f"{config.reference.name}.mp4", stride, size) as video,
    ):
        write_config(run.work, "circle", config)
        with _progress(total_steps(config, robot.timestep), progress) as update:
            # the feasible runs come first: their video renders in worker processes while the rest runs
            result = run_circle(
                config, progress=update, snapshot_every=stride, after_feasible=video and video.start_feasible
            )
        if video is not None and result.feasible is None:
            video.start(result.reference, result.timestep, *_paper_tiles(result, video_setting, stride))
        circle.write_report(run.work, result, video=video and video.path.name, command=command)
        if video is not None:
            video.wait()
    if warnings:
        print(f"MuJoCo warned {len(warnings)} times; report.md lists each warning with its run")
    return run.final


class _VideoJob:
    """The circle video, rendered in parts by worker processes while this one goes on, then joined.

    Each worker gets plain arrays (the tiles' actors and errors, the reference, the legend) and
    loads the robot again from its file (a GL context does not cross processes); MuJoCo's backend
    is the one the command line chose (``MUJOCO_GL`` is inherited).
    """

    def __init__(self, pool, config: ExperimentConfig, path: pathlib.Path, stride: int, size):
        self.pool, self.config, self.path, self.stride, self.size = pool, config, path, stride, size
        self.futures, self.parts = [], 1

    def start_feasible(self, feasible, robot, start_rows) -> None:
        """Start the video of the feasible runs (``run_circle``'s ``after_feasible``)."""
        tiles = _feasible_tiles(feasible, robot, start_rows, self.config.feasible.names, self.stride)
        self.start(feasible.reference, robot.timestep, tiles, _legend(start_rows, ghosts=True))

    def start(self, reference, timestep: float, tiles, legend) -> None:
        """Start rendering ``tiles`` over ``reference`` (samples every ``timestep`` [s])."""
        from ddmr_mj.reports.video import VideoRequest, render_video, video_parts

        request = VideoRequest(
            self.config.robot.model,
            self.config.robot.wheels,
            robot_settings(self.config),
            tiles,
            legend,
            np.arange(len(tiles[0].actors[0].qpos)) * self.stride * timestep,
            reference.pose[:, :2],
            self.size,
            1.0 / (self.stride * timestep),
            self.path,
        )
        self.parts = video_parts(request)
        self.futures = [self.pool.submit(render_video, request, part, self.parts) for part in range(self.parts)]

    def wait(self) -> None:
        """Wait for the video's parts and join them into its file."""
        from ddmr_mj.reports.video import join_video

        if self.futures:
            for future in self.futures:
                future.result()
            join_video(self.path, self.parts)


@contextlib.contextmanager
def _video_job(config: ExperimentConfig, path: pathlib.Path, stride: int | None, size):
    """A :class:`_VideoJob` on :data:`~ddmr_mj.reports.video.VIDEO_PARTS` spawned workers (none
    without a renderer); stopped or failed, the workers are terminated (:func:`ddmr_mj.workers.executor`)."""
    if stride is None:
        yield None
        return
    from ddmr_mj.reports.video import VIDEO_PARTS, prepare_worker
    from ddmr_mj.workers import executor

    with executor("process", workers=VIDEO_PARTS) as pool:
        for _ in range(VIDEO_PARTS):
            pool.submit(prepare_worker)  # the workers import while the first runs go on
        yield _VideoJob(pool, config, path, stride, size)


def check_stands_and_limits(config, robot) -> None:
    """Fail before any run if the robot cannot stand (a timestep too coarse) or the motor limit
    leaves a feasible cascade nothing to turn with."""
    grip = grip_torque(robot)
    if config.feasible.names:
        traction_limits(robot, torque_limits(config, robot, grip)["motor"], grip, tyre_friction(robot))


def _video_stride(robot, fps: float, size: tuple[int, int], renderer: str) -> int | None:
    """Physics steps per frame (none without a renderer); fails here, before any run, if the video cannot be made."""
    from ddmr_mj.mj.render import make_renderer

    width, height = size
    if width < 16 or height < 16:
        raise DdmrError(f"video size must be at least 16x16 px, got {width}x{height}")
    if not (fps >= 25 and math.isfinite(fps)):
        raise DdmrError(f"--fps must be a finite number of at least 25, got {fps:g}")
    if renderer == "none":
        return None
    buffer = robot.model.vis.global_
    if buffer.offwidth < width or buffer.offheight < height:
        raise DdmrError(
            f"the scene's offscreen buffer is {buffer.offwidth}x{buffer.offheight}; --width/--height {width}x{height} do not fit"
        )
    make_renderer(robot.model, width, height).close()
    return max(1, int(1.0 / (fps * robot.timestep)))


def _colour(index: int) -> tuple[float, float, float, float]:
    return VIDEO_COLOURS[index % len(VIDEO_COLOURS)]


def _legend(start_rows, *, ghosts: bool) -> list[tuple[str, tuple[float, ...]]]:
    """The video's key: a colour per start (the same in every tile), the ghost and the reference."""
    from ddmr_mj.mj.render import GHOST_RGBA

    legend = [(f"MuJoCo from {pose(start)}", _colour(i)) for i, start in enumerate(start_rows)]
    if ghosts:
        legend.append(("pale ghost: the analytic plant", (*GHOST_RGBA[:3], 1.0)))
    legend.append(("white line: the reference", (1.0, 1.0, 1.0, 1.0)))
    return legend + [("cm: each MuJoCo robot's distance from it", (0.6, 0.6, 0.6, 1.0))]


def _position_errors(pose: np.ndarray, reference_pose: np.ndarray) -> np.ndarray:
    """Distance [m] of each robot's P (frames, robots, 3) from the reference's (frames, 3)."""
    return np.hypot(pose[..., 0] - reference_pose[:, None, 0], pose[..., 1] - reference_pose[:, None, 1])


def _feasible_tiles(feasible, robot, start_rows, laws, stride: int):
    """A tile per feasible cascade: its MuJoCo robot from every start, solid, each with its analytic ghost."""
    from ddmr_mj.mj.render import Actor, qpos_from_poses
    from ddmr_mj.reports.video import VideoTile

    tiles = []
    for law in laws:
        solid = feasible.run(plant="mujoco", law=law).traces
        ghost = feasible.run(plant="analytic", law=law).traces
        angles = np.cumsum(np.nan_to_num(ghost.wheel_speeds), axis=0)[::stride] * robot.timestep
        frames = len(solid.snapshots)
        frame_times = np.arange(frames) * stride * robot.timestep
        actors, ghosts = [], []
        for i in range(len(start_rows)):
            visible = frame_times < np.nan_to_num(solid.diverged_at[i], nan=np.inf)
            actors.append(Actor(solid.snapshots[:, i], _colour(i), visible))
            qpos = qpos_from_poses(robot, ghost.pose[::stride, i][:frames], angles[:frames, i])
            ghosts.append(Actor(qpos, _colour(i), np.isfinite(ghost.pose[::stride, i, 0][:frames]), ghost=True))
        errors = _position_errors(solid.pose[::stride][:frames], feasible.reference.pose[::stride][:frames])
        colours = [_colour(i) for i in range(len(start_rows))]
        tiles.append(VideoTile(law_name(law), actors + ghosts, colours, errors))
    return tiles


def _paper_tiles(result: CircleResult, setting: str, stride: int):
    """One tile: the paper cascade's MuJoCo robot from every start under torque ``setting``."""
    from ddmr_mj.mj.render import Actor
    from ddmr_mj.reports.video import VideoTile

    config = result.config
    shown = result.run(plant="mujoco", torque_setting=setting, outer=config.outer_laws[0], inner=config.inner_laws[0])
    frames = len(shown.traces.snapshots)
    frame_times = np.arange(frames) * stride * result.timestep
    actors = [
        Actor(shown.traces.snapshots[:, i], _colour(i), frame_times < np.nan_to_num(shown.diverged_at[i], nan=np.inf))
        for i in range(len(result.start_rows))
    ]
    errors = _position_errors(shown.traces.pose[::stride][:frames], result.reference.pose[::stride][:frames])
    colours = [_colour(i) for i in range(len(result.start_rows))]
    title = f"paper cascade, {config.inner_laws[0].upper()}, {setting} torque"
    return [VideoTile(title, actors, colours, errors)], _legend(result.start_rows, ghosts=False)


def run_validation_experiment(config: ValidationConfig, *, out) -> tuple[pathlib.Path, dict]:
    """Open-loop validation, structural check and (if configured) the settings study; returns (folder, payload).

    ``--realism as-built`` drives the wheels with the DC motor of the robot's ``as_built.json``
    (MuJoCo's ``dcmotor`` and the analytic plant's motor, volts in)."""
    settings, as_built = robot_settings(config), None
    if config.realism != "ideal":  # lab is as-built here: an open loop has no estimator
        as_built = load_as_built(resolve_model(config.robot.model))
        settings = dataclasses.replace(settings, dc_motor=as_built.motor)
        if config.tyre_contact == "profile":  # the motor's check runs on the file's contact by default
            settings = tyres_as_built(settings, as_built.tyre_contact)
    robot = load_robot(config.robot.model, wheels=config.robot.wheels, settings=settings)
    check_robot_steps(validation_steps(robot, config.duration), "the validation")
    grip_torque(robot)  # it must stand at its timestep
    motor = None if as_built is None else as_built.motor
    with new_run_dir(out, "validate") as run:
        write_config(run.work, "validate", config)
        result = validate(robot, duration=config.duration, torque_scale=config.torque_scale, motor=motor)
        structure = structural_check(robot)
        budget = gap_budget(result, config.robot.model, config.robot.wheels, settings) if config.budget else None
        study = (
            settings_study(config.robot.model, wheels=config.robot.wheels, duration=config.duration, base=settings)
            if config.study
            else None
        )
        payload = validation.write_report(
            run.work, result, structure, study, budget, as_built, config.realism, config.tyre_contact == "profile"
        )
    return run.final, payload


def run_references_experiment(config: ReferencesConfig, *, out, progress: bool = True) -> pathlib.Path:
    robot = load_robot(
        config.experiment.robot.model, wheels=config.experiment.robot.wheels, settings=robot_settings(config.experiment)
    )
    check_robot_steps(references_steps(config, robot.timestep), "the references experiment")
    check_stands_and_limits(config.experiment, robot)
    with new_run_dir(out, "references") as run, _quiet_mujoco_warnings():
        write_config(run.work, "references", config)
        with _progress(references_steps(config, robot.timestep), progress) as update:
            results = run_references(config, progress=update)
        references.write_references_report(run.work, results)
    return run.final


def run_smc_step_experiment(config: SmcStepConfig, *, out) -> pathlib.Path:
    for timestep in config.timesteps:  # one step's two runs at a time
        samples = sample_count(config.duration, timestep)
        check_robot_steps(
            2 * samples, f"the {timestep:g} s step", "shorten --duration or drop the finest of --timesteps"
        )
    with new_run_dir(out, "smc_step") as run:  # first: an --out that cannot be written fails at once
        write_config(run.work, "smc_step", config)
        smc_step.write_smc_step_report(run.work, config, smc_step_study(config))
    return run.final


def run_grid_experiment(config: GridConfig, *, out, progress: bool = True) -> pathlib.Path:
    robot = load_robot(config.robot.model, wheels=config.robot.wheels, settings=robot_settings(config))
    check_robot_steps(grid_steps(config, robot.timestep), "the grid")
    check_stands_and_limits(config, robot)
    with new_run_dir(out, "grid") as run, _quiet_mujoco_warnings():
        write_config(run.work, "grid", config)
        with _progress(grid_steps(config, robot.timestep), progress) as update:
            results = run_grid(config, progress=update)
        grid.write_grid_report(run.work, config, results)
    return run.final


def run_claims_experiment(config: ExperimentConfig, *, out) -> pathlib.Path:
    from ddmr_mj.reports.claims import write_claims_report
    from ddmr_mj.studies.claims import all_claims

    if config.realism != RealismConfig():
        raise DdmrError(
            "the claims are the paper's, about its ideal loop: --realism and its items take their defaults here"
        )
    params = load_robot(config.robot.model, wheels=config.robot.wheels).params
    with new_run_dir(out, "claims") as run:
        write_config(run.work, "claims", config)
        write_claims_report(run.work, all_claims(config, params))
    return run.final
