"""Compiled per-robot arithmetic shared by every law: one implementation, fast for one robot and a batch.

A control step on a few robots costs NumPy's fixed price per call (about a microsecond), not
arithmetic: the traction-feasible cascade made ~200 such calls a step. So each law is written once,
as a function of one robot's numbers (a *row kernel*, plain floats in and a tuple out), compiled
by Numba; its batch kernel loops over the rows in compiled code, and a single robot calls the row
kernel directly with floats. Both run the very same machine code, so a robot alone and the same
robot in a batch give the same bits (``tests/test_kernels.py``).

The arithmetic is that of the NumPy code it replaced, operation for operation and in the same
order: IEEE-754 gives the same bits for + - * / and sqrt; ``sin``, ``cos``, ``exp``, ``pow``,
``hypot`` and ``atan2`` are the C library's, which NumPy's float64 kernels are on x86-64 without
AVX-512 (``tests/test_kernels.py`` checks it on the machine it runs on). No ``fastmath``: no
contraction into fused multiply-adds, no reassociation.

Compiled code is cached on disk, so only the first run of a version of the package compiles
(a few seconds). Numba keys its cache by each defining file alone, and a kernel calls kernels of
other files: so the cache lives in a folder named after a hash of every source file of the package
(``ddmr_mj/__pycache__/numba-<hash>``, or ``~/.cache/ddmr_mj/`` where the package cannot be
written), and any edit compiles afresh instead of running stale machine code. ``NUMBA_CACHE_DIR``,
where set, is used instead. ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (slow;
for debugging).
"""

from __future__ import annotations

import hashlib
import math
import os
import pathlib
import tempfile


def _cache_dir() -> pathlib.Path:
    """``ddmr_mj/__pycache__/numba-<hash of the package's sources>``, or the same name in the user's
    cache folder (then the temporary folder) where the package's folder cannot be written."""
    package = pathlib.Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    name = f"numba-{digest.hexdigest()[:16]}"
    user_cache = pathlib.Path(os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache") / "ddmr_mj"
    for root in (package / "__pycache__", user_cache):
        if _writable(root):
            return root / name
    return pathlib.Path(tempfile.gettempdir()) / "ddmr_mj" / name


def _writable(folder: pathlib.Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK)


# Before Numba reads its configuration; inherited by worker processes.
os.environ.setdefault("NUMBA_CACHE_DIR", str(_cache_dir()))

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]  # where Numba had read its configuration already

# Every kernel: compiled on first call, cached on disk, no Python objects inside (nopython).
kernel = numba.njit(cache=True, nogil=True)

NAN = math.nan
INF = math.inf


@intrinsic
def fused_multiply_add(typingctx, a, b, c):
    """a b + c rounded once (IEEE-754 fma; in software where the CPU has no FMA instruction): the
    arithmetic of the matrix products the NumPy code did through an FMA-using BLAS, kept so that the
    numbers it gave stay the same bits (the figure-eight's rotation)."""
    signature = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return signature, codegen


@kernel
def sign(x: float) -> float:
    """np.sign of a float: -1.0, 0.0 (for -0.0 too, as NumPy; Numba's np.sign keeps -0.0) or 1.0, NaN for NaN."""
    if x > 0:
        return 1.0
    if x < 0:
        return -1.0
    if x == 0:
        return 0.0
    return x


@kernel
def sig(x: float, exponent: float) -> float:
    """sign(x) |x|^exponent, as :func:`ddmr_mj.core.controllers.sig` writes it."""
    return sign(x) * abs(x) ** exponent


@kernel
def minimum(a: float, b: float) -> float:
    """np.minimum of two floats: NaN if either is NaN, ``b`` on a tie (which decides 0.0 against -0.0)."""
    if a != a or b != b:
        return NAN
    return a if a < b else b


@kernel
def maximum(a: float, b: float) -> float:
    """np.maximum of two floats: NaN if either is NaN, ``b`` on a tie."""
    if a != a or b != b:
        return NAN
    return a if a > b else b


@kernel
def clip(x: float, low: float, high: float) -> float:
    """np.clip of a float with both bounds, as NumPy's loop computes it: min(max(x, low), high)
    where a tie keeps ``x`` (which decides -0.0 against 0.0) and a NaN ``x`` or bound gives NaN."""
    if x != x:
        return x
    x = x if x >= low else low  # a NaN low fails >= and is returned
    if x != x:
        return x
    return x if x <= high else high


@kernel
def wrap_angle(angle: float) -> float:
    """Angle [rad] wrapped to (-pi, pi], as :func:`ddmr_mj.core.metrics.wrap_angle`."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


@kernel
def posture_error(x, y, theta, x_d, y_d, theta_d):
    """Eq. (12): (x_e [m], y_e [m], theta_e [rad]), the reference pose seen from the robot."""
    dx = x_d - x
    dy = y_d - y
    cos, sin = math.cos(theta), math.sin(theta)
    return cos * dx + sin * dy, -sin * dx + cos * dy, theta_d - theta


@kernel
def coriolis(right, left, coefficient, printed_eq33):
    """C(omega) [N m] of :func:`ddmr_mj.core.analytic.coriolis_torque` for one robot: c (w_r - w_l)
    (w_l, -w_r), or (w_r, -w_l) for Eq. (33) as printed (``printed_eq33``)."""
    scale = coefficient * (right - left)
    if printed_eq33:
        return right * scale, -left * scale
    return left * scale, -right * scale


@kernel
def apply_2x2(m00, m01, m10, m11, a, b):
    """(m00 a + m01 b, m10 a + m11 b): :func:`ddmr_mj.core.arrays.apply_2x2` for one vector."""
    return a * m00 + b * m01, a * m10 + b * m11


def matrix_entries(matrix: np.ndarray) -> tuple[float, float, float, float]:
    """(m00, m01, m10, m11) of a 2x2 matrix, as floats for the kernels."""
    (m00, m01), (m10, m11) = np.asarray(matrix, dtype=float).tolist()
    return m00, m01, m10, m11


def rows_of(array) -> np.ndarray:
    """``array`` as a C-ordered, writable float64 array for a batch kernel (no copy when it already is).

    A kernel is compiled once for each layout and writability of its arrays (seconds each): one
    kind of array in keeps it to one compilation. Called on every step, so the common case is a
    check of flags (0.3 us; ``np.require`` takes 1.1 us even when it copies nothing)."""
    if type(array) is np.ndarray and array.dtype == np.float64 and array.flags.c_contiguous and array.flags.writeable:
        return array
    return np.array(array, dtype=np.float64, order="C")  # a copy: C-ordered and writable
