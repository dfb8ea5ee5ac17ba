"""The speed of each way to step the robot, measured in one process, in one run, on the default scene.

Every figure is a wall time per (robot-)step [us] on this machine, the median of a few rounds, each
taking the two figures of a ratio back to back; the ratios are what carries to another machine. Each
measurement runs the paper's default circle from the paper's starts (the paper cascade, GFTSMC
inner loop, under the paper's disturbance where a closed loop runs), after one untimed warm-up.
Nothing here writes a file.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

import mujoco
import numpy as np
from mujoco import rollout

from ddmr_mj.core import kernels
from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.budget import sample_count
from ddmr_mj.core.closed_loop import simulate
from ddmr_mj.core.config import PAPER_STARTS, PLANTS, ExperimentConfig, SweepConfig
from ddmr_mj.core.controllers import Cascade
from ddmr_mj.core.disturbance import DisturbanceConfig, disturbance_samples
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.feasible import FEASIBLE_LAWS
from ddmr_mj.core.references import sample_reference
from ddmr_mj.core.row_controller import RowController
from ddmr_mj.core.summary import summarize
from ddmr_mj.mj.analysis import grip_torque, tyre_friction
from ddmr_mj.mj.batch import _CONTROL, RolloutPlant
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.mj.pose import position_and_heading
from ddmr_mj.mj.settings import ModelSettings
from ddmr_mj.studies.feasible import feasible_reference, traction_limits
from ddmr_mj.studies.robots import robot_settings, torque_limits


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    steps: int = 2000  # closed-loop steps of each timed run
    batch: int = 256  # robots of the closed-loop MuJoCo batch
    analytic_batch: int = 1024  # robots of the analytic batch
    sweep_seeds: int = 25  # the sweep: 25 seeds x 2 starts x 2 laws x 2 plants = 200 runs
    rollout_sweep_seeds: int = (
        250  # each sweep over rollout: 250 seeds x 2 starts x 2 laws = 10^3 runs, 10^7 robot-steps
    )
    sweep_duration: float = 10.0  # [s] of each sweep run
    rounds: int = 5  # rounds of every measurement; figures and ratios are medians over them
    sweep_rounds: int = 3  # rounds of the sweep-over-rollout figures (each: both cascades' MuJoCo sweeps)


RATIOS = {
    "closed_loop_over_raw": ("closed_loop_step_us", "raw_step_us"),
    "feasible_over_raw": ("feasible_step_us", "raw_step_us"),
    "batch_over_rollout": ("batch_step_us", "rollout_step_us"),
    "stepwise_over_row_controller": ("stepwise_controller_step_us", "row_controller_step_us"),
}


def _starts(batch: int) -> np.ndarray:
    """``batch`` starts cycling through the paper's two."""
    paper = np.array([tuple(s) + (0.0, 0.0) for s in PAPER_STARTS])
    return paper[np.arange(batch) % len(paper)]


def _disturbance(steps: int, batch: int, timestep: float) -> np.ndarray:
    time = np.arange(steps) * timestep
    gaussian, rho = disturbance_samples(
        dataclasses.replace(DisturbanceConfig(), start=0.0), time, np.random.default_rng(0)
    )
    return np.repeat((gaussian + rho)[:, None, :], batch, axis=1)


def raw_step_us(robot, steps: int) -> float:
    """A plain ``mj_step`` loop on one MjData, the robot driving on the floor."""
    plant = MujocoPlant(robot)
    plant.reset(np.zeros(3), [20.0, 10.0])
    data = plant.datas[0]
    begin = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(robot.model, data)
    return (time.perf_counter() - begin) / steps * 1e6


def rollout_step_us(robot, batch: int, steps: int, nthread: int) -> float:
    """Open-loop ``mujoco.rollout`` of ``batch`` robots for ``steps`` steps on ``nthread`` threads, per robot-step."""
    plant = RolloutPlant(robot, batch_size=batch, nthread=nthread)  # its cold model and initial states
    plant.reset(_starts(batch)[:, :3])
    model = plant.model
    control = np.zeros((batch, steps, model.nu))
    datas = [mujoco.MjData(model) for _ in range(max(nthread, 1))]
    with rollout.Rollout(nthread=nthread) as pool:
        pool.rollout(model, datas, plant._state, control[:, :10])  # warm-up
        begin = time.perf_counter()
        pool.rollout(model, datas, plant._state, control)
        elapsed = time.perf_counter() - begin
    plant.close()
    return elapsed / (batch * steps) * 1e6


