"""The fast CPU path: the spec as a numba kernel, bit-exact with :mod:`cornerpipe.model`.

The image is processed row by row, in blocks of :data:`BLOCK` neighbouring pixels that LLVM
turns into vector instructions:

1. *Screening*: circle pixels 0, 4, 8 and 12 (the compass points). An arc of 9 or more
   contiguous circle pixels holds two neighbouring compass points, so a pixel without a
   bright (or dark) neighbouring pair is no corner for any arc length 9..16. The test only
   skips work; it never changes a result.
2. *Segment test* of the blocks that hold a screened pixel: the longest circular run of bright
   (dark) circle pixels (:func:`cornerpipe.spec.arc_test`).
3. *Scores* of the blocks that hold a corner, into a ring of score rows.
4. *Non-maximum suppression* of each corner of a row once the rows below it are scored.

Arcs of 9 pixels, those of both presets, have a shorter segment test and score of their own.

A large image is cut into bands of rows that the calling thread and helper threads claim one
by one; a band also scores the ``nms // 2`` rows beyond its edges, so that it needs nothing
from the others.

numba compiles the kernel once and keeps it on disk (``cache=True``); :func:`warm_up` loads
or compiles it and says how long that took.
"""

import functools
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.unsafe.ndarray import to_fixed_tuple

from . import spec
from .results import CornerMaps, Corners

__all__ = ["cpu_corners", "cpu_maps", "warm_up", "cache_state", "BLOCK", "THREADS",
           "PARALLEL_MIN_PIXELS", "BANDS_PER_THREAD", "MIN_BAND_ROWS", "OUTPUT_SHARE"]

#: Pixels per segment-test block: one 256-bit vector of bytes.
BLOCK = 32
#: Threads a large image runs on: numba's NUMBA_NUM_THREADS (by default, the CPUs).
THREADS = numba.config.NUMBA_NUM_THREADS
#: Images with fewer pixels than this run on the calling thread alone: a helper thread takes
#: tens of microseconds to start (milliseconds on a busy machine), about what a whole
#: 512 x 512 frame needs.
PARALLEL_MIN_PIXELS = 1 << 20
#: On more threads, an image is cut into this many bands per thread (of at least
#: MIN_BAND_ROWS rows), which each thread claims one by one: a thread that starts late, or
#: is slowed down by other work on the machine, just takes fewer.
BANDS_PER_THREAD = 4
MIN_BAND_ROWS = 32
#: The output array first has room for a corner at every OUTPUT_SHARE-th pixel.
OUTPUT_SHARE = 4

# The kernel unrolls the 16 circle pixels by hand and keeps the score rows padded by the
# widest NMS half-window.
assert len(spec.CIRCLE) == 16 and spec.RADIUS == 3
assert max(max(abs(dx), abs(dy)) for dx, dy in spec.CIRCLE) == spec.RADIUS
# Screening uses the compass points; an arc is a run of circularly contiguous circle indices.
assert [spec.CIRCLE[k] for k in (0, 4, 8, 12)] == [(0, -3), (3, 0), (0, 3), (-3, 0)]
assert all(arc == tuple((arc[0] + k) % 16 for k in range(len(arc))) for arc in spec.arcs(9))
_PAD = max(spec.NMS_SIZES) // 2
# Circle pixel k is row _ROW[k], column _COL[k] of its pixel's 7 x 7 window. As compile-time
# constants the columns become address displacements, and the 16 loads need only 7 row
# registers.
_ROW = tuple(dy + spec.RADIUS for _, dy in spec.CIRCLE)
_COL = tuple(np.uint64(dx + spec.RADIUS) for dx, _ in spec.CIRCLE)
_SCORE_CODES = {"sad": 0, "max-threshold": 1}
# A corner leaves the kernel as one int64: flat pixel index, survivor flag, score.
_SCORE_BITS = max(spec.SCORE_BITS.values())
_INDEX_SHIFT = _SCORE_BITS + 1


# --- integer lanes -------------------------------------------------------------------------
# numba widens arithmetic on small integers to 64 bits; LLVM would then put 4 pixels in a
# 256-bit register instead of 32. These keep same-type arithmetic at its own width.

