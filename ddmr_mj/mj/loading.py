"""Find, check and compile an MJCF differential-drive robot: :func:`load_robot`.

The shipped robots live in the repository's ``models/`` (Menagerie layout: one folder per robot
with ``scene.xml``) and travel with the package as data, so ``load_robot("pioneer3dx")`` works
after a plain ``pip install``. Any other MJCF file is loaded by path, adapted to the form the
project drives (:mod:`ddmr_mj.mj.adapter`: wheel-torque motors, a floor, contact priorities) and
checked (:class:`~ddmr_mj.mj.robot.RobotModel`); every refusal is one line naming the problem.
"""

from __future__ import annotations

import copy
import functools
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
    root = _check_is_mjcf(path)
    wheels = tuple(wheels)
    try:
        hash(settings)
    except TypeError:  # a list among the settings: compiled afresh, not remembered
        compiled, changes = _compile(path, wheels, settings)
    else:
        compiled, changes = _compiled(path, _file_stamps(path, root), wheels, settings)
    return RobotModel(copy.copy(compiled), path, wheels, changes=changes)


@functools.lru_cache(maxsize=32)
def _compiled(path: pathlib.Path, stamps: tuple, wheels: tuple[str, str], settings: ModelSettings | None):
    """:func:`_compile`, remembered while the files it read keep their ``stamps`` (a compile takes
    ~45 ms; a study loads the same robot for each of its parts, the test suite ~400 times)."""
    return _compile(path, wheels, settings)


def _compile(path: pathlib.Path, wheels: tuple[str, str], settings: ModelSettings | None):
    """(the compiled, adapted ``mujoco.MjModel``, the changes the adaptation made) of the MJCF file ``path``."""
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
    return compiled, tuple(changes)


def _file_stamps(path: pathlib.Path, root: ElementTree.Element) -> tuple:
    """(file, modification time [ns], size [B]) of each file a compile of ``path`` reads: the MJCF
    file, every file it includes or attaches as a model (recursively), and every asset file any of
    them names (``file``, and a cube texture's ``fileright`` ... ``fileback``). MuJoCo resolves these
    against the main file's folder, an asset also against the compiler's asset folders, which any of
    the files may set (so every file is read before any asset is looked for)."""
    folder, documents, seen = path.parent, [(path, root)], {path}
    for _, element in documents:  # grows as includes are found
        for node in element.iter():
            name = node.get("file")
            included = folder / name if name and node.tag in ("include", "model") else None
            if included is None or included in seen or not included.is_file():
                continue
            seen.add(included)
            try:
                documents.append((included, ElementTree.parse(included).getroot()))
            except ElementTree.ParseError:
                documents.append((included, ElementTree.Element("mujoco")))  # MuJoCo will say what is wrong
    asset_folders = {""} | {
        compiler.get(key, "")
        for _, element in documents
        for compiler in element.iter("compiler")
        for key in ("assetdir", "meshdir", "texturedir")
    }
    stamps = [_stamp(source) for source, _ in documents]
    for _, element in documents:
        for node in element.iter():
            if node.tag in ("include", "model"):
                continue
            for key, name in node.attrib.items():
                if key.startswith("file") and name:
                    candidates = (folder / base / name for base in sorted(asset_folders))
                    stamps += [_stamp(candidate) for candidate in candidates if candidate.is_file()]
    return tuple(stamps)


def _stamp(path: pathlib.Path) -> tuple[str, int, int]:
    status = path.stat()
    return str(path.resolve()), status.st_mtime_ns, status.st_size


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


def _check_is_mjcf(path: pathlib.Path) -> ElementTree.Element:
    """The file's parsed XML root, refused unless it is MJCF."""
    if path.stat().st_size == 0:
        raise DdmrError(f"{path} is not MJCF: the file is empty")
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise DdmrError(f"{path} is not MJCF: malformed XML ({error})") from None
    if root.tag != "mujoco":
        raise DdmrError(f"{path} is not MJCF: its root element is <{root.tag}>, not <mujoco>")
    return root


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split())
