"""MuJoCo's own C step, called from compiled code with its errors caught: the closed loop at the speed of physics.

A closed-loop step through the Python bindings costs the bindings' and NumPy's fixed price per
call several times over (reading the state, writing the controls, ``mj_step``), about as much
again as the physics. So the single-robot loop (:mod:`ddmr_mj.mj.single`) runs whole in compiled
code and calls ``mj_step`` of the very ``libmujoco`` the bindings loaded, on the bindings' own
``MjModel``/``MjData`` (their ``_address``): the same machine code on the same memory, so the same
bits as ``mujoco.mj_step``.

What the bindings add is that an engine error (``mju_error``: an arena too small for the contacts,
...) raises ``mujoco.FatalError`` instead of ending the process; they catch it with ``setjmp`` before
each call and a ``longjmp`` from a thread-local log handler. MuJoCo's batch API does the same for the
functions it runs: :class:`StepGuard` steps through ``mjb_apply`` (MuJoCo >= 4.1), which calls a
compiled trampoline that steps our data, and reports the error's message by ``mjb_error``. The
guard's own one-simulation batch is of an empty model and is never stepped.
"""

from __future__ import annotations

import ctypes
import pathlib

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.kernels import kernel


def _library() -> ctypes.CDLL:
    """The ``libmujoco`` shipped inside the ``mujoco`` package (already loaded by its bindings)."""
    folder = pathlib.Path(mujoco.__file__).parent
    found = [
        path for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll") for path in sorted(folder.glob(pattern))
    ]
    if not found:
        raise DdmrError(f"MuJoCo's C library is not in {folder}: the compiled closed loop needs it")
    library = ctypes.CDLL(str(found[0]))
    if not hasattr(library, "mjb_apply"):
        raise DdmrError(f"MuJoCo {mujoco.__version__} has no batch API (mjb_apply): ddmr-mj needs MuJoCo >= 4.1")
    return library


class _BatchConfig(ctypes.Structure):
    """``mjBatchConfig`` (mjbatch.h)."""

    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


_LIBRARY = None


def library() -> ctypes.CDLL:
    """:func:`_library`, loaded once, with the signatures this module calls from Python."""
    global _LIBRARY
    if _LIBRARY is None:
        lib = _library()
        lib.mjb_makeBatch.restype = ctypes.c_void_p
        lib.mjb_makeBatch.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
        lib.mjb_deleteBatch.argtypes = [ctypes.c_void_p]
        lib.mjb_error.restype = ctypes.c_char_p
        lib.mjb_error.argtypes = [ctypes.c_void_p, ctypes.c_int]
        _LIBRARY = lib
    return _LIBRARY


@intrinsic
def _call_step(typingctx, address, model, data):
    """``void f(const mjModel*, mjData*)`` at ``address`` (an integer), called with two addresses."""
    signature = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        word = ir.IntType(64)
        function = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [word, word]).as_pointer())
        builder.call(function, [args[1], args[2]])
        return context.get_dummy_value()

    return signature, codegen


@intrinsic
def _call_apply(typingctx, address, batch, function, argument):
    """``int mjb_apply(batch, NULL, 1, function, argument, 0)`` at ``address``: ``function`` run once
    on the batch's one simulation, its state not saved back; the number of simulations that failed."""
    signature = types.int32(types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        word, integer = ir.IntType(64), ir.IntType(32)
        prototype = ir.FunctionType(integer, [word, word, integer, word, word, integer])
        apply = builder.inttoptr(args[0], prototype.as_pointer())
        one, zero = ir.Constant(integer, 1), ir.Constant(integer, 0)
        return builder.call(apply, [args[1], ir.Constant(word, 0), one, args[2], args[3], zero])

    return signature, codegen


@numba.cfunc(types.void(types.voidptr, types.voidptr, types.int32, types.voidptr), cache=True)
def _trampoline(batch_model, batch_data, simulation, argument):
    """The ``mjfBatchFunc`` :class:`StepGuard` runs: ``argument`` points at (address of ``mj_step``,
    our ``mjModel*``, our ``mjData*``); the batch's own model and data are left alone."""
    job = numba.carray(argument, 3, np.int64)
    _call_step(job[0], job[1], job[2])


class StepGuard:
    """``mj_step`` of one ``MjModel``/``MjData`` pair for compiled code, an engine error caught.

    :attr:`arguments` go to :func:`guarded_step`; after it failed, :meth:`error` is MuJoCo's
    message. The pair must outlive the guard's use (the owner keeps both).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        lib = library()
        message = ctypes.create_string_buffer(1000)
        self._empty = mujoco.MjModel.from_xml_string("<mujoco/>")  # the batch copies it
        self._batch = lib.mjb_makeBatch(self._empty._address, 1, ctypes.byref(_BatchConfig(1, 0)), message, 1000)
        if not self._batch:
            raise DdmrError(f"MuJoCo could not make the batch that guards a step: {message.value.decode()}")
        step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
        self._job = np.array([step, model._address, data._address], dtype=np.int64)
        apply = ctypes.cast(lib.mjb_apply, ctypes.c_void_p).value
        self.arguments = (apply, self._batch, _trampoline.address, self._job.ctypes.data)
        self._lib = lib

    def error(self) -> str:
        """MuJoCo's message of the step that failed last."""
        return self._lib.mjb_error(self._batch, 0).decode(errors="replace")

    def __del__(self):
        if getattr(self, "_batch", None):
            self._lib.mjb_deleteBatch(self._batch)
            self._batch = None


@kernel
def guarded_step(arguments) -> bool:
    """One ``mj_step`` through :class:`StepGuard`'s ``arguments``; whether it succeeded."""
    apply, batch, trampoline, job = arguments
    return _call_apply(apply, batch, trampoline, job) == 0