def _same_type_operation(llvm_name):
    @intrinsic
    def operation(typingctx, a, b):
        if not (isinstance(a, types.Integer) and a == b):
            return None

        def codegen(context, builder, signature, args):
            if llvm_name in ("add", "xor"):
                return getattr(builder, llvm_name)(*args)
            kind = args[0].type
            function = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(kind, [kind, kind]),
                f"{llvm_name}.i{kind.width}")
            return builder.call(function, args)

        return a(a, b), codegen

    return operation


_add = _same_type_operation("add")  # wraps around
_xor = _same_type_operation("xor")
_umin = _same_type_operation("llvm.umin")
_umax = _same_type_operation("llvm.umax")
_adds = _same_type_operation("llvm.uadd.sat")  # saturates at the type's maximum
_subs = _same_type_operation("llvm.usub.sat")  # saturates at 0


@intrinsic
def _on_stack(typingctx, length, dtype):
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
def _trailing_zeros(typingctx, word):
    if word != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        kind = args[0].type
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(kind, [kind, ir.IntType(1)]), "llvm.cttz.i64")
        return builder.call(function, [args[0], ir.Constant(ir.IntType(1), 0)])

    return types.uint64(word), codegen


# --- the kernel ----------------------------------------------------------------------------
# A pixel is addressed in the flattened image by the flat index of the top-left corner of its
# 7 x 7 window. Indices are unsigned so that numba adds no negative-index test and LLVM
# vectorises the loops over a block. The helpers below take single pixels' values; the loops
# over the image are all in _band (see there why).

@functools.cache
def _window_offsets(width):
    """The flat offsets of the 16 circle pixels from their window's top-left corner."""
    r = spec.RADIUS
    offsets = np.array([(dy + r) * width + (dx + r) for dx, dy in spec.CIRCLE], dtype=np.uint64)
    offsets.setflags(write=False)
    return offsets


@njit(cache=True)
def _run_step(v, hi, lo, state):
    """One circle pixel of the run count: per polarity the current run, the longest run, the
    leading run and whether every pixel so far qualified."""
    run_b, long_b, lead_b, all_b, run_d, long_d, lead_d, all_d = state
    one = np.uint8(1)
    zero = np.uint8(0)
    bright = v > hi
    dark = v < lo
    run_b = _add(run_b, one) if bright else zero
    run_d = _add(run_d, one) if dark else zero
    all_b = all_b & bright
    all_d = all_d & dark
    lead_b = _add(lead_b, one) if all_b else lead_b
    lead_d = _add(lead_d, one) if all_d else lead_d
    return (run_b, _umax(long_b, run_b), lead_b, all_b,
            run_d, _umax(long_d, run_d), lead_d, all_d)


@njit(cache=True)
def _gather(flat, i, rows):
    """The 16 circle pixels of the pixel whose window starts at flat index i; ``rows`` are the
    flat offsets of the window's 7 rows."""
    return (flat[i + rows[_ROW[0]] + _COL[0]], flat[i + rows[_ROW[1]] + _COL[1]],
            flat[i + rows[_ROW[2]] + _COL[2]], flat[i + rows[_ROW[3]] + _COL[3]],
            flat[i + rows[_ROW[4]] + _COL[4]], flat[i + rows[_ROW[5]] + _COL[5]],
            flat[i + rows[_ROW[6]] + _COL[6]], flat[i + rows[_ROW[7]] + _COL[7]],
            flat[i + rows[_ROW[8]] + _COL[8]], flat[i + rows[_ROW[9]] + _COL[9]],
            flat[i + rows[_ROW[10]] + _COL[10]], flat[i + rows[_ROW[11]] + _COL[11]],
            flat[i + rows[_ROW[12]] + _COL[12]], flat[i + rows[_ROW[13]] + _COL[13]],
            flat[i + rows[_ROW[14]] + _COL[14]], flat[i + rows[_ROW[15]] + _COL[15]])


@njit(cache=True)
def _gather_at(flat, i, o):
    """The 16 pixels at flat index i plus the 16 offsets o."""
    o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14, o15 = o
    return (flat[i + o0], flat[i + o1], flat[i + o2], flat[i + o3], flat[i + o4],
            flat[i + o5], flat[i + o6], flat[i + o7], flat[i + o8], flat[i + o9],
            flat[i + o10], flat[i + o11], flat[i + o12], flat[i + o13], flat[i + o14],
            flat[i + o15])


