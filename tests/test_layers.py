"""The layers are held by a test, not by discipline: core imports neither MuJoCo nor matplotlib, and so on."""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "ddmr_mj"
WRITERS = ("write_text", "write_bytes", "savefig", "savez", "savez_compressed", "mkdir", "write_video", "open")

# layer -> (top-level modules it may not import, ddmr_mj subpackages it may not import)
RULES = {
    "core": ({"mujoco", "matplotlib", "mediapy", "tqdm"}, {"mj", "studies", "reports", "app", "cli"}),
    "mj": ({"matplotlib", "mediapy", "tqdm"}, {"studies", "reports", "app", "cli"}),
    "studies": ({"matplotlib", "mediapy", "tqdm"}, {"reports", "app", "cli"}),
    "reports": (set(), {"app", "cli"}),
}


def imports(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``tree``, also those inside functions."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found += [(node.lineno, node.module)]
    return found


def violations(package: pathlib.Path) -> list[str]:
    """Every import (and, in studies, every file write) that breaks :data:`RULES` under ``package``."""
    broken = []
    for layer, (outside, inside) in RULES.items():
        for path in sorted((package / layer).rglob("*.py")):
            tree = ast.parse(path.read_text())
            for line, module in imports(tree):
                parts = module.split(".")
                if parts[0] in outside or (parts[0] == "ddmr_mj" and len(parts) > 1 and parts[1] in inside):
                    broken.append(f"{path.relative_to(package.parent)}:{line} imports {module}")
            if layer == "studies":
                for node in ast.walk(tree):
                    if (
                        isinstance(node, ast.Call)
                        and getattr(node.func, "attr", getattr(node.func, "id", "")) in WRITERS
                    ):
                        broken.append(f"{path.relative_to(package.parent)}:{node.lineno} writes a file")
    for path in sorted(package.rglob("*.py")):
        if path.parent.name != "reports":
            for line, module in imports(ast.parse(path.read_text())):
                if module.split(".")[0] == "matplotlib":
                    broken.append(f"{path.relative_to(package.parent)}:{line} imports {module} outside reports")
    return broken


def test_every_layer_keeps_to_its_imports():
    assert violations(PACKAGE) == []


@pytest.mark.parametrize(
    "layer, source, expected",
    [
        ("core", "import mujoco\n", "imports mujoco"),
        ("core", "def f():\n    from ddmr_mj.mj.plant import MujocoPlant\n", "imports ddmr_mj.mj.plant"),
        ("mj", "import matplotlib.pyplot as plt\n", "imports matplotlib.pyplot"),
        ("studies", "from ddmr_mj.reports.format import write_json\n", "imports ddmr_mj.reports.format"),
        ("studies", "def f(path):\n    path.write_text('x')\n", "writes a file"),
        ("reports", "from ddmr_mj.app.runners import run_grid_experiment\n", "imports ddmr_mj.app.runners"),
    ],
)
def test_the_rule_would_catch_a_layer_that_breaks_it(tmp_path, layer, source, expected):
    for name in RULES:
        (tmp_path / "ddmr_mj" / name).mkdir(parents=True)
    (tmp_path / "ddmr_mj" / layer / "bad.py").write_text(source)
    found = violations(tmp_path / "ddmr_mj")
    assert found and all(line.startswith(f"ddmr_mj/{layer}/bad.py:") for line in found), found
    assert any(expected in line for line in found), found


def test_importing_the_package_does_not_import_mujoco():
    """So that a command line can still choose the GL backend (MUJOCO_GL) after ``import ddmr_mj``
    and its experiment's entry in the registry."""
    import subprocess
    import sys

    script = (
        "import sys, ddmr_mj, ddmr_mj.cli, ddmr_mj.core.config, ddmr_mj.app.registry; print('mujoco' in sys.modules)"
    )
    assert (
        subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.strip()
        == "False"
    )


MODULE_LINES, FUNCTION_LINES = 400, 60
LONG_MODULE_REASON = "Longer than"  # a module's docstring that says why it is longer than MODULE_LINES


def oversized(package: pathlib.Path) -> list[str]:
    """Every module over :data:`MODULE_LINES` lines whose docstring does not say why, and every
    function over :data:`FUNCTION_LINES` lines (signature, docstring and body), under ``package``."""
    found = []
    for path in sorted(package.rglob("*.py")):
        text, where = path.read_text(), path.relative_to(package.parent)
        tree = ast.parse(text)
        if len(text.splitlines()) > MODULE_LINES and LONG_MODULE_REASON not in (ast.get_docstring(tree) or ""):
            found.append(f"{where}: {len(text.splitlines())} lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > FUNCTION_LINES:
                    found.append(f"{where}:{node.lineno} {node.name}: {length} lines")
    return found


def test_no_module_or_function_is_too_long_to_read():
    assert oversized(PACKAGE) == []


def test_the_length_rule_would_catch_a_long_module_and_a_long_function(tmp_path):
    (tmp_path / "ddmr_mj").mkdir()
    body = "".join(f"    x{i} = {i}\n" for i in range(FUNCTION_LINES))
    (tmp_path / "ddmr_mj" / "long.py").write_text(f"def f():\n{body}" + "\n" * MODULE_LINES)
    (tmp_path / "ddmr_mj" / "said.py").write_text(f'"""{LONG_MODULE_REASON} 400 lines: why."""\n' + "\n" * MODULE_LINES)
    assert oversized(tmp_path / "ddmr_mj") == [
        f"ddmr_mj/long.py: {FUNCTION_LINES + 1 + MODULE_LINES} lines",
        f"ddmr_mj/long.py:1 f: {FUNCTION_LINES + 1} lines",
    ]
