"""A run stopped by Ctrl-C, SIGTERM or kill -9 leaves nothing a reader could take for a result.

Each case starts a real ``python -m experiments.validate`` subprocess, waits until its run folder
exists (the hidden ``.partial`` one), and sends the signal at a moment during the computation.
"""

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from ddmr_mj.reports.rundir import INCOMPLETE

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _start(out: pathlib.Path) -> subprocess.Popen:
    command = [sys.executable, "-m", "experiments.validate", "--out", str(out), "--study", "false", "--duration", "10"]
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_run_folder(process: subprocess.Popen, out: pathlib.Path, timeout: float = 60.0) -> pathlib.Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        partial = list(out.glob(".validate-*.partial"))
        if partial:
            return partial[0]
        assert process.poll() is None, process.communicate()
        time.sleep(0.02)
    process.kill()
    raise AssertionError("the run folder never appeared")


@pytest.mark.parametrize("delay", [0.0, 1.0], ids=["as the folder appears", "during the runs"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["Ctrl-C", "SIGTERM"])
def test_a_caught_signal_removes_the_unfinished_folder_and_says_so(tmp_path, sig, delay):
    process = _start(tmp_path)
    _wait_for_run_folder(process, tmp_path)
    time.sleep(delay)
    assert process.poll() is None, "the run finished before the signal: lengthen it"
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + sig
    assert stderr.strip().splitlines() == [
        f"error: interrupted by {signal.Signals(sig).name}; the unfinished run folder was removed"
    ]
    assert list(tmp_path.iterdir()) == []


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