def _closed_loop(plant, params, steps: int, *, full_traces: bool) -> float:
    reference = sample_reference("circle", duration=(steps - 1) * plant.timestep, timestep=plant.timestep)
    starts = _starts(plant.batch_size)
    disturbance = _disturbance(steps, plant.batch_size, plant.timestep)
    cascade = Cascade.from_names(params, period=plant.timestep)
    record = simulate if full_traces else summarize
    begin = time.perf_counter()
    record(plant, cascade, reference, starts, disturbance)
    return (time.perf_counter() - begin) / (steps * plant.batch_size) * 1e6


def feasible_robot() -> tuple:
    """(the robot with its motors limited as the circle experiment's ``motor`` setting, its
    :class:`~ddmr_mj.core.feasible.TractionLimits`)."""
    config = ExperimentConfig()
    robot = load_robot()
    grip = grip_torque(robot)
    limit = torque_limits(config, robot, grip)["motor"]
    limited = load_robot(settings=dataclasses.replace(robot_settings(config), torque_limit=limit))
    return limited, traction_limits(limited, limit, grip, tyre_friction(robot))


def feasible_step_us(robot, limits, steps: int) -> tuple[float, float]:
    """(per step [us], the planned join [ms]) of one closed-loop MuJoCo run of the feasible GFTSMC
    cascade on the default circle from the paper's first start, full traces. The governor plans its
    join once a run (a coarse simulation of up to 48 candidate joins over 20 s): it is timed on its
    own, just before the run, and the per-step figure is the run's time less it."""
    config = ExperimentConfig()
    _, function, reference = feasible_reference(config.reference, limits, (steps - 1) * robot.timestep, robot.timestep)
    cascade = FEASIBLE_LAWS["gftsmc"](robot.params, limits, function, robot.timestep)
    disturbance = _disturbance(steps, 1, robot.timestep)
    start = _starts(1)
    begin = time.perf_counter()
    cascade.governor.start(start[:, :3], start[:, 3:])  # what the run's first step does (a start at rest)
    join = time.perf_counter() - begin
    begin = time.perf_counter()
    simulate(MujocoPlant(robot), cascade, reference, start, disturbance, torque_limit=limits.motor_torque)
    return (time.perf_counter() - begin - join) / steps * 1e6, join * 1e3


@kernels.kernel
def _kanayama_step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    """Kanayama's law with a P torque on the wheel-speed error: the controller of yours the bench runs."""
    cos, sin = math.cos(theta), math.sin(theta)
    x_e, y_e, theta_e = cos * (x_d - x) + sin * (y_d - y), -sin * (x_d - x) + cos * (y_d - y), theta_d - theta
    v = v_d * math.cos(theta_e) + gains[0] * x_e
    omega = omega_d + v_d * (gains[1] * y_e + gains[2] * math.sin(theta_e))
    gain, radius, half_track = gains[5], gains[3], gains[4]
    return gain * ((v + half_track * omega) / radius - right), gain * ((v - half_track * omega) / radius - left)


class _StepByStep:
    """A controller behind a wrapper, which the harness can only call a step at a time."""

    def __init__(self, controller):
        self.controller = controller

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, obs):
        return self.controller(obs)


