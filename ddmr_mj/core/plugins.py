"""Controllers from outside the package: ``MODULE:FACTORY`` specs and the ``ddmr_mj.controllers`` entry points.

A spec names a factory (:class:`~ddmr_mj.core.contract.ControllerFactory`): ``my_controller:make``
imports ``my_controller`` (anywhere on ``sys.path``) and takes its ``make``; a bare name is looked
up among the installed packages' entry points of the group :data:`ENTRY_POINT_GROUP`::

    # the plugin package's pyproject.toml
    [project.entry-points."ddmr_mj.controllers"]
    dfl = "ddmr_mj_dfl:make"

Every problem is one :class:`~ddmr_mj.core.errors.DdmrError` line naming the spec. A spec is
text, so a process-pool or Dask worker loads it again on its side.

A factory that takes a keyword ``settings`` annotated with a dataclass declares its settings::

    def make(robot, period, settings: Settings | None = None): ...

Each run's values for them are text from the command line or ``config.json``
(``--controller-set SPEC.FIELD=VALUE``): :func:`controller_settings` reads them into that
dataclass, field by field as the configuration's own fields are read (a value of the wrong type is
one line naming the setting), and :func:`make_controller` hands the factory the result.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import inspect
import types
import typing

import numpy as np

from ddmr_mj.core.contract import ControlledRobot, Observation, control_step
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plant import BAD_TORQUE
from ddmr_mj.core.schema import coerce, setting

ENTRY_POINT_GROUP = "ddmr_mj.controllers"


def installed_controllers() -> dict[str, str]:
    """{name: "module:attribute"} of every installed entry point of :data:`ENTRY_POINT_GROUP`."""
    return {point.name: point.value for point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def load_attribute(spec: str, who: str, what: str = "NAME", example: str = "my_module:name"):
    """The object ``MODULE:ATTRIBUTE`` names (``ATTRIBUTE`` may be dotted), imported now.

    Raises:
        DdmrError: one line starting with ``who``: a malformed spec, a module that does not import
            (whatever it raised), or no such attribute.
    """
    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise DdmrError(f"{who}: write MODULE:{what}, e.g. {example}")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # any error inside the plugin's module is the plugin's
        raise DdmrError(f"{who}: importing {module_name!r} failed: {type(error).__name__}: {error}") from None
    found = module
    for part in attribute.split("."):
        if not hasattr(found, part):
            raise DdmrError(f"{who}: module {module_name!r} has no attribute {attribute!r}")
        found = getattr(found, part)
    return found


def load_factory(spec: str):
    """The factory that ``spec`` (``MODULE:FACTORY`` or an installed name) names.

    Raises:
        DdmrError: the spec is malformed, its module does not import, it has no such attribute,
            or the attribute is not a callable of two arguments ``(robot, period)``.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise DdmrError(f"controller {spec!r}: write MODULE:FACTORY or the name of an installed controller")
    target = spec
    if ":" not in spec:
        installed = installed_controllers()
        if spec not in installed:
            names = ", ".join(sorted(installed)) or "none installed"
            raise DdmrError(
                f"controller {spec!r}: not MODULE:FACTORY and not an installed controller "
                f"(entry points {ENTRY_POINT_GROUP}: {names})"
            )
        target = installed[spec]
    factory = load_attribute(target, f"controller {spec!r}", "FACTORY", "my_controller:make")
    attribute = target.partition(":")[2]
    if not callable(factory):
        raise DdmrError(f"controller {spec!r}: {attribute!r} is not callable; it must be a factory make(robot, period)")
    try:
        inspect.signature(factory).bind(None, 1.0)
    except TypeError:
        raise DdmrError(
            f"controller {spec!r}: {attribute!r} must take (robot, period), it takes {_signature(factory)}"
        ) from None
    except ValueError:  # a builtin without a signature: the call will tell
        pass
    return factory