@njit(cache=True, inline="always")
def _segment_test(v, p, t8, n8):
    """1 if the circle values v have a circular run of at least n8 pixels brighter than
    p + t8, 2 if of pixels darker than p - t8, else 0 (never both: 2 * 9 > 16)."""
    hi = _adds(p, t8)
    lo = _subs(p, t8)
    zero = np.uint8(0)
    s = (zero, zero, zero, True, zero, zero, zero, True)
    s = _run_step(v[0], hi, lo, s)
    s = _run_step(v[1], hi, lo, s)
    s = _run_step(v[2], hi, lo, s)
    s = _run_step(v[3], hi, lo, s)
    s = _run_step(v[4], hi, lo, s)
    s = _run_step(v[5], hi, lo, s)
    s = _run_step(v[6], hi, lo, s)
    s = _run_step(v[7], hi, lo, s)
    s = _run_step(v[8], hi, lo, s)
    s = _run_step(v[9], hi, lo, s)
    s = _run_step(v[10], hi, lo, s)
    s = _run_step(v[11], hi, lo, s)
    s = _run_step(v[12], hi, lo, s)
    s = _run_step(v[13], hi, lo, s)
    s = _run_step(v[14], hi, lo, s)
    s = _run_step(v[15], hi, lo, s)
    run_b, long_b, lead_b, _, run_d, long_d, lead_d, _ = s
    # The run through pixel 15 -> pixel 0 is the last run plus the leading one. (When all 16
    # qualify, that sum counts them twice; the longest run is 16 anyway.)
    dark = np.uint8(_umax(long_d, _add(run_d, lead_d)) >= n8)
    return np.uint8(_umax(long_b, _add(run_b, lead_b)) >= n8) | _add(dark, dark)


@njit(cache=True)
def _count_step(v, hi, lo, state):
    """One circle pixel of the run count: per polarity the current and the longest run."""
    run_b, long_b, run_d, long_d = state
    one = np.uint8(1)
    zero = np.uint8(0)
    run_b = _add(run_b, one) if v > hi else zero
    run_d = _add(run_d, one) if v < lo else zero
    return run_b, _umax(long_b, run_b), run_d, _umax(long_d, run_d)


@njit(cache=True, inline="always")
def _segment_test_9(v, p, t8):
    """_segment_test for arcs of 9: the longest run over pixels 0..15 and then 0..7 again,
    which holds every arc of 9, also those that wrap past pixel 15."""
    hi = _adds(p, t8)
    lo = _subs(p, t8)
    zero = np.uint8(0)
    s = (zero, zero, zero, zero)
    s = _count_step(v[0], hi, lo, s)
    s = _count_step(v[1], hi, lo, s)
    s = _count_step(v[2], hi, lo, s)
    s = _count_step(v[3], hi, lo, s)
    s = _count_step(v[4], hi, lo, s)
    s = _count_step(v[5], hi, lo, s)
    s = _count_step(v[6], hi, lo, s)
    s = _count_step(v[7], hi, lo, s)
    s = _count_step(v[8], hi, lo, s)
    s = _count_step(v[9], hi, lo, s)
    s = _count_step(v[10], hi, lo, s)
    s = _count_step(v[11], hi, lo, s)
    s = _count_step(v[12], hi, lo, s)
    s = _count_step(v[13], hi, lo, s)
    s = _count_step(v[14], hi, lo, s)
    s = _count_step(v[15], hi, lo, s)
    s = _count_step(v[0], hi, lo, s)
    s = _count_step(v[1], hi, lo, s)
    s = _count_step(v[2], hi, lo, s)
    s = _count_step(v[3], hi, lo, s)
    s = _count_step(v[4], hi, lo, s)
    s = _count_step(v[5], hi, lo, s)
    s = _count_step(v[6], hi, lo, s)
    s = _count_step(v[7], hi, lo, s)
    nine = np.uint8(9)
    dark = np.uint8(s[3] >= nine)
    return np.uint8(s[1] >= nine) | _add(dark, dark)


