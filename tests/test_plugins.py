"""Controllers of yours through the sweep's --controller on every executor (a controller written
from the README alone runs on both plants from Python in tests/test_api.py); a broken one is one
error line before any run, or a failed row with its reason when it breaks mid-run."""

import pathlib
import textwrap

import pytest
from test_registry import ROOT  # the checkout's root
from test_sweep import _same  # row for row, value for value, NaN equal to NaN

from ddmr_mj.cli import run_main
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plugins import installed_controllers, load_factory

EXAMPLE = ROOT / "examples" / "ddmr-mj-dfl" / "src"
TINY_SWEEP = ["--seeds", "1", "--cascades", "feasible", "--inner", "gftsmc", "--feasible.duration", "0.3"]
TINY_SWEEP += ["--plants", "analytic,mujoco", "--no-progress"]

# A controller that holds its torque at zero but for what each case breaks; {body} is __call__'s.
TEMPLATE = """
import numpy as np

def make(robot, period):
    return Controller()

class Controller:
    steps = 0
    def reset(self):
        self.steps = 0
    def __call__(self, obs):
        self.steps += 1
{body}
"""
ZERO = "        return np.zeros((len(obs.pose), 2))"

# (case, module text, the fragment of the one error line)
BROKEN = [
    ("an import error inside the module", "import numpy as np\nfrom math import nothing_here\ndef make(robot, period): ...",
     "importing 'plugin' failed: ImportError"),
    ("an exception at import", "raise RuntimeError('no licence')\n", "importing 'plugin' failed: RuntimeError: no licence"),
    ("a missing factory", "def build(robot, period): ...\n", "module 'plugin' has no attribute 'make'"),
    ("a factory that is not callable", "make = 3\n", "'make' is not callable"),
    ("a factory with the wrong arity", "def make(robot): ...\n", "'make' must take (robot, period), it takes (robot)"),
    ("a factory that raises", "def make(robot, period):\n    raise ValueError('gain k must be > 0')\n",
     "its factory raised ValueError: gain k must be > 0"),
    ("a controller without reset", "class C:\n    def __call__(self, obs): ...\ndef make(robot, period):\n    return C()\n",
     "(C) has no reset()"),
    ("a torque of shape (2,)", TEMPLATE.format(body="        return np.zeros(2)"), "torque of shape (2,); it must be (1, 2)"),
    ("a torque of shape (B, 3)", TEMPLATE.format(body="        return np.zeros((len(obs.pose), 3))"),
     "torque of shape (1, 3); it must be (1, 2)"),
    ("a torque that is not numbers", TEMPLATE.format(body="        return 'full speed'"), "not a torque array"),
    ("NaN at t = 0", TEMPLATE.format(body="        return np.full((len(obs.pose), 2), np.nan)"),
     "returned a torque that is not finite at t = 0 s"),
    ("an exception at t = 0", TEMPLATE.format(body="        raise KeyError('gain')"), "raised KeyError at t = 0 s: 'gain'"),
    ("None returned", TEMPLATE.format(body="        return None"), "torque of shape (); it must be (1, 2)"),
]  # fmt: skip
SPECS = [  # (case, spec, fragment): specs that are wrong before any module is read
    ("no module", "no_such_plugin:make", "importing 'no_such_plugin' failed: ModuleNotFoundError"),
    ("no factory after the colon", "plugin:", "write MODULE:FACTORY"),
    ("an unknown installed name", "no_such_name", "not MODULE:FACTORY and not an installed controller"),
]


