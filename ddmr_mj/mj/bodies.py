"""A robot's bodies as MuJoCo compiles them: its kinematic tree, composite inertias, and a resolved wheel.

Plain functions of an ``MjModel`` (and an ``MjData`` in a pose), shared by the robot's loader
(:mod:`ddmr_mj.mj.robot`), the parameter extraction (:mod:`ddmr_mj.mj.extraction`) and the
contact analysis, none of which needs another's objects for them.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class Wheel:
    """One resolved driven wheel."""

    joint_name: str
    joint_id: int
    body_id: int
    dof: int
    actuator_id: int
    sign: float  # +1 when positive joint rotation drives the robot forward
    collision_geoms: tuple[int, ...]
    radius: float  # [m]


def ancestors(model: mujoco.MjModel, body_id: int) -> list[int]:
    """``body_id`` and the bodies above it, up to (not including) the world body."""
    chain = []
    while body_id != 0:
        chain.append(body_id)
        body_id = int(model.body_parentid[body_id])
    return chain


def subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """``root`` and every body below it."""
    return [b for b in range(model.nbody) if root in ancestors(model, b)]


def composite(model, data, bodies):
    """Mass [kg], COM (world) [m] and inertia about the COM (world axes) [kg m^2] of ``bodies``."""
    mass = sum(model.body_mass[b] for b in bodies)
    if mass <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        rotation = data.ximat[b].reshape(3, 3)
        offset = data.xipos[b] - com
        inertia += rotation @ np.diag(model.body_inertia[b]) @ rotation.T
        inertia += model.body_mass[b] * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return float(mass), com, inertia
