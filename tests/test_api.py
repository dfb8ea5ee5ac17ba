"""The README's API example runs exactly as printed, and says what it claims."""

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs_as_printed(capsys):
    text = README.read_text()
    section = text[text.index("## A closed loop in five lines") :]
    (code,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)[:1]
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)  # noqa: S102  (the README's own lines)
    traces = namespace["traces"]
    assert traces.pose.shape == (10001, 1, 3)
    assert abs(traces.error[-1, 0, :2]).max() < 5e-3  # started on the reference, it stays on it
    assert "final position error" in capsys.readouterr().out