# A controller with settings: a factory whose keyword ``settings`` is annotated with a dataclass.
WITH_SETTINGS = """
import dataclasses
import numpy as np

@dataclasses.dataclass(frozen=True)
class Settings:
    gain: float = 1.0
    def __post_init__(self):
        if not self.gain > 0:
            raise ValueError(f"gain must be > 0, got {self.gain}")

def make(robot, period, settings: Settings | None = None):
    return Controller()

class Controller:
    def reset(self):
        pass
    def __call__(self, obs):
        return np.zeros((len(obs.pose), 2))
"""
# (case, module text, --controller-set entry, the fragment of the one error line)
BROKEN_SETTINGS = [
    ("settings of the wrong type", WITH_SETTINGS, "plugin:make.gain=fast", "setting gain must be a number, got 'fast'"),
    ("a setting it does not have", WITH_SETTINGS, "plugin:make.speed=2", "has no setting 'speed'; Settings has gain"),
    ("settings its own checks refuse", WITH_SETTINGS, "plugin:make.gain=-1", "ValueError: gain must be > 0, got -1.0"),
    ("settings for a factory that takes none", TEMPLATE.format(body=ZERO), "plugin:make.gain=2", "takes no settings"),
    ("settings annotated with no dataclass", WITH_SETTINGS.replace("settings: Settings |", "settings: dict |"),
     "plugin:make.gain=2", "must be annotated with a dataclass"),
    ("a setting of a type no command line gives", WITH_SETTINGS.replace("gain: float = 1.0", "gain: list = None"),
     "plugin:make.gain=2", "its settings cannot be read: TypeError"),
    ("settings of a controller not given", WITH_SETTINGS, "other:make.gain=2",
     "--controller-set 'other:make.gain=2': write SPEC.FIELD=VALUE for a controller given with --controller"),
]  # fmt: skip


@pytest.mark.parametrize("case, text, entry, fragment", BROKEN_SETTINGS, ids=[c for c, _, _, _ in BROKEN_SETTINGS])
def test_broken_settings_are_one_error_line_before_any_run(case, text, entry, fragment, plugin_folder, capsys):
    (plugin_folder / "plugin.py").write_text(textwrap.dedent(text))
    start = "error: --controller-set" if fragment.startswith("--controller-set") else None
    _assert_refused("plugin:make", fragment, plugin_folder, capsys, "--controller-set", entry, start=start)


@pytest.mark.parametrize("case, text, fragment", BROKEN, ids=[case for case, _, _ in BROKEN])
def test_a_broken_plugin_is_one_error_line_before_any_run(case, text, fragment, plugin_folder, capsys):
    (plugin_folder / "plugin.py").write_text(textwrap.dedent(text))
    _assert_refused("plugin:make", fragment, plugin_folder, capsys)


@pytest.mark.parametrize("case, spec, fragment", SPECS, ids=[case for case, _, _ in SPECS])
def test_a_wrong_spec_is_one_error_line(case, spec, fragment, plugin_folder, capsys):
    (plugin_folder / "plugin.py").write_text(TEMPLATE.format(body=ZERO))
    _assert_refused(spec, fragment, plugin_folder, capsys)


def _assert_refused(spec: str, fragment: str, folder: pathlib.Path, capsys, *extra: str, start=None) -> None:
    from experiments.sweep import main

    out = folder / "runs"
    status = run_main(main, ["--out", str(out), "--controller", spec, *TINY_SWEEP, *extra])
    error = capsys.readouterr().err.strip().splitlines()
    assert status == 2, error
    start = start or f"error: controller {spec!r}"
    assert len(error) == 1 and error[0].startswith(start) and fragment in error[0], error
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_a_plugin_that_breaks_mid_run_is_a_failed_row_and_the_others_go_on(plugin_folder, capsys):
    body = """        if obs.time > 0.1:
            raise RuntimeError('lost the map')
        return np.zeros((len(obs.pose), 2))"""
    (plugin_folder / "plugin.py").write_text(TEMPLATE.format(body=body))
    (plugin_folder / "nan_later.py").write_text(
        TEMPLATE.format(body="        return np.full((len(obs.pose), 2), np.nan if obs.time > 0.1 else 0.0)")
    )
    (plugin_folder / "compiled.py").write_text(COMPILED_BREAKING)  # the same two, on the compiled loops
    laws = ("plugin:make", "nan_later:make", "compiled:raising", "compiled:nan_later")
    rows = _sweep(plugin_folder, "serial", *(f"--controller={law}" for law in laws))
    by_law = {}
    for row in rows:
        by_law.setdefault(row["law"], []).append(row)
    for law in ("plugin:make", "compiled:raising"):
        assert {row["status"] for row in by_law[law]} == {"error"}, law
        assert all("RuntimeError: lost the map" in row["reason"] for row in by_law[law]), law
    for law in ("nan_later:make", "compiled:nan_later"):
        assert {row["status"] for row in by_law[law]} == {"diverged"}, law
        assert all("torque asked for was not finite" in row["reason"] for row in by_law[law]), law
        assert {row["plant"] for row in by_law[law]} == {"analytic", "mujoco"}
    assert {row["status"] for row in by_law["gftsmc"]} == {"ok"}  # the built-in runs went on


