"""The one set of helpers that turn results into text: JSON values and numbers for tables."""

from __future__ import annotations

import json
import math
import pathlib
import zipfile

import numpy as np

MISSING = "—"


def json_ready(value):
    """``value`` with NumPy scalars and arrays as Python values, tuples as lists, NaN and inf as None."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_json(path: pathlib.Path, payload) -> pathlib.Path:
    """``payload`` as indented JSON (strict: no NaN) at ``path``."""
    path.write_text(json.dumps(json_ready(payload), indent=2, allow_nan=False) + "\n")
    return path


def write_npz(path: pathlib.Path, arrays: dict[str, np.ndarray]) -> pathlib.Path:
    """``arrays`` as a compressed ``.npz`` that ``np.load`` reads, the same bytes for the same arrays.

    ``np.savez_compressed`` stamps every member with the current time, so two identical runs
    would write different files; here every member carries the zip format's earliest date.
    """
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            member = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            member.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(member, "w", force_zip64=True) as stream:
                np.lib.format.write_array(stream, np.asanyarray(value), allow_pickle=False)
    return path


def number(value, digits: int = 4) -> str:
    """``value`` to ``digits`` significant digits; a dash for None, NaN or inf."""
    if value is None or not math.isfinite(float(value)):
        return MISSING
    return f"{float(value):.{digits}g}"


def percent(fraction, decimals: int = 3) -> str:
    """A fraction as a percentage; "diverged" where it is missing or not finite."""
    if fraction is None or not math.isfinite(float(fraction)):
        return "diverged"
    return f"{float(fraction) * 100:.{decimals}f} %"


def pose(start) -> str:
    """A start pose as the reports print it: (x, y, theta[, v, omega]) to 4 digits."""
    return "(" + ", ".join(f"{float(v):.4g}" for v in start) + ")"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table's lines; a bar inside a cell (``|tau|``) is escaped, so that it stays in its cell."""

    def line(cells) -> str:
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    return [line(header), "|" + "---|" * len(header)] + [line(r) for r in rows]
