"""A run stopped by Ctrl-C, SIGTERM or kill -9 leaves nothing a reader could take for a result.

Each case waits until the run folder exists (the hidden ``.partial`` one) and sends a real signal
at a moment during the computation. Ctrl-C and SIGTERM of every experiment go to this very
process, running the experiment's ``main`` through :func:`ddmr_mj.cli.run_main` as its command
line does (the same handler, the same clean-up, without starting an interpreter for each case);
at the moment each is sent, the out folder is read as a kill -9 would leave it (only a hidden
folder, marked unfinished or still empty). A few cases are real processes: the validate
experiment's caught signals and kill -9, kill -9 (which only another process can send) of the
circle experiment (its video being written) and of the sweep (its workers and Parquet rows), and
the bench's signals (its timed loops hold the GIL, so a watching thread here could miss its run).
"""

import importlib
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest

from ddmr_mj.cli import run_main
from ddmr_mj.reports.rundir import INCOMPLETE

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _start(out: pathlib.Path) -> subprocess.Popen:
    return _start_experiment("validate", out)


def _wait_for_run_folder(process: subprocess.Popen, out: pathlib.Path) -> pathlib.Path:
    return _wait_for_partial(process, out)


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, delay",
    [(signal.SIGINT, 0.0), (signal.SIGTERM, 1.0)],
    ids=["Ctrl-C as the folder appears", "SIGTERM during the runs"],
)
def test_a_caught_signal_removes_the_unfinished_folder_and_says_so(tmp_path, sig, delay):
    process = _start(tmp_path)
    _wait_for_run_folder(process, tmp_path)
    time.sleep(delay)
    assert process.poll() is None, "the run finished before the signal: lengthen it"
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + sig, stderr
    (line,) = stderr.strip().splitlines()
    assert line.startswith(f"error: interrupted by {signal.Signals(sig).name}; ")
    # a signal as the folder appears may stop the run before the folder holds its marker: it is
    # removed then too, and the line says that nothing was written
    endings = ("the unfinished run folder was removed",) + (("nothing was written",) if delay == 0 else ())
    assert line.endswith(endings), line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_kill_9_leaves_only_a_hidden_folder_marked_incomplete(tmp_path):
    process = _start(tmp_path)
    partial = _wait_for_run_folder(process, tmp_path)
    time.sleep(1.0)
    process.kill()
    process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()
    assert left == partial and left.name.startswith(".") and (left / INCOMPLETE).is_file()
    assert not (left / "validation.json").exists()  # the results are written last, inside the marked folder


# Every other experiment, each signal at one of two moments: as its run folder appears (the
# configuration is being written and the computation starts) and a second later (mid-computation).
EXPERIMENTS = {
    "validate": ["--study", "false", "--duration", "10"],  # and as a real process, above
    "circle": ["--duration", "10", "--feasible.duration", "10", "--no-progress"],  # runs ~6 s: still running a second later
    "references": ["--experiment.duration", "2", "--no-progress"],
    "grid": ["--references", "circle", "--distances", "1", "--bearings", "2", "--heading-errors", "0",
             "--feasible.duration", "6", "--converge-by", "6", "--no-progress"],
    "smc_step": ["--timesteps", "1e-3,1e-4,5e-5", "--duration", "1"],
    "claims": [],
    "bench": ["--no-sweep"],
    "sweep": ["--seeds", "4", "--batch-size", "2", "--workers", "1", "--no-progress"],
    "scorecard": ["--quick", "--robots", "ddmr", "--references", "circle", "--duration", "4", "--workers", "1", "--no-progress"],
    "as_built": ["--robots", "ddmr", "--items", "rate", "--seeds", "1", "--start-count", "1", "--duration", "3",
                 "--plants", "analytic", "--rates", "100", "--workers", "1", "--no-progress"],
}  # fmt: skip
AT_ONCE, A_SECOND_LATER = "as its folder appears", "a second later"


