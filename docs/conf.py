"""Sphinx configuration: the docs/ pages through MyST, and an API reference from the docstrings.

Built offline with warnings as errors by ``tests/test_docs.py``::

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

import os
import pathlib
import re
import shutil

os.environ.setdefault("MUJOCO_GL", "egl")  # autodoc imports the package's modules
# autosummary writes a stub per module into api/ and never removes one: a stub left by a module
# that has since moved or gone fails the build, so every build starts from none
shutil.rmtree(pathlib.Path(__file__).parent / "api", ignore_errors=True)

project = "ddmr-mj"
author = "the ddmr-mj authors"
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",  # the docstrings' "Args:" and "Returns:" sections
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}  # .rst: the stubs autosummary writes
root_doc = "index"
exclude_patterns = ["_build"]
autosummary_generate = True  # a page per public name, under api/ (generated, not committed)
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "ignore-module-all": True,
}  # each name on its own module's page
autodoc_typehints = "description"
autodoc_inherit_docstrings = False  # a method without its own docstring (an Executor's submit) gets none
napoleon_google_docstring = True
napoleon_numpy_docstring = False
myst_heading_anchors = 3
html_theme = "alabaster"
html_static_path: list[str] = []

# The docstrings write absolute values and norms as |x|, which reStructuredText would read as a
# substitution: outside inline literals, roles (such as :math:) and interpreted text, a bar is
# escaped before autodoc parses the docstring.
_QUOTED = re.compile(r"(``.+?``|:[\w:-]+:`[^`]+`|`[^`]+`_?)")


def _escape_bars(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        if "|" in line:
            parts = _QUOTED.split(line)
            lines[i] = "".join(part if n % 2 else part.replace("|", r"\|") for n, part in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
