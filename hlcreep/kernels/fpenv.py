"""Flush-to-zero for the time loop (numba intrinsics on the x86 MXCSR register).

Sub-threshold creep drives the tails of P and of the Thomas sweeps' solutions
through the subnormal range (|v| < 2.2e-308): the absorbing layer beyond
sigma_c thins like sqrt(alpha Gamma) and the cells outside it fall by orders of
magnitude each.  Every arithmetic operation on a subnormal operand or result
takes a microcode assist on x86 (~100 cycles): a run to t = 1e8 (alpha 0.4,
s_d 0.26, dsigma 0.18, 512 cells) held subnormals in half its cells and cost
590 ns per cell and step instead of ~33 (measured).  Setting FTZ (results
flushed to zero) and DAZ (subnormal inputs read as zero) for the duration of a
kernel call removes every assist; it changes nothing above 2.2e-308, far below
any quantity the model resolves.

MXCSR is per thread, so the pipeline's threads do not see each other's mode;
:func:`hlcreep.kernels.program.run` restores the caller's value on every exit.
On other architectures both intrinsics compile to nothing (the time loop still
flushes |P| < ``P_TINY`` to zero after each step, which removes the persistent
subnormals, see :mod:`hlcreep.kernels.program`).
"""

import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: FTZ (bit 15) and DAZ (bit 6) of MXCSR
FTZ_DAZ = 0x8040
#: True where the intrinsics act (x86-64 with SSE: every x86-64 CPU)
ACTIVE = platform.machine().lower() in ("x86_64", "amd64")


def _mxcsr_call(builder, name, ptr):
    fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
    fn = cgutils.get_or_insert_function(builder.module, fnty, name)
    builder.call(fn, [builder.bitcast(ptr, ir.IntType(8).as_pointer())])


@intrinsic
def get_fpmode(typingctx):
    """The floating-point control word of this thread (MXCSR; 0 where inactive)."""
    sig = types.uint32()

    def codegen(context, builder, signature, args):
        if not ACTIVE:
            return ir.Constant(ir.IntType(32), 0)
        ptr = cgutils.alloca_once(builder, ir.IntType(32))
        _mxcsr_call(builder, "llvm.x86.sse.stmxcsr", ptr)
        return builder.load(ptr)

    return sig, codegen


@intrinsic
def set_fpmode(typingctx, mode):
    """Load ``mode`` into this thread's floating-point control word (no-op where inactive)."""
    sig = types.void(types.uint32)

    def codegen(context, builder, signature, args):
        if ACTIVE:
            ptr = cgutils.alloca_once(builder, ir.IntType(32))
            builder.store(args[0], ptr)
            _mxcsr_call(builder, "llvm.x86.sse.ldmxcsr", ptr)
        return context.get_dummy_value()

    return sig, codegen
