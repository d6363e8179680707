"""The monotonic clock read from inside compiled (numba) code, in nanoseconds.

A compiled sample that does the estimator's and the controller's work in one
call still reports what each cost (``Onboard.last_estimator_s`` and
``last_controller_s``), so it reads the clock between them itself.
:func:`monotonic_ns` calls the C library's ``clock_gettime(CLOCK_MONOTONIC)``,
by its name, so a kernel that uses it stays cacheable on disk
(``cache=True``: no address is baked into the code).  Only differences of
its readings mean anything.  Where the C library has no such clock (Windows)
:data:`AVAILABLE` is False and the compiled sample is not used (the
reference path gives the same results).
"""

from __future__ import annotations

import sys

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["AVAILABLE", "CLOCK_MONOTONIC", "monotonic_ns"]

#: CLOCK_MONOTONIC of <time.h> (Linux 1, macOS 6); None where the C library has no clock_gettime
CLOCK_MONOTONIC = {"linux": 1, "darwin": 6}.get(sys.platform)
AVAILABLE = CLOCK_MONOTONIC is not None


@intrinsic
def monotonic_ns(typingctx):
    """``clock_gettime(CLOCK_MONOTONIC)`` in ns (int64); callable from compiled code only."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])  # struct timespec {time_t tv_sec; long tv_nsec;} (LP64)
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32), timespec.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(ir.IntType(32), CLOCK_MONOTONIC or 1), ts])
        sec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 0))
        nsec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 1))
        return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

    return sig, codegen
