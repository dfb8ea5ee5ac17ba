"""Controllers from outside the package: ``MODULE:FACTORY`` specs and the ``ddmr_mj.controllers`` entry points.

A spec names a factory (:class:`~ddmr_mj.core.contract.ControllerFactory`): ``my_controller:make``
imports ``my_controller`` (anywhere on ``sys.path``) and takes its ``make``; a bare name is looked
up among the installed packages' entry points of the group :data:`ENTRY_POINT_GROUP`::

    # the plugin package's pyproject.toml
    [project.entry-points."ddmr_mj.controllers"]
    dfl = "ddmr_mj_dfl:make"

Every problem is one :class:`~ddmr_mj.core.errors.DdmrError` line naming the spec. A spec is
text, so a process-pool or Dask worker loads it again on its side.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect

import numpy as np

from ddmr_mj.core.contract import ControlledRobot, Observation, control_step
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plant import BAD_TORQUE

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


def make_controller(spec: str, robot: ControlledRobot, period: float):
    """The controller of ``spec`` for ``robot`` at ``period`` [s], checked by a dry call.

    The dry call is one step of one robot at rest at the origin, on a reference passing through it
    at 1 m/s, then ``reset()`` again: a controller without ``reset``, one that raises, or one whose
    torque is not a finite (B, 2) array is refused before any run starts. A worker process makes
    its own from the spec, so a controller is never pickled.

    Raises:
        DdmrError: one line naming the spec and what is wrong.
    """
    factory = load_factory(spec)
    try:
        controller = factory(robot, period)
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
        raise DdmrError(f"{who} raised {type(error).__name__} at t = {obs.time:g} s: {error}") from None
    if not np.all(np.isfinite(step.torque)):
        raise DdmrError(f"{who} returned a torque that is not finite at t = {obs.time:g} s")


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
                self.failure = f"the controller raised {type(error).__name__} at t = {obs.time:g} s: {error}"
        return np.full((len(obs.pose), 2), np.nan)

    def explain(self, traces) -> None:
        """Name the exception as the reason of each robot it stopped (``traces`` of the run)."""
        if self.failure is not None:  # the robots stopped by its NaN torque, not those diverged before
            reasons = traces.diverged_reason
            traces.diverged_reason = tuple(self.failure if reason == BAD_TORQUE else reason for reason in reasons)