COMPILED_BREAKING = """
import numba
import ddmr_mj as dd

@numba.njit
def breaking_step(time, x, y, theta, right, left, x_d, y_d, theta_d, v_d, omega_d, dv_d, domega_d, gains, memory):
    # one step for both (one loop to compile): gains[0] = 1 raises after 0.1 s, else gains[1] is the torque then
    if time > 0.1:
        if gains[0] == 1.0:
            raise RuntimeError("lost the map")
        return gains[1], gains[1]
    return 0.0, 0.0

def _made(mode, torque):
    controller = dd.RowController(breaking_step, [mode, 0.0])
    controller.gains[1] = torque  # after the constructor's check: NaN from t > 0.1 s on
    controller.compile_from = 0  # the compiled loops for these short runs too
    return controller

def raising(robot, period):
    return _made(1.0, 0.0)

def nan_later(robot, period):
    return _made(0.0, float("nan"))
"""


def _sweep(folder: pathlib.Path, executor: str, *argv: str) -> list[dict]:
    from ddmr_mj.reports.sweep import read_rows
    from experiments.sweep import main

    out = folder / f"runs-{executor}"
    executor = executor.partition("-")[0]
    assert run_main(main, ["--out", str(out), "--executor", executor, "--workers", "2", *TINY_SWEEP, *argv]) == 0
    (run,) = out.iterdir()
    return sorted(read_rows(run), key=lambda row: row["run_id"])


@pytest.mark.slow
def test_plugins_with_settings_give_the_same_rows_serially_and_on_dask(plugin_folder):
    """The workers make their own controllers from the spec and its settings (imported again from
    PYTHONPATH): value for value the same rows. So a controller that cannot be pickled (it holds a
    lock) runs in workers too; its settings reach it, and change its numbers. (The process pool
    spawns fresh interpreters as Dask does: tests/test_sweep.py holds the executors equal.)"""
    (plugin_folder / "locked.py").write_text(TEMPLATE.replace("return Controller()", "return Locked()").format(body=ZERO)
                                             + "import threading\nclass Locked(Controller):\n    lock = threading.Lock()\n")  # fmt: skip
    dfl = ("--controller", "ddmr_mj_dfl:make", "--controller", "locked:make")
    tuned = (*dfl, "--controller-set", "ddmr_mj_dfl:make.turn_gain=0.1")
    serial = _sweep(plugin_folder, "serial", *tuned)
    assert {row["status"] for row in serial} == {"ok"} and {"ddmr_mj_dfl:make", "locked:make"} <= {
        r["law"] for r in serial
    }
    assert _same(_sweep(plugin_folder, "dask", *tuned), serial)
    # without the setting the numbers differ (one plant is enough to show it)
    default = {
        (r["plant"], r["ITAE_x"])
        for r in _sweep(plugin_folder, "serial-default", "--controller", "ddmr_mj_dfl:make", "--plants", "analytic")
        if r["law"] == "ddmr_mj_dfl:make"
    }
    tuned_rows = {
        (r["plant"], r["ITAE_x"]) for r in serial if r["law"] == "ddmr_mj_dfl:make" and r["plant"] == "analytic"
    }
    assert len(default) == len(tuned_rows) > 0 and default.isdisjoint(tuned_rows)


def test_an_installed_plugin_appears_by_name(monkeypatch):
    """The entry-point group: a name from an installed package's metadata loads its factory."""
    monkeypatch.syspath_prepend(str(EXAMPLE))
    import importlib.metadata

    point = importlib.metadata.EntryPoint("dfl", "ddmr_mj_dfl:make", "ddmr_mj.controllers")
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: [point] if group == point.group else [])
    assert installed_controllers() == {"dfl": "ddmr_mj_dfl:make"}
    assert load_factory("dfl") is importlib.import_module("ddmr_mj_dfl").make