@intrinsic
def _widen(typingctx, value):
    if value != types.uint8:
        return None

    def codegen(context, builder, signature, args):
        return builder.zext(args[0], ir.IntType(16))

    return types.uint16(value), codegen


@njit(cache=True)
def _margins(v, p, flip):
    """max(v - p, 0) for the 16 circle values v, on pixels xor-ed with ``flip`` (255 turns
    p - v into the inverted image's v - p)."""
    p = _xor(p, flip)
    return (_subs(_xor(v[0], flip), p), _subs(_xor(v[1], flip), p),
            _subs(_xor(v[2], flip), p), _subs(_xor(v[3], flip), p),
            _subs(_xor(v[4], flip), p), _subs(_xor(v[5], flip), p),
            _subs(_xor(v[6], flip), p), _subs(_xor(v[7], flip), p),
            _subs(_xor(v[8], flip), p), _subs(_xor(v[9], flip), p),
            _subs(_xor(v[10], flip), p), _subs(_xor(v[11], flip), p),
            _subs(_xor(v[12], flip), p), _subs(_xor(v[13], flip), p),
            _subs(_xor(v[14], flip), p), _subs(_xor(v[15], flip), p))


@njit(cache=True)
def _sum(m):
    """The 16 uint8 terms summed as uint16."""
    return _add(_add(_add(_add(_widen(m[0]), _widen(m[1])), _add(_widen(m[2]), _widen(m[3]))),
                     _add(_add(_widen(m[4]), _widen(m[5])), _add(_widen(m[6]), _widen(m[7])))),
                _add(_add(_add(_widen(m[8]), _widen(m[9])), _add(_widen(m[10]), _widen(m[11]))),
                     _add(_add(_widen(m[12]), _widen(m[13])),
                          _add(_widen(m[14]), _widen(m[15])))))


# Windows of circle pixels by doubling: _join(a, k)[i] = min(a[i], a[i + k]) (indices mod 16)
# turns the minima of the windows of length k starting at each i into those of length 2k.

@njit(cache=True, inline="always")
def _join(a, k):
    return (_umin(a[0], a[k & 15]), _umin(a[1], a[(1 + k) & 15]),
            _umin(a[2], a[(2 + k) & 15]), _umin(a[3], a[(3 + k) & 15]),
            _umin(a[4], a[(4 + k) & 15]), _umin(a[5], a[(5 + k) & 15]),
            _umin(a[6], a[(6 + k) & 15]), _umin(a[7], a[(7 + k) & 15]),
            _umin(a[8], a[(8 + k) & 15]), _umin(a[9], a[(9 + k) & 15]),
            _umin(a[10], a[(10 + k) & 15]), _umin(a[11], a[(11 + k) & 15]),
            _umin(a[12], a[(12 + k) & 15]), _umin(a[13], a[(13 + k) & 15]),
            _umin(a[14], a[(14 + k) & 15]), _umin(a[15], a[(15 + k) & 15]))


@njit(cache=True, inline="always")
def _windows_of_8(m):
    """The minima of the 8 circularly consecutive values from each index."""
    return _join(_join(_join(m, 1), 2), 4)


@njit(cache=True)
def _best_union(a, b):
    """max over i of min(a[i], b[i])."""
    return _umax(_umax(_umax(_umax(_umin(a[0], b[0]), _umin(a[1], b[1])),
                             _umax(_umin(a[2], b[2]), _umin(a[3], b[3]))),
                       _umax(_umax(_umin(a[4], b[4]), _umin(a[5], b[5])),
                             _umax(_umin(a[6], b[6]), _umin(a[7], b[7])))),
                 _umax(_umax(_umax(_umin(a[8], b[8]), _umin(a[9], b[9])),
                             _umax(_umin(a[10], b[10]), _umin(a[11], b[11]))),
                       _umax(_umax(_umin(a[12], b[12]), _umin(a[13], b[13])),
                             _umax(_umin(a[14], b[14]), _umin(a[15], b[15])))))