KILLED = {"circle": A_SECOND_LATER, "sweep": AT_ONCE}  # kill -9 of a real process: a few kept
# The bench's timed loops hold the GIL for seconds at a time, so a watching thread in this process
# may not run until the bench is over: its signals go to a real process.
IN_A_PROCESS = {"bench"}


def _moments(experiment: str) -> list[tuple[int, str]]:
    killed = [(signal.SIGKILL, KILLED[experiment])] if experiment in KILLED else []
    return [(signal.SIGINT, AT_ONCE), (signal.SIGTERM, A_SECOND_LATER), *killed]


CASES = [(e, sig, moment) for e in EXPERIMENTS for sig, moment in _moments(e)]


def _start_experiment(experiment: str, out: pathlib.Path) -> subprocess.Popen:
    command = [sys.executable, "-m", f"experiments.{experiment}", "--out", str(out), *EXPERIMENTS[experiment]]
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_partial(process: subprocess.Popen, out: pathlib.Path, timeout: float = 120.0) -> pathlib.Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        partial = list(out.glob(".*.partial"))
        if partial:
            return partial[0]
        assert process.poll() is None, process.communicate()
        time.sleep(0.01)
    process.kill()
    raise AssertionError("the run folder never appeared")


@pytest.mark.slow
@pytest.mark.parametrize(
    "experiment, sig, moment", CASES, ids=[f"{e}-{signal.Signals(s).name}-{m}" for e, s, m in CASES]
)
def test_every_experiment_stopped_by_any_signal_leaves_no_result(tmp_path, capsys, experiment, sig, moment):
    delay = 1.0 if moment == A_SECOND_LATER else 0.0
    if sig == signal.SIGKILL or experiment in IN_A_PROCESS:
        process = _start_experiment(experiment, tmp_path)
        _wait_for_partial(process, tmp_path)
        time.sleep(delay)
        assert process.poll() is None, f"{experiment} finished before the signal: lengthen it"
        process.send_signal(sig)
        _, stderr = process.communicate(timeout=120)
        returncode = process.returncode
    else:
        returncode, sent, on_disk = _signal_in_process(experiment, tmp_path, sig, delay)
        assert sent, f"{experiment} finished before the signal: lengthen it"
        stderr = capsys.readouterr().err
        _assert_unfinished(on_disk)  # what a kill -9 at that moment would have left
    left = list(tmp_path.iterdir())
    _assert_unfinished({folder: _state(folder) for folder in left})
    if sig == signal.SIGKILL:
        assert returncode == -signal.SIGKILL and len(left) <= 1
        return
    assert returncode == 128 + sig, stderr
    lines = stderr.strip().splitlines()
    assert "Traceback" not in stderr and lines[-1].startswith(f"error: interrupted by {signal.Signals(sig).name}; ")
    if left:  # only the sweep and the as-built study keep their folder, once it holds the configuration, for --resume
        assert experiment in ("sweep", "as_built") and len(left) == 1
        assert lines[-1].endswith(f"the finished runs are kept; resume with --resume {left[0]}")
    else:  # removed, or stopped before there was one (the one line says which)
        assert lines[-1].endswith(("the unfinished run folder was removed", "nothing was written"))


def _state(folder: pathlib.Path) -> str:
    """``"marked"`` (its unfinished marker inside), ``"empty"``, or ``"unmarked"``."""
    if (folder / INCOMPLETE).is_file():
        return "marked"
    return "unmarked" if any(folder.iterdir()) else "empty"


def _assert_unfinished(on_disk: dict[pathlib.Path, str]) -> None:
    """No finished folder; each one there says it is unfinished: its marker, or (stopped between
    the folder and its marker) empty."""
    assert all(p.name.startswith(".") and p.name.endswith(".partial") for p in on_disk), on_disk
    assert all(state in ("marked", "empty") for state in on_disk.values()), on_disk