def settings_class(spec: str, factory) -> type | None:
    """The dataclass the factory's keyword ``settings`` is annotated with, or None if it takes none."""
    try:
        parameter = inspect.signature(factory).parameters.get("settings")
    except (TypeError, ValueError):
        return None
    if parameter is None:
        return None
    try:
        hint = typing.get_type_hints(_annotated(factory)).get("settings")
    except Exception as error:  # an annotation that does not resolve is the plugin's
        raise DdmrError(f"controller {spec!r}: its settings annotation does not resolve: {error}") from None
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        hint = next((a for a in typing.get_args(hint) if a is not type(None)), None)
    if not (isinstance(hint, type) and dataclasses.is_dataclass(hint)):
        raise DdmrError(f"controller {spec!r}: its keyword settings must be annotated with a dataclass, got {hint!r}")
    return hint


def _annotated(factory):
    """The function whose annotations a factory's parameters carry: a class's ``__init__``, a
    partial's function, a callable object's ``__call__``, or the factory itself."""
    if isinstance(factory, type):
        return factory.__init__
    if isinstance(factory, functools.partial):
        return _annotated(factory.func)
    if not inspect.isroutine(factory):
        return type(factory).__call__
    return factory


def controller_settings(spec: str, values: dict[str, object]):
    """``values`` ({field: value or its text}) read into the settings dataclass of ``spec``'s factory;
    None where none are given (the factory keeps its defaults).

    Raises:
        DdmrError: one line: the factory takes no settings, a field it does not have, a value of
            the wrong type, or one the dataclass's own checks refuse.
    """
    if not values:
        return None
    kind = settings_class(spec, load_factory(spec))
    if kind is None:
        raise DdmrError(
            f"controller {spec!r} takes no settings (its factory has no keyword settings), got {', '.join(values)}"
        )
    fields = {field.name: field for field in dataclasses.fields(kind)}
    unknown = [name for name in values if name not in fields]
    if unknown:
        raise DdmrError(f"controller {spec!r} has no setting {unknown[0]!r}; {kind.__name__} has {', '.join(fields)}")
    try:
        hints = typing.get_type_hints(kind)
        parsed = {name: coerce(hints[name], value, f"setting {name}") for name, value in values.items()}
    except DdmrError as error:
        raise DdmrError(f"controller {spec!r}: {error}") from None
    except Exception as error:  # an annotation that does not resolve, or a type no setting can take
        raise DdmrError(f"controller {spec!r}: its settings cannot be read: {type(error).__name__}: {error}") from None
    try:
        return kind(**parsed)
    except Exception as error:  # the dataclass's own checks
        raise DdmrError(
            f"controller {spec!r}: its settings refused {parsed}: {type(error).__name__}: {error}"
        ) from None


def settings_by_controller(entries: tuple[str, ...], controllers: tuple[str, ...]) -> dict[str, dict[str, str]]:
    """{spec: {field: value text}} of ``--controller-set`` entries ``SPEC.FIELD=VALUE``, each checked
    against its controller's settings (:func:`controller_settings`), so a bad one is refused before any run.

    ``SPEC`` is one of ``controllers`` (the longest that fits, so a spec's own dots are no trouble).
    """
    found: dict[str, dict[str, str]] = {}
    for entry in entries:
        target, equals, value = entry.partition("=")
        owner = max((spec for spec in controllers if target.startswith(spec + ".")), key=len, default=None)
        if not equals or owner is None or not target[len(owner) + 1 :]:
            given = ", ".join(controllers) or "none"
            raise DdmrError(
                f"--controller-set {entry!r}: write SPEC.FIELD=VALUE for a controller given with --controller ({given})"
            )
        field = target[len(owner) + 1 :]
        if field in found.setdefault(owner, {}):
            raise DdmrError(f"--controller-set: {owner}.{field} is set twice")
        found[owner][field] = value
    for spec, values in found.items():
        controller_settings(spec, values)
    return found


def controller_settings_field():
    """The ``--controller-set`` field of a configuration that runs controllers of yours (each entry
    SPEC.FIELD=VALUE, read by :func:`settings_by_controller`)."""
    return setting(
        (),
        "a setting of a controller of yours, SPEC.FIELD=VALUE (its factory's settings dataclass; repeat for several)",
        flag="--controller-set",
        repeat=True,
    )