@njit(cache=True, inline="always")
def _score_sad(v, p, t8):
    """Kraft 2008 eq. 1. Over the bright x, I_x - I_p - t is max(I_x - hi, 0) with
    hi = I_p + t (saturated: no x is bright when hi passes 255); likewise over the dark x."""
    bright = _sum(_margins(v, _adds(p, t8), np.uint8(0)))
    dark = _sum(_margins(v, _subs(p, t8), np.uint8(255)))
    return _umax(bright, dark)


@njit(cache=True, inline="always")
def _best_margin(v, w, p, flag):
    """For a corner of polarity ``flag`` (1 bright, 2 dark): its best arc's smallest margin
    (OpenCV's score is that minus 1).

    An arc of n = 8 + s pixels starting at i is the union of the windows of 8 starting at i
    and at i + s: w holds the circle values rotated by s, so the same doubling over it gives
    the second window. Arcs of the other polarity cannot beat the corner's (p would be a corner
    of both), and margins saturated at 0 leave the best arc (margins > t >= 0) as it is and
    every other arc at most t.
    """
    flip = np.uint8(255) if flag == 2 else np.uint8(0)
    return _best_union(_windows_of_8(_margins(v, p, flip)), _windows_of_8(_margins(w, p, flip)))


@njit(cache=True, inline="always")
def _best_margin_9(v, p, flag):
    """_best_margin for arcs of 9: the window of 8 starting at i plus pixel i + 8."""
    flip = np.uint8(255) if flag == 2 else np.uint8(0)
    m = _margins(v, p, flip)
    after = (m[8], m[9], m[10], m[11], m[12], m[13], m[14], m[15],
             m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7])
    return _best_union(_windows_of_8(m), after)


