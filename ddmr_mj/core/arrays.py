"""Small array builders for the batch loop, where NumPy's fixed cost per call is what a step costs. Pure NumPy.

A control step on a batch of a few robots costs NumPy's call overhead, not arithmetic: ``np.stack``
alone costs several microseconds of Python (it checks, broadcasts and concatenates), about as much
as the whole of a law's arithmetic. These give the same arrays, bit for bit, in fewer calls.
"""

from __future__ import annotations

import numpy as np

_empty = np.empty


def stack_last(*arrays: np.ndarray) -> np.ndarray:
    """``np.stack(arrays, axis=-1)`` for arrays of one shape: shape (..., len(arrays))."""
    first = arrays[0]
    out = _empty(np.shape(first) + (len(arrays),), np.result_type(*arrays))
    for i, array in enumerate(arrays):
        out[..., i] = array
    return out


def apply_2x2(matrix: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``vectors @ matrix.T`` for a 2x2 matrix and vectors of shape (..., 2), written out.

    Each row is ``m[i, 0] v_0 + m[i, 1] v_1``: two products and one sum, in that order, whatever
    the batch size (a sum over an axis of two is exactly ``a + b``), which BLAS matrix products
    do not promise; batched and single runs then agree exactly.
    """
    if type(vectors) is not np.ndarray:
        vectors = np.asarray(vectors, dtype=float)
    return (vectors[..., None, :] * matrix).sum(-1)
