"""Run folders that are never overwritten and never left half-written, each with the configuration it ran."""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import pathlib
import shutil

from ddmr_mj.core.errors import DdmrError

INCOMPLETE = "INCOMPLETE"  # marker file of a run folder that has not finished


@dataclasses.dataclass(frozen=True)
class RunDir:
    work: pathlib.Path  # where files are written while the run is going
    final: pathlib.Path  # where the folder appears once the run succeeded


@contextlib.contextmanager
def new_run_dir(out: str | pathlib.Path, prefix: str):
    """Yield a :class:`RunDir` for a fresh folder ``out/<prefix>-<timestamp>[-n]``.

    The work happens in a hidden ``.partial`` sibling that is renamed into place at the end and
    removed on any error or interruption, so a failed run leaves nothing behind and an earlier run
    is never touched. The sibling holds an ``INCOMPLETE`` file until the rename, so a run killed
    where nothing can clean up (``kill -9``) is marked as such.
    """
    run = reserve_run_dir(out, prefix, "this run did not finish: nothing in this folder is a result\n")
    try:
        yield run
    except BaseException as error:
        from ddmr_mj.cli import Interrupted

        shutil.rmtree(run.work, ignore_errors=True)
        if isinstance(error, Interrupted):  # its one line says what became of the run
            error.note = "the unfinished run folder was removed"
        raise
    (run.work / INCOMPLETE).unlink()
    run.work.rename(run.final)


def reserve_run_dir(out: str | pathlib.Path, prefix: str, incomplete_note: str) -> RunDir:
    """Make the hidden ``out/.<prefix>-<timestamp>[-n].partial`` folder, holding an ``INCOMPLETE``
    file with ``incomplete_note``, under a name no finished or unfinished run has."""
    out = pathlib.Path(out)
    if out.exists() and not out.is_dir():
        raise DdmrError(f"--out {out} exists and is not a folder")
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    name, n = f"{prefix}-{stamp}", 1
    run = None
    try:
        out.mkdir(parents=True, exist_ok=True)
        while (out / name).exists() or (out / f".{name}.partial").exists():
            n += 1
            name = f"{prefix}-{stamp}-{n}"
        run = RunDir(work=out / f".{name}.partial", final=out / name)
        run.work.mkdir()
        (run.work / INCOMPLETE).write_text(incomplete_note)
    except BaseException as error:  # the folder without its marker is not left behind (a kill -9 can, empty)
        if run is not None:
            shutil.rmtree(run.work, ignore_errors=True)
        if isinstance(error, OSError):
            raise DdmrError(f"--out {out} cannot be written: {error.strerror or error}") from None
        raise
    return run


def provenance() -> dict:
    """Versions of the package, MuJoCo, NumPy and Python, and the git commit of the checkout (if any)."""
    import importlib.metadata
    import platform
    import subprocess

    import mujoco
    import numpy

    try:
        version = importlib.metadata.version("ddmr-mj")
    except importlib.metadata.PackageNotFoundError:
        version = None
    here = pathlib.Path(__file__).resolve().parent
    commit = dirty = None
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain"], cwd=here, capture_output=True, text=True, timeout=10, check=True
        ).stdout
        dirty = bool(status.strip())
    except (OSError, subprocess.SubprocessError):
        pass  # not a git checkout (an installed package): the version says what ran
    return {
        "ddmr_mj": version,
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "python": platform.python_version(),
        "git_commit": commit,
        "git_dirty": dirty,
    }


def write_config(folder: pathlib.Path, experiment: str, config) -> pathlib.Path:
    """``config.json``: the experiment's name, its whole configuration, and :func:`provenance`.

    ``python -m experiments.<experiment> --config <folder>`` reruns exactly this configuration.
    """
    from ddmr_mj.core.schema import to_dict
    from ddmr_mj.reports.format import write_json

    return write_json(
        folder / "config.json", {"experiment": experiment, "config": to_dict(config), "provenance": provenance()}
    )
