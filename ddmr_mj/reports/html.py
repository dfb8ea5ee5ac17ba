"""report.html: a run folder's report as one page to open, beside its Markdown.

The page is the report's own Markdown rendered by markdown-it-py (CommonMark with tables), so
the two never say different things: the findings first (each report opens with them), the
tables, the figures inline, and where the run made one the video inline under the title. It needs
nothing from the network (no script, no font, no style sheet from elsewhere) and refers to the
figures and the video beside it by their file names, so the folder opens as it is, copied or
moved whole. ``tests/browser.py`` opens it in headless Chromium (the circle, references, grid,
validate and sweep tests).
"""

from __future__ import annotations

import html
import pathlib

REPORT_HTML = "report.html"

_STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; }
th { background: #f3f3f3; }
img, video { max-width: 100%; height: auto; }
code { background: #f3f3f3; padding: 0 0.2em; }
"""


def write_report_html(folder: pathlib.Path, markdown: str, *, title: str, video: str | None = None) -> pathlib.Path:
    """``folder/report.html`` from the report's ``markdown``, with ``video`` (a file name in
    ``folder``) inline under its title where given; returns its path."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(markdown)
    player = ""
    if video is not None:
        name = html.escape(video, quote=True)
        player = f'<video controls muted preload="auto" src="{name}" title="{name}"></video>\n'
    heading_end = body.find("</h1>") + len("</h1>") if "</h1>" in body else 0
    page = (
        "<!doctype html>\n"
        f'<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{_STYLE}</style></head>\n<body>\n{body[:heading_end]}\n{player}{body[heading_end:]}</body></html>\n"
    )
    path = folder / REPORT_HTML
    path.write_text(page)
    return path
