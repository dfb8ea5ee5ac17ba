"""Test support: a run folder's report.html opened in headless Chromium (Debian's ``chromium``).

:func:`check_report` loads an instrumented copy of the page beside it (the page itself has no
script) and returns what the browser saw: console errors and uncaught exceptions, each image
that did not load, each video and its duration. Without Chromium the check is skipped, unless
``CI`` is set (``.ci/run`` installs it and sets it), where it fails.
"""

import html
import json
import os
import pathlib
import re
import shutil
import subprocess

_PROBE = """
<pre id="ddmr-probe">pending</pre>
<script>
const problems = [];
window.addEventListener("error", (event) => problems.push("uncaught: " + event.message));
const error = console.error;
console.error = (...args) => { problems.push("console: " + args.join(" ")); error(...args); };
function probe() {
  const images = [...document.images].filter((i) => i.id !== "ddmr-probe");
  const videos = [...document.querySelectorAll("video")];
  document.getElementById("ddmr-probe").textContent = JSON.stringify({
    problems,
    broken_images: images.filter((i) => !(i.complete && i.naturalWidth > 0)).map((i) => i.getAttribute("src")),
    images: images.length,
    videos: videos.map((v) => ({src: v.getAttribute("src"), duration: v.duration, error: v.error && v.error.code})),
  });
}
window.addEventListener("load", () => setTimeout(probe, 1500));
</script>
"""


def chromium() -> str:
    """The Chromium binary; skips the test where there is none, fails where ``CI`` is set."""
    import pytest

    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    if binary is None:
        message = "Chromium is not installed (apt-get install chromium; .ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return binary


def _run(arguments: list[str]) -> subprocess.CompletedProcess:
    command = [
        chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--mute-audio",
        "--allow-file-access-from-files",
    ]
    return subprocess.run(command + arguments, capture_output=True, text=True, timeout=120)


def check_report(folder: pathlib.Path) -> dict:
    """What Chromium saw opening ``folder/report.html`` (see the module docstring)."""
    page = (folder / "report.html").read_text()
    probe = folder / ".report-probe.html"
    probe.write_text(page.replace("</body>", _PROBE + "</body>"))
    try:
        done = _run(["--virtual-time-budget=10000", "--dump-dom", probe.as_uri()])
    finally:
        probe.unlink()
    found = re.search(r'<pre id="ddmr-probe">(.*?)</pre>', done.stdout, re.S)
    assert found, f"Chromium did not render the page: {done.stderr[-2000:]}"
    return json.loads(html.unescape(found.group(1)))


def screenshot(folder: pathlib.Path, path: pathlib.Path, size=(1280, 2400)) -> pathlib.Path:
    """A screenshot of ``folder/report.html`` at ``size`` [px] into ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    _run(
        [
            f"--screenshot={path}",
            f"--window-size={size[0]},{size[1]}",
            "--virtual-time-budget=5000",
            (folder / "report.html").as_uri(),
        ]
    )
    assert path.is_file() and path.stat().st_size > 0, "Chromium wrote no screenshot"
    return path


def assert_report_opens(folder: pathlib.Path, *, videos: int = 0) -> dict:
    """The page loads with no console error, every image resolves, and ``videos`` videos play."""
    seen = check_report(folder)
    assert seen["problems"] == [], seen["problems"]
    assert seen["broken_images"] == [] and seen["images"] > 0, seen
    assert len(seen["videos"]) == videos, seen["videos"]
    assert all(v["error"] is None and v["duration"] > 0 for v in seen["videos"]), seen["videos"]
    return seen
