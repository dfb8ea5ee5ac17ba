"""Test setup: the GL backend must be chosen before ``mujoco`` is first imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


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
