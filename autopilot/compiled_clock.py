"""The monotonic clock read from inside compiled (numba) code, in nanoseconds.

A compiled sample that does the estimator's and the controller's work in one
call still reports what each cost (``Onboard.last_estimator_s`` and
``last_controller_s``), so it reads the clock between them itself.
:func:`monotonic_ns` calls the C library's ``clock_gettime(CLOCK_MONOTONIC)``,
the clock :func:`time.perf_counter` reads on Linux (the same epoch: the
two can be subtracted), by its name, so a kernel that uses it stays
cacheable on disk (``cache=True``: no address is baked into the code).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["CLOCK_MONOTONIC", "monotonic_ns"]

CLOCK_MONOTONIC = 1  # <time.h> on Linux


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
        builder.call(fn, [ir.Constant(ir.IntType(32), CLOCK_MONOTONIC), ts])
        sec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 0))
        nsec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 1))
        return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

    return sig, codegen