@njit(cache=True)
def _band(flat, height, width, xlim, t, n, kind, nms, keep, offsets, y0, y1, all_corners,
          out, start, stop):
    """The corners of rows y0..y1-1 in raster order into out[start:stop] (only the survivors
    of NMS unless ``all_corners``), each packed into one int64 (see _unpack); returns how many
    there are, also when they did not all fit. Pixels at x >= 3 + xlim are never corners (they
    pad an image narrower than a block).

    The loops are all in this one function: numba counts the references to the arrays that a
    call passes (atomic operations, at every call), which costs more than a call for one block
    does.
    """
    half = nms // 2
    ring = 2 * half + 1
    count = width - 6
    nblocks = (count + BLOCK - 1) // BLOCK
    w64 = np.uint64(width)
    rows = (np.uint64(0), w64, np.uint64(2) * w64, np.uint64(3) * w64, np.uint64(4) * w64,
            np.uint64(5) * w64, np.uint64(6) * w64)
    centre = rows[3] + np.uint64(3)
    north = rows[_ROW[0]] + _COL[0]
    east = rows[_ROW[4]] + _COL[4]
    south = rows[_ROW[8]] + _COL[8]
    west = rows[_ROW[12]] + _COL[12]
    # The circle rotated by n - 8 (see _best_margin).
    rotated = np.empty(16, dtype=np.uint64)
    for k in range(16):
        rotated[k] = offsets[(k + n - 8) % 16]
    shifted = to_fixed_tuple(rotated, 16)
    t8 = np.uint8(t)
    n8 = np.uint8(n)
    # One block's segment test results, and its scores before they go to the score row.
    result = _on_stack(BLOCK, np.uint8)
    result_words = result.view(np.uint64)
    sums = _on_stack(BLOCK, np.uint16)
    arcs = _on_stack(BLOCK, np.uint8)
    # BLOCK, but not known to the compiler: it unrolls a loop over a constant 32 pixels into
    # scalar code before it could vectorise it.
    lanes = np.uint64(min(BLOCK, count))
    screened_blocks = np.zeros(nblocks, dtype=np.int64)
    # A ring of score rows (0 = no corner), padded so that no NMS window leaves its row, and
    # each row's corner columns in raster order.
    stride = width + 2 * _PAD
    scores = np.zeros(ring * stride, dtype=np.uint16)
    columns = np.zeros((ring, width), dtype=np.int64)
    corners = np.zeros(ring, dtype=np.int64)
    written = start
    for r in range(y0 - half, y1 + half):
        slot = r % ring
        scores[slot * stride:(slot + 1) * stride] = 0
        corners[slot] = 0
        if 3 <= r < height - 3:
            top = np.uint64(r - 3) * w64
            row = np.uint64(slot * stride + _PAD + 3)  # the score of pixel x is at row + x - 3
            # Blocks are as wide as the vectors, and the last block ends at the row's end and
            # overlaps the one before it (whose results it recomputes, identically), so that
            # no loop has a scalar remainder.
            # Screening: the blocks that hold a screened pixel, listed without a branch (which
            # would be mispredicted often).
            listed = 0
            for block in range(nblocks):
                x0 = np.uint64(min(block * BLOCK, count - BLOCK))
                screened = False
                for j in range(np.uint64(BLOCK)):
                    i = top + x0 + j
                    p = flat[i + centre]
                    hi = _adds(p, t8)
                    lo = _subs(p, t8)
                    a, b = flat[i + north], flat[i + east]
                    c, d = flat[i + south], flat[i + west]
                    bright = ((a > hi) | (c > hi)) & ((b > hi) | (d > hi))
                    dark = ((a < lo) | (c < lo)) & ((b < lo) | (d < lo))
                    screened = screened | bright | dark
                screened_blocks[listed] = block
                listed += screened
            for k in range(listed):
                block = screened_blocks[k]
                x0 = np.uint64(min(block * BLOCK, count - BLOCK))
                # The segment test.
                if n == 9:
                    for j in range(np.uint64(BLOCK)):
                        i = top + x0 + j
                        result[j] = _segment_test_9(_gather(flat, i, rows), flat[i + centre], t8)
                else:
                    for j in range(np.uint64(BLOCK)):
                        i = top + x0 + j
                        result[j] = _segment_test(_gather(flat, i, rows), flat[i + centre], t8,
                                                  n8)
                if xlim < count:
                    for j in range(max(xlim - np.int64(x0), 0), BLOCK):
                        result[j] = 0
                if (result_words[0] | result_words[1] | result_words[2] | result_words[3]) == 0:
                    continue
                # The scores into the score row, 0 for the pixels that are no corners. (OpenCV's
                # fits 8 bits: its loop keeps 32 pixels a vector if it leaves it so.)
                if kind == 0:
                    for j in range(np.uint64(BLOCK)):
                        i = top + x0 + j
                        sums[j] = _score_sad(_gather(flat, i, rows), flat[i + centre], t8)
                    for j in range(lanes):
                        scores[row + x0 + j] = sums[j] if result[j] else np.uint16(0)
                else:
                    if n == 9:
                        for j in range(np.uint64(BLOCK)):
                            i = top + x0 + j
                            arcs[j] = _best_margin_9(_gather(flat, i, rows), flat[i + centre],
                                                     result[j])
                    else:
                        for j in range(np.uint64(BLOCK)):
                            i = top + x0 + j
                            arcs[j] = _best_margin(_gather(flat, i, rows),
                                                   _gather_at(flat, i, shifted),
                                                   flat[i + centre], result[j])
                    for j in range(lanes):
                        score = _add(np.uint16(arcs[j]), np.uint16(65535))  # minus 1
                        scores[row + x0 + j] = score if result[j] else np.uint16(0)
                # The corners' columns: the block's own pixels only (the last block's first
                # pixels are its predecessor's).
                first = block * BLOCK - np.int64(x0)
                for q in range(BLOCK // 8):
                    word = result_words[q]
                    while word:
                        j = q * 8 + np.int64(_trailing_zeros(word) >> np.uint64(3))
                        word &= word - np.uint64(1)
                        if j >= first:
                            columns[slot, corners[slot]] = 3 + np.int64(x0) + j
                            corners[slot] += 1
        # Non-maximum suppression of the row whose window is now scored.
        q = r - half
        if q < y0:
            continue
        middle = q % ring
        row = np.uint64(middle * stride + _PAD)
        for c in range(corners[middle]):
            x = columns[middle, c]
            score = scores[row + np.uint64(x)]
            # The largest score of the window around (q, x), not counting (q, x), as a tree
            # of maxima.
            best = np.uint16(0)
            if half == 1:
                above = np.uint64(((q - 1) % 3) * stride + _PAD - 1 + x)
                level = np.uint64(middle * stride + _PAD - 1 + x)
                below = np.uint64(((q + 1) % 3) * stride + _PAD - 1 + x)
                best = _umax(_umax(_umax(scores[above], scores[above + 1]),
                                   _umax(scores[above + 2], scores[level])),
                             _umax(_umax(scores[level + 2], scores[below]),
                                   _umax(scores[below + 1], scores[below + 2])))
            elif half == 2:
                for d in range(5):
                    window = np.uint64(((q - 2 + d) % 5) * stride + _PAD - 2 + x)
                    sides = _umax(_umax(scores[window], scores[window + 1]),
                                  _umax(scores[window + 3], scores[window + 4]))
                    best = _umax(best, sides if d == 2 else _umax(sides, scores[window + 2]))
            survivor = nms == 0 or (score >= best if keep else score > best)
            # Written whether it is kept or not: a branch on that would be mispredicted often.
            if written < stop:
                out[written] = (((np.int64(q) * width + x) << _INDEX_SHIFT)
                                | (np.int64(survivor) << _SCORE_BITS) | np.int64(score))
            written += survivor | all_corners
    return written - start


@intrinsic
def _claim(typingctx, counter):
    """Atomically counter[0] += 1; returns the value before."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.atomic_rmw("add", array.data, ir.Constant(ir.IntType(64), 1), "seq_cst")

    return types.int64(counter), codegen


@njit(cache=True)
def _band_rows(height, n_bands, b):
    """The first row of band b when the interior rows are cut into n_bands bands."""
    return 3 + (height - 6) * b // n_bands


@njit(cache=True)
def _band_room(height, width, n_bands, share, b):
    """Where band b's corners go in the output array: 1 / share of its pixels' worth."""
    return (_band_rows(height, n_bands, b) - 3) * (width - 6) // share


@njit(cache=True, nogil=True)
def _detect_bands(flat, height, width, xlim, t, n, kind, nms, keep, offsets, all_corners,
                  n_bands, share, counts, out):
    """Detect the bands of rows not yet claimed, one at a time, until none is left; every
    thread working on the image runs this. counts[0] counts the claims; band b writes its
    corners to out[_band_room(.., b):_band_room(.., b + 1)] and their number to counts[1 + b]."""
    while True:
        b = _claim(counts)
        if b >= n_bands:
            return
        counts[1 + b] = _band(flat, height, width, xlim, t, n, kind, nms, keep, offsets,
                              _band_rows(height, n_bands, b), _band_rows(height, n_bands, b + 1),
                              all_corners, out, _band_room(height, width, n_bands, share, b),
                              _band_room(height, width, n_bands, share, b + 1))


@njit(cache=True)
def _overflowed(height, width, n_bands, share, counts):
    for b in range(n_bands):
        room = (_band_room(height, width, n_bands, share, b + 1)
                - _band_room(height, width, n_bands, share, b))
        if counts[1 + b] > room:
            return True
    return False


@njit(cache=True)
def _unpack(height, width, n_bands, share, counts, out):
    """x, y, score and survivor flag of every corner of every band, in raster order."""
    total = counts[1:].sum()
    xs = np.empty(total, dtype=np.int32)
    ys = np.empty(total, dtype=np.int32)
    scores = np.empty(total, dtype=np.int32)
    survivors = np.empty(total, dtype=np.bool_)
    k = 0
    for b in range(n_bands):
        start = _band_room(height, width, n_bands, share, b)
        for i in range(start, start + counts[1 + b]):
            index = out[i] >> _INDEX_SHIFT
            ys[k] = index // width
            xs[k] = index % width
            scores[k] = out[i] & ((1 << _SCORE_BITS) - 1)
            survivors[k] = (out[i] >> _SCORE_BITS) & 1
            k += 1
    return xs, ys, scores, survivors


# --- the Python side -----------------------------------------------------------------------

_helpers = None
_helpers_lock = threading.Lock()


def _forget_helpers():
    global _helpers
    _helpers = None  # a forked child has none of its parent's threads


os.register_at_fork(after_in_child=_forget_helpers)


def _helper_pool(threads):
    global _helpers
    with _helpers_lock:
        if _helpers is None:
            _helpers = ThreadPoolExecutor(max_workers=threads - 1,
                                          thread_name_prefix="cornerpipe-cpu")
        return _helpers


def _run(image, params, all_corners):
    height, width = image.shape
    xlim = width - 6
    if width < BLOCK + 6:
        # Narrower than a block: pad on the right. The padding's pixels are never corners, and
        # the image's own pixels never look at them.
        padded = np.zeros((height, BLOCK + 6), dtype=np.uint8)
        padded[:, :width] = image
        image, width = padded, BLOCK + 6
    threads = THREADS
    n_bands = 1
    if threads > 1 and height * width >= PARALLEL_MIN_PIXELS:
        n_bands = max(1, min(BANDS_PER_THREAD * threads, (height - 6) // MIN_BAND_ROWS))
    # Read-only, whatever the caller's array is: one compiled signature for all.
    flat = np.ascontiguousarray(image).reshape(-1).view()
    flat.flags.writeable = False
    args = (flat, height, width, xlim, params.threshold, params.arc_length,
            _SCORE_CODES[params.score], params.nms, params.nms_ties == "keep",
            _window_offsets(width), all_corners, n_bands)
    # Room for a corner at every OUTPUT_SHARE-th pixel (real images have far fewer), or at
    # every pixel if that was not enough.
    share = OUTPUT_SHARE
    counts, out = _detect_on_threads(args, height, width, n_bands, share, threads)
    if _overflowed(height, width, n_bands, share, counts):
        share = 1
        counts, out = _detect_on_threads(args, height, width, n_bands, share, threads)
    return _unpack(height, width, n_bands, share, counts, out)


def _detect_on_threads(args, height, width, n_bands, share, threads):
    """Run _detect_bands(*args, share, counts, out) on this thread and, for more than one
    band, on helper threads; returns counts and out."""
    counts = np.zeros(1 + n_bands, dtype=np.int64)
    out = np.empty((height - 6) * (width - 6) // share, dtype=np.int64)
    args = args + (share, counts, out)
    helpers = []
    if n_bands > 1:
        pool = _helper_pool(threads)
        helpers = [pool.submit(_detect_bands, *args) for _ in range(min(threads, n_bands) - 1)]
    _detect_bands(*args)
    # Bands are claimed one at a time, so once this thread finds none left only the helpers
    # that did start can still be busy; the others never run.
    for helper in helpers:
        if not helper.cancel():
            helper.result()
    return counts, out


def cpu_corners(image, params):
    """Corners after NMS of a checked ``image``, as :class:`Corners`."""
    height, width = image.shape
    xs, ys, scores, _ = _run(image, params, False)
    return Corners(x=xs, y=ys, score=scores, width=width, height=height, params=params)


def cpu_maps(image, params):
    """Per-pixel corner flag, score and NMS survivor flag of a checked ``image``, exactly as
    :func:`cornerpipe.model.reference_maps` gives them."""
    xs, ys, scores, survivors = _run(image, params, True)
    corner = np.zeros(image.shape, dtype=bool)
    score = np.zeros(image.shape, dtype=np.int32)
    survivor = np.zeros(image.shape, dtype=bool)
    corner[ys, xs] = True
    score[ys, xs] = scores
    survivor[ys[survivors], xs[survivors]] = True
    return CornerMaps(corner=corner, score=score, survivor=survivor, params=params)


def warm_up():
    """Compile the kernels, or load them from numba's disk cache; returns the seconds taken.

    The first detection in a process pays this anyway; calling it first keeps it out of a
    measurement. Compiling happens once per machine (and again when this file changes): numba
    keeps the result in ``__pycache__`` beside this file, or under the user's cache directory
    when that is not writable (``NUMBA_CACHE_DIR`` chooses another place).
    """
    begin = time.perf_counter()
    cpu_corners(np.zeros((7, 7), dtype=np.uint8), spec.resolve_params(0))
    return time.perf_counter() - begin


def cache_state():
    """Where numba keeps the compiled kernels, and whether this process loaded them from there
    (False when it compiled them, or has not run them yet)."""
    kernels = (_detect_bands, _overflowed, _unpack)
    loaded = all(k.stats.cache_hits and not k.stats.cache_misses for k in kernels)
    return _detect_bands.stats.cache_path, loaded
