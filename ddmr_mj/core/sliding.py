"""The sliding-mode building blocks both loops share: the signed power, the gain checks, Eq. (35)."""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core.errors import DdmrError


def sig(x: np.ndarray, exponent: float) -> np.ndarray:
    """sign(x) |x|^exponent: the real fractional power of a signed number."""
    return np.sign(x) * np.abs(x) ** exponent


def check_positive(name: str, value: float) -> float:
    """``value`` as a float, or a :class:`DdmrError` naming ``name`` unless it is a positive finite number."""
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise DdmrError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def check_exponent(prefix: str, p: int, q: int) -> float:
    """The terminal exponent q/p for positive odd integers p > q (Eq. (29))."""
    for name, value in (("p", p), ("q", q)):
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0 or value % 2 == 0:
            raise DdmrError(f"{prefix}{name} must be a positive odd integer, got {value!r}")
    if p <= q:
        raise DdmrError(f"{prefix}p must exceed {prefix}q for finite-time convergence, got p={p}, q={q}")
    return q / p


def finite_reaching_time(initial: float, *, alpha: float, beta: float, p: int, q: int) -> float:
    """Eq. (35), corrected: time for x' = -alpha x - beta sig(x)^(q/p) to reach 0 from x(0) [s].

    t_s = p / (alpha (p - q)) ln((alpha |x0|^((p - q)/p) + beta) / beta). The paper prints the
    exponent as (p - q) p (paper-notes).
    """
    return p / (alpha * (p - q)) * math.log((alpha * abs(initial) ** ((p - q) / p) + beta) / beta)
