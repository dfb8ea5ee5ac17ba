"""The docs build: the docs/ pages through MyST and an API reference from the docstrings, offline,
with warnings as errors (``docs/conf.py``), and every public name of ``ddmr_mj`` on its page."""

import os
import shutil
import subprocess
import sys

import pytest
from test_registry import ROOT  # the checkout's root

import ddmr_mj


@pytest.mark.slow
def test_the_docs_build_without_a_warning_and_render_every_public_name(tmp_path):
    source = tmp_path / "docs"  # a copy: autosummary writes its stub pages beside the sources
    shutil.copytree(ROOT / "docs", source, ignore=shutil.ignore_patterns("api", "_build"))
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html"]
    command += ["-d", str(tmp_path / "doctrees"), str(source), str(tmp_path / "html")]
    done = subprocess.run(command, capture_output=True, text=True, env=dict(os.environ, MUJOCO_GL="egl"))
    assert done.returncode == 0, done.stderr[-4000:]
    pages = {path.name: path.read_text() for path in (tmp_path / "html" / "api").glob("*.html")}
    rendered = "\n".join(pages.values())
    missing = [name for name in ddmr_mj.__all__ if f'id="{ddmr_mj._EXPORTS[name]}.{name}"' not in rendered]
    assert missing == []
    assert 'class="math' in pages["ddmr_mj.core.friction.html"]  # the docstrings' mathematics, rendered
    for page in ("index", "paper-notes", "derivation", "robots", "testing", "api"):
        assert (tmp_path / "html" / f"{page}.html").is_file(), page