def make_controller(spec: str, robot: ControlledRobot, period: float, settings: dict[str, object] | None = None):
    """The controller of ``spec`` for ``robot`` at ``period`` [s], checked by a dry call;
    ``settings`` ({field: value}) are its factory's (:func:`controller_settings`).

    The dry call is one step of one robot at rest at the origin, on a reference passing through it
    at 1 m/s, then ``reset()`` again: a controller without ``reset``, one that raises, or one whose
    torque is not a finite (B, 2) array is refused before any run starts. A worker process makes
    its own from the spec, so a controller is never pickled.

    Raises:
        DdmrError: one line naming the spec and what is wrong.
    """
    factory = load_factory(spec)
    chosen = controller_settings(spec, settings or {})
    try:
        controller = factory(robot, period) if chosen is None else factory(robot, period, settings=chosen)
    except DdmrError as error:
        raise DdmrError(f"controller {spec!r}: {error}") from None
    except Exception as error:
        raise DdmrError(f"controller {spec!r}: its factory raised {type(error).__name__}: {error}") from None
    for method in ("reset", "__call__"):
        if not callable(getattr(controller, method, None)):
            raise DdmrError(
                f"controller {spec!r}: what the factory returned ({type(controller).__name__}) has no {method}()"
            )
    dry_run(spec, controller, first_observation(period))
    return controller


def first_observation(period: float) -> Observation:
    """One robot at rest at the origin, heading along x, on a reference passing through it at 1 m/s."""
    pose, speeds = np.zeros((1, 3)), np.zeros((1, 2))
    reference_velocity = np.array([[1.0, 0.0]])
    return Observation(0.0, pose, speeds, pose.copy(), reference_velocity, speeds.copy(), float(period))


def dry_run(spec: str, controller, obs: Observation) -> None:
    """One call of ``controller`` on ``obs``, checked: a (B, 2) finite torque; ``reset()`` before and after."""
    who = f"controller {spec!r}"
    try:
        controller.reset()
        step = control_step(controller(obs), obs, who)
        controller.reset()
    except DdmrError:
        raise
    except Exception as error:
        raise DdmrError(f"{who} raised {type(error).__name__} at t = {obs.time:g} s: {one_line(error)}") from None
    if not np.all(np.isfinite(step.torque)):
        raise DdmrError(f"{who} returned a torque that is not finite at t = {obs.time:g} s")


def one_line(error: BaseException, most: int = 400) -> str:
    """``error``'s message on one line (a compiled step's Numba typing error spans many), at most
    ``most`` characters."""
    text = " ".join(str(error).split())
    return text if len(text) <= most else text[: most - 3] + "..."


def _signature(factory) -> str:
    try:
        return str(inspect.signature(factory))
    except (TypeError, ValueError):
        return "an unknown signature"


class GuardedController:
    """A controller of yours that may raise mid-run: the exception stops its robots, not the program.

    At the step it raises, the torque asked for becomes NaN (so the plant records every robot of
    the batch as diverged there) and :meth:`explain` then gives those robots the exception as
    their reason.
    """

    def __init__(self, controller):
        self.controller, self.failure = controller, None

    def reset(self) -> None:
        self.failure = None
        self.controller.reset()

    def __call__(self, obs: Observation):
        if self.failure is None:
            try:
                return self.controller(obs)
            except Exception as error:
                self.failure = f"the controller raised {type(error).__name__} at t = {obs.time:g} s: {one_line(error)}"
        return np.full((len(obs.pose), 2), np.nan)

    def explain(self, traces) -> None:
        """Name the exception as the reason of each robot it stopped (``traces`` of the run)."""
        if self.failure is not None:  # the robots stopped by its NaN torque, not those diverged before
            reasons = traces.diverged_reason
            traces.diverged_reason = tuple(self.failure if reason == BAD_TORQUE else reason for reason in reasons)
