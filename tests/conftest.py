"""Test setup: the GL backend must be chosen before ``mujoco`` is first imported."""

import importlib
import os
import pathlib
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

try:
    from hypothesis import HealthCheck, settings
except ImportError:  # the test extra installs it; the other tests run without it
    settings = None

# Property-based tests (tests/test_generated_robots.py). "ci", the default: few examples, the same
# ones every run. "campaign": a long random run, `pytest tests/test_generated_robots.py
# --hypothesis-profile campaign`. Neither keeps an example database (no .hypothesis/ folder).
if settings is not None:
    _common = dict(deadline=None, database=None, print_blob=True, suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("ci", max_examples=15, derandomize=True, **_common)
    settings.register_profile("campaign", max_examples=1000, **_common)
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def robot():
    """The shipped robot (models/ddmr), loaded once per test process; tests read it, never change it."""
    from ddmr_mj.mj.loading import load_robot

    return load_robot()


@pytest.fixture
def edited_scene(tmp_path):
    """A function that writes a copy of an MJCF scene edited through ``mujoco.MjSpec``; returns its path."""
    import mujoco

    from ddmr_mj.mj.loading import resolve_model

    def make(edit, source="ddmr"):
        spec = mujoco.MjSpec.from_file(str(resolve_model(source)))
        edit(spec)
        path = tmp_path / "edited.xml"
        path.write_text(spec.to_xml())
        return path

    return make


class OpaqueCascade:
    """A cascade behind a wrapper: simulate() and summarize() cannot see its laws and run the
    step-by-step batch code, the reference the compiled loops are held to."""

    def __init__(self, cascade):
        self.cascade = cascade

    def reset(self):
        self.cascade.reset()

    def __call__(self, obs):
        return self.cascade(obs)


@pytest.fixture
def opaque():
    """:class:`OpaqueCascade`, to wrap a cascade with."""
    return OpaqueCascade


EXAMPLE_PLUGIN = pathlib.Path(__file__).resolve().parents[1] / "examples" / "ddmr-mj-dfl" / "src"


@pytest.fixture
def plugin_folder(tmp_path, monkeypatch):
    """A folder on sys.path (and PYTHONPATH, for workers) to write ``plugin.py`` into."""
    monkeypatch.syspath_prepend(str(EXAMPLE_PLUGIN))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{EXAMPLE_PLUGIN}")
    sys.modules.pop("plugin", None)
    yield tmp_path
    sys.modules.pop("plugin", None)
    importlib.invalidate_caches()