def _signal_in_process(
    experiment: str, out: pathlib.Path, sig: int, delay: float
) -> tuple[int, bool, dict[pathlib.Path, str]]:
    """(exit status, whether the signal was sent while it ran, the out folder's entries and their
    :func:`_state` read just before the signal) of ``experiments.<experiment>`` run here through
    ``run_main``, sent ``sig`` by a watching thread ``delay`` s after its run folder appears.

    A signal that comes too late (the run already over) finds a handler that ignores it, not
    pytest's, and the case then fails as the run's status says.
    """
    main = importlib.import_module(f"experiments.{experiment}").main
    finished, sent = threading.Event(), threading.Event()
    on_disk: dict[pathlib.Path, str] = {}

    def watch():
        deadline = time.monotonic() + 120
        while not finished.is_set() and time.monotonic() < deadline:
            if list(out.glob(".*.partial")):
                if delay:
                    time.sleep(delay)
                if not finished.is_set():
                    on_disk.update({folder: _state(folder) for folder in out.iterdir()})
                    sent.set()
                    os.kill(os.getpid(), sig)
                return
            time.sleep(0.002)

    outside = signal.signal(sig, lambda *_: None)  # what run_main restores: a late signal is ignored
    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        returncode = run_main(main, ["--out", str(out), *EXPERIMENTS[experiment]])
    finally:
        finished.set()
        watcher.join()
        signal.signal(sig, outside)
    return returncode, sent.is_set() and returncode == 128 + sig, on_disk


def _run_main_here(main) -> int:
    """run_main(main) in this process, with SIGINT and SIGTERM ignored outside it (as pytest's
    own handlers would otherwise catch a signal that comes late)."""
    outside = {sig: signal.signal(sig, lambda *_: None) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run_main(main, [])
    finally:
        for sig, handler in outside.items():
            signal.signal(sig, handler)


def _kill_in_a_weakref_callback(sig) -> None:
    """Send ``sig`` to this process from inside a weakref callback (the handler runs there)."""
    import weakref

    class Target:
        pass

    target = Target()
    watch = weakref.ref(target, lambda _: os.kill(os.getpid(), sig))  # noqa: F841
    del target


def test_a_signal_that_lands_in_a_finaliser_still_stops_the_run(capsys):
    """Python prints and drops an exception raised in a ``__del__``: a stop that lands there is
    raised at the project's next call instead (before, the run went on to finish, signals ignored)."""

    class Finalised:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here, inside the finaliser

    def main(argv):
        Finalised()  # made and finalised at once
        importlib.import_module("ddmr_mj.cli")._show(1.0)  # the project's own code, after it
        raise AssertionError("the stop was dropped")

    assert _run_main_here(main) == 128 + signal.SIGTERM
    assert "Exception ignored" not in capsys.readouterr().err


def test_a_signal_that_lands_in_a_weakref_callback_still_stops_the_run(capsys):
    """The same for a weakref callback (seen in CI: importlib's module-lock callback, during an
    import): the handler only notes the stop, and the project's next call raises it."""

    def main(argv):
        _kill_in_a_weakref_callback(signal.SIGINT)
        importlib.import_module("ddmr_mj.cli")._show(1.0)
        raise AssertionError("the stop was dropped")

    assert _run_main_here(main) == 128 + signal.SIGINT
    assert "Exception ignored" not in capsys.readouterr().err


def test_a_signal_after_the_projects_last_call_says_the_run_had_finished(capsys):
    def main(argv):
        os.kill(os.getpid(), signal.SIGTERM)  # noted; no call of the project's follows

    assert _run_main_here(main) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "error: interrupted by SIGTERM; the run had finished"


def test_a_second_signal_while_the_first_is_pending_changes_nothing(capsys):
    """The second signal's handler is not where the first stop is raised (it could land in a
    weakref callback, which drops it): the first stop stands, and the run does not go on."""

    def main(argv):
        os.kill(os.getpid(), signal.SIGTERM)  # noted
        _kill_in_a_weakref_callback(signal.SIGINT)  # the second signal's handler runs inside the callback
        importlib.import_module("ddmr_mj.cli")._show(1.0)
        raise AssertionError("the stop was dropped")

    assert _run_main_here(main) == 128 + signal.SIGTERM
    assert "Exception ignored" not in capsys.readouterr().err
