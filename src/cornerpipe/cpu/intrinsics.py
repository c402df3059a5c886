"""The numba intrinsics the CPU kernel is written with: integer arithmetic that stays at its own
width (numba widens arithmetic on small integers to 64 bits; LLVM would then put 4 pixels in a
256-bit register instead of 32), scratch arrays on the stack, and the few LLVM operations numba
does not offer (trailing zeros, an atomic claim of the next band, a fused multiply-add)."""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["add", "adds", "claim", "fma", "on_stack", "subs", "trailing_zeros", "umax", "umin",
           "umin_or_umax", "uncounted", "widen", "xor"]


def _call_intrinsic(builder, llvm_name, a, b):
    """LLVM's ``llvm_name`` intrinsic of two integers of one type, at that type's width."""
    kind = a.type
    function = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(kind, [kind, kind]), f"{llvm_name}.i{kind.width}")
    return builder.call(function, [a, b])


def _same_type_operation(llvm_name):
    @intrinsic
    def operation(typingctx, a, b):
        if not (isinstance(a, types.Integer) and a == b):
            return None

        def codegen(context, builder, signature, args):
            if llvm_name in ("add", "xor"):
                return getattr(builder, llvm_name)(*args)
            return _call_intrinsic(builder, llvm_name, *args)

        return a(a, b), codegen

    return operation


add = _same_type_operation("add")  # wraps around
xor = _same_type_operation("xor")
umin = _same_type_operation("llvm.umin")
umax = _same_type_operation("llvm.umax")
adds = _same_type_operation("llvm.uadd.sat")  # saturates at the type's maximum
subs = _same_type_operation("llvm.usub.sat")  # saturates at 0


@intrinsic
def umin_or_umax(typingctx, a, b, larger):
    """The smaller of a and b, or with ``larger`` the larger: one LLVM select, which LLVM folds
    where ``larger`` is a constant. An intrinsic rather than a function inlined by numba, whose
    inliner copies IR at every call site it inlines (numba issues #8989, #9245): the kernel's
    arcs of 9 take it at a hundred and more call sites, which made most of the first compile."""
    if not (isinstance(a, types.Integer) and a == b and isinstance(larger, types.Boolean)):
        return None

    def codegen(context, builder, signature, args):
        x, y, choose_larger = args
        return builder.select(choose_larger, _call_intrinsic(builder, "llvm.umax", x, y),
                              _call_intrinsic(builder, "llvm.umin", x, y))

    return a(a, b, larger), codegen


@intrinsic
def widen(typingctx, value):
    if value != types.uint8:
        return None

    def codegen(context, builder, signature, args):
        return builder.zext(args[0], ir.IntType(16))

    return types.uint16(value), codegen


@intrinsic
def on_stack(typingctx, length, dtype):
    """An uninitialised 1-D array of a constant ``length`` in the caller's stack frame: LLVM
    then knows that it overlaps no other array, and checks no overlap at run time. Never let
    it outlive the function."""
    if not (isinstance(length, types.IntegerLiteral) and isinstance(dtype, types.NumberClass)):
        return None
    array_type = types.Array(dtype.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        element = context.get_data_type(dtype.dtype)
        intp = context.get_value_type(types.intp)
        with builder.goto_entry_block():
            data = builder.alloca(element, size=ir.Constant(intp, length.literal_value))
            data.align = 64
        array = context.make_array(array_type)(context, builder)
        itemsize = ir.Constant(intp, context.get_abi_sizeof(element))
        context.populate_array(array, data=data, shape=[ir.Constant(intp, length.literal_value)],
                               strides=[itemsize], itemsize=itemsize, meminfo=None)
        return array._getvalue()

    return array_type(length, dtype), codegen


@intrinsic
def trailing_zeros(typingctx, word):
    if word != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        kind = args[0].type
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(kind, [kind, ir.IntType(1)]), "llvm.cttz.i64")
        return builder.call(function, [args[0], ir.Constant(ir.IntType(1), 0)])

    return types.uint64(word), codegen


@intrinsic
def uncounted(typingctx, array):
    """``array`` with no reference count (a null meminfo, as on_stack's arrays have): numba
    then adds no atomic operations where it passes it on (see _band). Only for an array that
    something else keeps alive while the result is in use."""
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        uncounted = context.make_array(signature.args[0])(context, builder, args[0])
        uncounted.meminfo = cgutils.get_null_value(uncounted.meminfo.type)
        return uncounted._getvalue()

    return array(array), codegen


@intrinsic
def claim(typingctx, counter):
    """Atomically counter[0] += 1; returns the value before."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.atomic_rmw("add", array.data, ir.Constant(ir.IntType(64), 1), "seq_cst")

    return types.int64(counter), codegen


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c of float32 values, rounded once (LLVM's fma: one instruction where the CPU
    has it, a correctly rounded library call where it has not)."""
    if not (a == b == c == types.float32):
        return None

    def codegen(context, builder, signature, args):
        kind = ir.FloatType()
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(kind, [kind, kind, kind]), "llvm.fma.f32")
        return builder.call(function, args)

    return types.float32(a, b, c), codegen