def row_controller_step_us(robot, steps: int, *, stepwise: bool) -> float:
    """One closed-loop MuJoCo run of a controller of yours written as a :class:`RowController`
    (Kanayama's law), per step, full traces: on the compiled loop, or (``stepwise``) called a step
    at a time as any controller of yours that does not opt in is."""
    p = robot.params
    controller = RowController(_kanayama_step, [1.0, 10.0, 3.0, p.wheel_radius, p.half_track, 2.0])
    controller.compile_from = 0  # the compiled loop for the bench's short runs too
    reference = sample_reference("circle", duration=(steps - 1) * robot.timestep, timestep=robot.timestep)
    disturbance = _disturbance(steps, 1, robot.timestep)
    begin = time.perf_counter()
    simulate(MujocoPlant(robot), _StepByStep(controller) if stepwise else controller, reference, _starts(1),
             disturbance, torque_limit=1.0)  # fmt: skip
    return (time.perf_counter() - begin) / steps * 1e6


def bench(config: BenchConfig = BenchConfig()) -> dict:
    """Every figure of ``python -m experiments.bench`` (see its docstring)."""
    threads = os.cpu_count() or 1
    warm = load_robot()
    cold = load_robot(settings=ModelSettings(warmstart=False, contact_sensors=True))
    params, steps = warm.params, config.steps
    result = {"cpu_count": threads, "mujoco": mujoco.__version__, "steps": steps, "rounds": config.rounds}
    raw_step_us(warm, 200)
    _closed_loop(MujocoPlant(warm), params, 200, full_traces=True)
    batch = RolloutPlant(cold, batch_size=config.batch, nthread=threads)
    _closed_loop(batch, params, 50, full_traces=False)
    analytic = AnalyticPlant(params, timestep=warm.timestep, batch_size=config.analytic_batch)
    limited, limits = feasible_robot()
    feasible_step_us(limited, limits, 200)
    row_controller_step_us(warm, 200, stepwise=False), row_controller_step_us(warm, 200, stepwise=True)
    # The machine's speed drifts (a shared host, by up to 50 % over minutes): each round takes every
    # figure once, the two of a ratio close together; a ratio is the median of its rounds' ratios.
    figures: dict[str, list[float]] = {}
    for _ in range(config.rounds):
        for names, measure in (
            (("raw_step_us",), lambda: raw_step_us(warm, 5 * steps)),
            (("closed_loop_step_us",), lambda: _closed_loop(MujocoPlant(warm), params, steps, full_traces=True)),
            (("feasible_step_us", "feasible_join_ms"), lambda: feasible_step_us(limited, limits, steps)),
            (("row_controller_step_us",), lambda: row_controller_step_us(warm, steps, stepwise=False)),
            (("stepwise_controller_step_us",), lambda: row_controller_step_us(warm, steps, stepwise=True)),
            (("rollout_step_us",), lambda: rollout_step_us(cold, config.batch, steps, threads)),
            (("batch_step_us",), lambda: _closed_loop(batch, params, steps, full_traces=False)),
            (("analytic_step_us",), lambda: _closed_loop(analytic, params, steps // 4, full_traces=False)),
        ):
            values = measure()
            for name, value in zip(names, values if len(names) > 1 else (values,)):
                figures.setdefault(name, []).append(value)
    batch.close()
    result.update({name: float(np.median(values)) for name, values in figures.items()})
    for ratio, (top, bottom) in RATIOS.items():
        result[ratio] = float(np.median(np.divide(figures[top], figures[bottom])))
        result[ratio + "_rounds"] = [round(v, 3) for v in np.divide(figures[top], figures[bottom])]
    return result


def sweep_config(
    config: BenchConfig, cascade: str = "paper", plants: tuple[str, ...] = PLANTS, seeds: int | None = None
) -> SweepConfig:
    """The sweep ``sweep_runs_per_s`` times: the paper cascade under the motor limit (as printed,
    unlimited, the MuJoCo robot diverges within seconds, which would flatter the figure) over
    ``sweep_seeds`` seeds, both laws, both plants, from the paper's starts; or ``cascade`` on
    ``plants`` over ``seeds`` seeds (the sweep-over-rollout figures: each cascade on the MuJoCo robot
    alone), its runs ``sweep_duration`` long."""
    return SweepConfig(
        seeds=config.sweep_seeds if seeds is None else seeds,
        cascades=(cascade,),
        paper_torque="motor",
        duration=config.sweep_duration,
        plants=plants,
        feasible=dataclasses.replace(SweepConfig().feasible, duration=config.sweep_duration),
    )


def sweep_robot_steps(config: SweepConfig, runs: int) -> int:
    """Robot-steps of ``runs`` runs of a one-cascade sweep ``config`` (each as long as its cascade's duration)."""
    duration = config.feasible.duration if config.cascades == ("feasible",) else config.duration
    return runs * sample_count(duration, load_robot(config.robot.model, wheels=config.robot.wheels).timestep)


@dataclasses.dataclass(frozen=True)
class SweepReplay:
    """What makes open-loop ``mujoco.rollout`` repeat sampled runs of a sweep, robot-step for
    robot-step: each run's cold model, its start state and, at every step, the torque its closed loop
    applied and its disturbance (:func:`sweep_replay`)."""

    models: list  # one cold MjModel per run
    states: np.ndarray  # (runs, nstate): the start states, mjSTATE_FULLPHYSICS
    control: np.ndarray  # (runs, steps, nu + nv): ctrl and qfrc_applied of each step


def sweep_replay(config: BenchConfig, cascade: str, batch_size: int, per_task: int = 8) -> SweepReplay:
    """The replay of the first ``per_task`` runs of each batch of the sweep-over-rollout sweep of
    ``cascade`` (its batches of ``batch_size`` runs; at 128, 64 runs of its 1000), their closed loops
    run once here with traces. Raises where the replay does not end where the closed loop did."""
    from ddmr_mj.core.sweep_plan import batch_tasks, plan_runs
    from ddmr_mj.studies.sweep import batch_inputs

    sweep = sweep_config(config, cascade, plants=("mujoco",), seeds=config.rollout_sweep_seeds)
    models, states, controls = [], [], []
    for task in batch_tasks(sweep, plan_runs(sweep), batch_size):
        _, setup, plant, starts, disturbance = batch_inputs(sweep, task.runs[:per_task], nthread=os.cpu_count() or 1)
        try:
            traces = summarize(plant, setup.make_cascade(), setup.reference, starts, disturbance,
                               torque_limit=setup.torque_limit, record_traces=True).traces  # fmt: skip
        finally:
            plant.close()
        control = np.zeros((plant.batch_size, len(traces.time) - 1, plant.model.nu + plant.model.nv))
        control[:, :, plant._ctrl_columns] = traces.torque[:-1].transpose(1, 0, 2) * plant._signs / plant._gears
        control[:, :, plant._force_columns] = disturbance[:-1].transpose(1, 0, 2) * plant._signs
        if not np.all(np.isfinite(control)):
            raise DdmrError(f"a {cascade} run to replay diverged: its robot-steps are not the sweep's")
        replay = SweepReplay(plant.models, plant._initial.copy(), control)
        last = _replayed(replay, 1)[:, -1]
        position, _ = position_and_heading(plant.robot, last[:, 1 : 1 + plant.model.nq])
        if not np.array_equal(position, traces.pose[-1, :, :2]):
            raise DdmrError(f"the open-loop replay of the {cascade} runs does not end where their closed loops did")
        models += replay.models
        states.append(replay.states)
        controls.append(replay.control)
    return SweepReplay(models, np.concatenate(states), np.concatenate(controls))


def _replayed(replay: SweepReplay, nthread: int) -> np.ndarray:
    """The states (runs, steps, nstate) of ``replay`` rolled out on ``nthread`` threads."""
    with rollout.Rollout(nthread=nthread) as pool:
        states, _ = pool.rollout(replay.models, [mujoco.MjData(replay.models[0]) for _ in range(max(nthread, 1))],
                                 replay.states, replay.control, control_spec=_CONTROL)  # fmt: skip
    return states


def replay_step_us(replay: SweepReplay, nthread: int) -> float:
    """Open-loop ``mujoco.rollout`` of ``replay`` on ``nthread`` threads, per robot-step [us]."""
    _replayed(SweepReplay(replay.models, replay.states, replay.control[:, :10]), nthread)  # warm-up
    begin = time.perf_counter()
    _replayed(replay, nthread)
    return (time.perf_counter() - begin) / replay.control.shape[0] / replay.control.shape[1] * 1e6
