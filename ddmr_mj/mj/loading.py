"""Find, check and compile an MJCF differential-drive robot: :func:`load_robot`.

The shipped robots live in the repository's ``models/`` (Menagerie layout: one folder per robot
with ``scene.xml``) and travel with the package as data, so ``load_robot("pioneer3dx")`` works
after a plain ``pip install``. Any other MJCF file is loaded by path, adapted to the form the
project drives (:mod:`ddmr_mj.mj.adapter`: wheel-torque motors, a floor, contact priorities) and
checked (:class:`~ddmr_mj.mj.robot.RobotModel`); every refusal is one line naming the problem.
"""

from __future__ import annotations

import importlib.resources
import os
import pathlib
import xml.etree.ElementTree as ElementTree

import mujoco
import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj import adapter
from ddmr_mj.mj.robot import RobotModel
from ddmr_mj.mj.settings import ModelSettings, apply_settings, raise_contact_priority

DEFAULT_ROBOT = "ddmr"
DEFAULT_WHEELS = ("right_wheel", "left_wheel")


def models_dir() -> pathlib.Path:
    """The folder of the shipped robots: package data when installed, ``models/`` in a checkout."""
    installed = pathlib.Path(str(importlib.resources.files("ddmr_mj") / "models"))
    if installed.is_dir():
        return installed
    return pathlib.Path(__file__).resolve().parents[2] / "models"


def shipped_robots() -> dict[str, pathlib.Path]:
    """Name -> scene file of every robot in :func:`models_dir`."""
    return {scene.parent.name: scene for scene in sorted(models_dir().glob("*/scene.xml"))}


def resolve_model(model: str | os.PathLike) -> pathlib.Path:
    """The MJCF file that ``model`` names: a path to a file, or the folder name of a shipped robot."""
    path = pathlib.Path(model)
    if path.is_file():
        return path
    robots = shipped_robots()
    if str(model) in robots:
        return robots[str(model)]
    raise DdmrError(f"MJCF file not found: {model} (shipped robots: {', '.join(robots)})")


def load_robot(
    model: str | os.PathLike = DEFAULT_ROBOT,
    *,
    wheels: tuple[str, str] = DEFAULT_WHEELS,
    settings: ModelSettings | None = None,
) -> RobotModel:
    """Compile the MJCF robot ``model`` (a scene or a bare robot file, or a shipped robot's name).

    Args:
        model: MJCF file, or the name of a robot in ``models/`` (``ddmr``, the paper's, by default).
        wheels: names of the (right, left) wheel hinge joints.
        settings: physics overrides, applied through ``mujoco.MjSpec`` before compiling.

    Raises:
        DdmrError: the file is missing or not MJCF, or the robot is not a differential drive with
            the named wheels and their torque actuators.
    """
    path = resolve_model(model)
    _check_is_mjcf(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as error:  # MuJoCo raises ValueError with the parser's message
        raise DdmrError(f"{path} does not compile: {_one_line(error)}") from None
    _refuse_negative_inertials(spec, path)
    try:
        original = spec.compile()
    except Exception as error:
        raise DdmrError(f"{path} does not compile: {_one_line(error)}") from None
    changes = adapter.add_floor_if_missing(spec, original) + adapter.adapt_drive(spec, original, wheels)
    changes += raise_contact_priority(spec, wheels)
    if settings is not None:
        apply_settings(spec, settings, wheels)
    try:
        compiled = spec.compile()
    except Exception as error:
        raise DdmrError(f"{path} does not compile after adaptation: {_one_line(error)}") from None
    return RobotModel(compiled, path, wheels, changes=tuple(changes))


def _refuse_negative_inertials(spec: mujoco.MjSpec, path: pathlib.Path) -> None:
    """Refuse an ``<inertial>`` with a negative mass or moment: MuJoCo compiles it as zero where the body
    has no joint of its own (a payload, a hub), so the robot would run with a mass the file does not give."""
    for body in spec.bodies[1:]:
        if not body.explicitinertial:
            continue
        name = repr(body.name) if body.name else f"(unnamed, in {body.parent.name or 'an unnamed body'!r})"
        if body.mass < 0:
            raise DdmrError(f"{path}: body {name} has a negative mass ({body.mass:g} kg)")
        if np.any(np.asarray(body.inertia) < 0):
            moments = " ".join(f"{m:g}" for m in body.inertia)
            raise DdmrError(f"{path}: body {name} has a negative inertia ({moments} kg m^2)")


def _check_is_mjcf(path: pathlib.Path) -> None:
    if path.stat().st_size == 0:
        raise DdmrError(f"{path} is not MJCF: the file is empty")
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise DdmrError(f"{path} is not MJCF: malformed XML ({error})") from None
    if root.tag != "mujoco":
        raise DdmrError(f"{path} is not MJCF: its root element is <{root.tag}>, not <mujoco>")


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())