def test_a_class_or_a_partial_declares_settings_as_a_function_does_and_a_run_id_reads_their_values(plugin_folder):
    """The settings annotation is read from a class's __init__ and a partial's function; the same
    values written differently ("1", "1.0") are the same runs of a sweep."""
    from ddmr_mj.core.config import FeasibleConfig, SweepConfig
    from ddmr_mj.core.plugins import controller_settings
    from ddmr_mj.core.sweep_plan import plan_runs

    as_class = WITH_SETTINGS.replace(
        "def make(robot, period, settings: Settings | None = None):\n    return Controller()\n", ""
    )
    as_class = as_class.replace(
        "class Controller:",
        "class make:\n    def __init__(self, robot, period, settings: Settings | None = None):\n        pass",
    )
    (plugin_folder / "plugin.py").write_text(textwrap.dedent(as_class))
    assert controller_settings("plugin:make", {"gain": "2"}).gain == 2.0
    (plugin_folder / "partial.py").write_text(
        textwrap.dedent(WITH_SETTINGS) + "import functools\nmade = functools.partial(make)\n"
    )
    assert controller_settings("partial:made", {"gain": "3"}).gain == 3.0

    def ids(value: str) -> list[str]:
        feasible = FeasibleConfig(controllers=("plugin:make",), controller_settings=(f"plugin:make.gain={value}",))
        return [run.run_id for run in plan_runs(SweepConfig(seeds=1, feasible=feasible))]

    assert ids("1") == ids("1.0") != ids("2")


def test_one_setting_of_yours_is_varied_by_its_dotted_path_the_others_held(plugin_folder):
    """``--vary feasible.controller_settings.SPEC.FIELD=A,B``: one point per value, each with the
    settings ``--controller-set`` gives and that one in place; a bad value is one line before any run."""
    from ddmr_mj.core.config import FeasibleConfig, SweepConfig
    from ddmr_mj.core.sweep_plan import parse_vary, plan_runs, sweep_points
    from ddmr_mj.studies.sweep import sweep_point

    (plugin_folder / "plugin.py").write_text(
        WITH_SETTINGS.replace("gain: float = 1.0", "gain: float = 1.0\n    speed: float = 1.0")
    )
    given = ("plugin:make.speed=3", "plugin:make.gain=5")

    def sweep(*vary):
        feasible = FeasibleConfig(controllers=("plugin:make",), controller_settings=given)
        return SweepConfig(seeds=1, feasible=feasible, vary=vary)

    config = sweep("feasible.controller_settings.plugin:make.gain=1,2")
    points = sweep_points(config)
    assert points == [(("feasible.controller_settings.plugin:make.gain", "1"),),
                      (("feasible.controller_settings.plugin:make.gain", "2"),)]  # fmt: skip
    runs = plan_runs(config)
    settings = {sweep_point(config, run).feasible.settings_of("plugin:make")["gain"] for run in runs}
    assert settings == {"1", "2"}
    assert {sweep_point(config, run).feasible.settings_of("plugin:make")["speed"] for run in runs} == {"3"}
    ids = {run.run_id for run in runs if run.law == "plugin:make"}
    assert len(ids) == len([run for run in runs if run.law == "plugin:make"])  # each point its own runs
    # and through the command line, a run at each point (one start, the analytic plant)
    argv = ["--controller", "plugin:make", *(f"--controller-set={entry}" for entry in given)]
    argv += ["--vary", "feasible.controller_settings.plugin:make.gain=1,2", "--plants", "analytic"]
    rows = [row for row in _sweep(plugin_folder, "serial", *argv) if row["law"] == "plugin:make"]
    assert {row["status"] for row in rows} == {"ok"} and len({row["point"] for row in rows}) == 2, rows
    for vary, fragment in [
        (("feasible.controller_settings.plugin:make.gain=1,fast",), "setting gain must be a number, got 'fast'"),
        (("feasible.controller_settings.plugin:make.pace=1,2",), "has no setting 'pace'"),
        (("feasible.controller_settings.other:make.gain=1,2",), "for a controller given with --controller"),
        (("feasible.controller_settings=plugin:make.gain=1;plugin:make.gain=2",
          "feasible.controller_settings.plugin:make.speed=1,2"), "as a whole or its settings one by one, not both"),
    ]:  # fmt: skip
        with pytest.raises(DdmrError) as error:
            parse_vary(sweep(*vary))
        assert fragment in str(error.value) and "\n" not in str(error.value), (vary, error.value)
