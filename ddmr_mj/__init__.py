"""ddmr_mj: the cascaded terminal sliding mode controller of Bosera et al. on a MuJoCo robot and its Lagrange model.

A closed-loop run of any robot::

    import ddmr_mj as dd

    robot = dd.load_robot()  # the paper's robot; or a path, or "pioneer3dx", "turtlebot3_burger"
    plant = dd.MujocoPlant(robot)  # or dd.AnalyticPlant(robot.params, timestep=robot.timestep)
    cascade = dd.Cascade.from_names(robot.params, outer="paper", inner="gftsmc", period=plant.timestep)
    traces = dd.simulate(plant, cascade, dd.sample_reference("circle", duration=10.0, timestep=plant.timestep))

Names are imported on first use, so that ``import ddmr_mj`` does not import ``mujoco`` before a
program has chosen its GL backend (``MUJOCO_GL``). The layers: :mod:`ddmr_mj.core` (pure NumPy
models, laws and loop), :mod:`ddmr_mj.mj` (everything that touches MuJoCo),
:mod:`ddmr_mj.studies` (experiments as functions) and :mod:`ddmr_mj.reports` (files and figures).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "DdmrError": "ddmr_mj.core.errors",
    "RobotParams": "ddmr_mj.core.params",
    "paper_table1": "ddmr_mj.core.params",
    "AnalyticPlant": "ddmr_mj.core.analytic",
    "WheelJointTerms": "ddmr_mj.core.joint_terms",
    "DCMotor": "ddmr_mj.core.motor",
    "Cascade": "ddmr_mj.core.controllers",
    "OUTER_LAWS": "ddmr_mj.core.controllers",
    "INNER_LAWS": "ddmr_mj.core.controllers",
    "OuterLawConfig": "ddmr_mj.core.outer",
    "InnerLawConfig": "ddmr_mj.core.inner",
    "REFERENCES": "ddmr_mj.core.references",
    "sample_reference": "ddmr_mj.core.references",
    "DisturbanceConfig": "ddmr_mj.core.disturbance",
    "disturbance_samples": "ddmr_mj.core.disturbance",
    "simulate": "ddmr_mj.core.closed_loop",
    "DigitalDrive": "ddmr_mj.core.digital",
    "SensorSpec": "ddmr_mj.core.sensing",
    "Traces": "ddmr_mj.core.traces",
    "indices": "ddmr_mj.core.metrics",
    "ExperimentConfig": "ddmr_mj.core.config",
    "load_robot": "ddmr_mj.mj.loading",
    "shipped_robots": "ddmr_mj.mj.loading",
    "ModelSettings": "ddmr_mj.mj.settings",
    "MujocoPlant": "ddmr_mj.mj.plant",
    "RobotModel": "ddmr_mj.mj.robot",
    # the controller contract: what a controller of yours is given and returns
    "Controller": "ddmr_mj.core.contract",
    "ControllerFactory": "ddmr_mj.core.contract",
    "ControlledRobot": "ddmr_mj.core.contract",
    "ControlStep": "ddmr_mj.core.contract",
    "InnerLaw": "ddmr_mj.core.contract",
    "Observation": "ddmr_mj.core.contract",
    "OuterLaw": "ddmr_mj.core.contract",
    "RobotLimits": "ddmr_mj.core.contract",
    "RowController": "ddmr_mj.core.row_controller",
    "OuterCommand": "ddmr_mj.core.outer",
    "posture_error": "ddmr_mj.core.outer",
    "ReferenceSamples": "ddmr_mj.core.references",
    "make_controller": "ddmr_mj.core.plugins",
    "controlled_robot": "ddmr_mj.mj.analysis",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'ddmr_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
