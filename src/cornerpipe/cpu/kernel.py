"""The CPU path's numba kernel: the spec, bit-exact with :mod:`cornerpipe.model`.

The image is processed row by row, in blocks of :data:`BLOCK` neighbouring pixels that LLVM
turns into vector instructions, in four phases:

1. *Screening* (:func:`_screen`): circle pixels 0, 4, 8 and 12 (the compass points). An arc of
   9 or more contiguous circle pixels holds two neighbouring compass points, so a pixel without
   a bright (or dark) neighbouring pair is no candidate for any arc length 9..16. The test only
   skips work; it never changes a result.
2. *Segment test* (:func:`_test_block`) of the blocks that hold a screened pixel: the longest
   circular run of bright (dark) circle pixels (:func:`cornerpipe.spec.arc_test`).
3. *Scores* (:func:`_score_block`) of the blocks that hold a candidate, into a ring of score
   rows, and the candidates' columns (:func:`_list_candidates`).
4. *Non-maximum suppression* (:func:`_suppress_row`) of each candidate of a row once the rows
   below it are scored.

Arcs of 9 pixels, those of both presets, have a segment test of their own
(:func:`_segment_test_9`), which gives the max-threshold score's margin as well: phase 3 then
only copies it.

:func:`detect_bands` cuts the image into bands of rows that every thread working on it claims
one by one (:mod:`cornerpipe.cpu.driver` starts the threads); a band also scores the
``nms // 2`` rows beyond its edges, so that it needs nothing from the others.
"""

import numpy as np
from numba import njit

from .. import spec
from .intrinsics import (
    add,
    adds,
    claim,
    on_stack,
    subs,
    trailing_zeros,
    umax,
    umin,
    umin_or_umax,
    uncounted,
    widen,
    xor,
)

__all__ = ["BLOCK", "RADIUS", "WINDOW", "SAD", "MAX_THRESHOLD", "SCORE_KINDS", "detect_bands",
           "overflowed", "unpack"]

#: Pixels per segment-test block: one 256-bit vector of bytes.
BLOCK = 32
RADIUS = spec.RADIUS
#: The side of a pixel's window, the square that holds its circle.
WINDOW = 2 * RADIUS + 1
#: The score as the kernel takes it: its index in spec.SCORES.
SCORE_KINDS = {name: kind for kind, name in enumerate(spec.SCORES)}
SAD = SCORE_KINDS["sad"]
MAX_THRESHOLD = SCORE_KINDS["max-threshold"]

# The kernel unrolls the 16 circle pixels by hand and keeps the score rows padded by the
# widest NMS half-window.
assert len(spec.CIRCLE) == 16 and spec.RADIUS == 3
assert max(max(abs(dx), abs(dy)) for dx, dy in spec.CIRCLE) == spec.RADIUS
# Screening uses the compass points; an arc is a run of circularly contiguous circle indices.
assert [spec.CIRCLE[k] for k in (0, 4, 8, 12)] == [(0, -3), (3, 0), (0, 3), (-3, 0)]
assert all(arc == tuple((arc[0] + k) % 16 for k in range(len(arc))) for arc in spec.arcs(9))
_PAD = max(spec.NMS_SIZES) // 2
# Circle pixel k is row _ROW[k], column _COL[k] of its pixel's WINDOW x WINDOW window.
_ROW = tuple(np.uint64(dy + RADIUS) for _, dy in spec.CIRCLE)
_COL = tuple(np.uint64(dx + RADIUS) for dx, _ in spec.CIRCLE)
# A candidate leaves the kernel as one int64: flat pixel index, corner flag (after NMS), score.
_SCORE_BITS = max(spec.SCORE_BITS.values())
_INDEX_SHIFT = _SCORE_BITS + 1


# --- one pixel -----------------------------------------------------------------------------
# A pixel is addressed in the flattened image by the flat index of the top-left corner of its
# window. Indices are unsigned so that numba adds no negative-index test and LLVM vectorises
# the loops over a block.
#
# The helpers that take a pixel's 16 circle values (a tuple) spell out all 16 by hand, on
# purpose: numba indexes a tuple with a loop's counter through a switch over the elements,
# after which LLVM neither unrolls that loop nor vectorises the loop over a block's pixels
# around it (a loop over the 16 steps of _segment_test made the kernel 13 times slower).

@njit(cache=True, inline="always")
def _rotate(a, k):
    """The 16 values a[k], a[k + 1], ..., a[k + 15] (indices mod 16)."""
    return (a[k & 15], a[(k + 1) & 15], a[(k + 2) & 15], a[(k + 3) & 15], a[(k + 4) & 15],
            a[(k + 5) & 15], a[(k + 6) & 15], a[(k + 7) & 15], a[(k + 8) & 15],
            a[(k + 9) & 15], a[(k + 10) & 15], a[(k + 11) & 15], a[(k + 12) & 15],
            a[(k + 13) & 15], a[(k + 14) & 15], a[(k + 15) & 15])


@njit(cache=True, inline="always")
def _gather(flat, i, width, rows, columns):
    """The 16 circle pixels of the pixel whose window starts at flat index i: pixel k is in
    row rows[k] and column columns[k] of the window. With the constant _ROW and _COL the
    columns become address displacements, and the 16 loads need only 7 row registers."""
    return (flat[i + rows[0] * width + columns[0]], flat[i + rows[1] * width + columns[1]],
            flat[i + rows[2] * width + columns[2]], flat[i + rows[3] * width + columns[3]],
            flat[i + rows[4] * width + columns[4]], flat[i + rows[5] * width + columns[5]],
            flat[i + rows[6] * width + columns[6]], flat[i + rows[7] * width + columns[7]],
            flat[i + rows[8] * width + columns[8]], flat[i + rows[9] * width + columns[9]],
            flat[i + rows[10] * width + columns[10]], flat[i + rows[11] * width + columns[11]],
            flat[i + rows[12] * width + columns[12]], flat[i + rows[13] * width + columns[13]],
            flat[i + rows[14] * width + columns[14]], flat[i + rows[15] * width + columns[15]])


@njit(cache=True)
def _run_step(v, hi, lo, state):
    """One circle pixel of the run count: per polarity the current run, the longest run, the
    leading run and whether every pixel so far qualified."""
    run_b, long_b, lead_b, all_b, run_d, long_d, lead_d, all_d = state
    one = np.uint8(1)
    zero = np.uint8(0)
    bright = v > hi
    dark = v < lo
    run_b = add(run_b, one) if bright else zero
    run_d = add(run_d, one) if dark else zero
    all_b = all_b & bright
    all_d = all_d & dark
    lead_b = add(lead_b, one) if all_b else lead_b
    lead_d = add(lead_d, one) if all_d else lead_d
    return (run_b, umax(long_b, run_b), lead_b, all_b,
            run_d, umax(long_d, run_d), lead_d, all_d)


@njit(cache=True, inline="always")
def _segment_test(v, p, t8, n8):
    """1 if the circle values v have a circular run of at least n8 pixels brighter than
    p + t8, 2 if of pixels darker than p - t8, else 0 (never both: 2 * 9 > 16)."""
    hi = adds(p, t8)
    lo = subs(p, t8)
    zero = np.uint8(0)
    s = (zero, zero, zero, True, zero, zero, zero, True)
    # Unrolled by hand, so that LLVM vectorises the loop around it (see "one pixel" above).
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
    dark = np.uint8(umax(long_d, add(run_d, lead_d)) >= n8)
    return np.uint8(umax(long_b, add(run_b, lead_b)) >= n8) | add(dark, dark)


@njit(cache=True)
def _margins(v, p, flip):
    """max(v - p, 0) for the 16 circle values v, on pixels xor-ed with ``flip`` (255 turns
    p - v into the inverted image's v - p)."""
    p = xor(p, flip)
    return (subs(xor(v[0], flip), p), subs(xor(v[1], flip), p),
            subs(xor(v[2], flip), p), subs(xor(v[3], flip), p),
            subs(xor(v[4], flip), p), subs(xor(v[5], flip), p),
            subs(xor(v[6], flip), p), subs(xor(v[7], flip), p),
            subs(xor(v[8], flip), p), subs(xor(v[9], flip), p),
            subs(xor(v[10], flip), p), subs(xor(v[11], flip), p),
            subs(xor(v[12], flip), p), subs(xor(v[13], flip), p),
            subs(xor(v[14], flip), p), subs(xor(v[15], flip), p))


@njit(cache=True)
def _sum(m):
    """The 16 uint8 terms summed as uint16."""
    return add(add(add(add(widen(m[0]), widen(m[1])), add(widen(m[2]), widen(m[3]))),
                     add(add(widen(m[4]), widen(m[5])), add(widen(m[6]), widen(m[7])))),
                add(add(add(widen(m[8]), widen(m[9])), add(widen(m[10]), widen(m[11]))),
                     add(add(widen(m[12]), widen(m[13])),
                          add(widen(m[14]), widen(m[15])))))


# Windows of circle pixels by doubling: _join(a, k)[i] = min(a[i], a[i + k]) (indices mod 16)
# turns the minima of the windows of length k starting at each i into those of length 2k.

@njit(cache=True, inline="always")
def _join(a, k):
    return (umin(a[0], a[k & 15]), umin(a[1], a[(1 + k) & 15]),
            umin(a[2], a[(2 + k) & 15]), umin(a[3], a[(3 + k) & 15]),
            umin(a[4], a[(4 + k) & 15]), umin(a[5], a[(5 + k) & 15]),
            umin(a[6], a[(6 + k) & 15]), umin(a[7], a[(7 + k) & 15]),
            umin(a[8], a[(8 + k) & 15]), umin(a[9], a[(9 + k) & 15]),
            umin(a[10], a[(10 + k) & 15]), umin(a[11], a[(11 + k) & 15]),
            umin(a[12], a[(12 + k) & 15]), umin(a[13], a[(13 + k) & 15]),
            umin(a[14], a[(14 + k) & 15]), umin(a[15], a[(15 + k) & 15]))


@njit(cache=True, inline="always")
def _windows_of_8(m):
    """The minima of the 8 circularly consecutive values from each index."""
    return _join(_join(_join(m, 1), 2), 4)


@njit(cache=True)
def _best_union(a, b):
    """max over i of min(a[i], b[i])."""
    return umax(umax(umax(umax(umin(a[0], b[0]), umin(a[1], b[1])),
                             umax(umin(a[2], b[2]), umin(a[3], b[3]))),
                       umax(umax(umin(a[4], b[4]), umin(a[5], b[5])),
                             umax(umin(a[6], b[6]), umin(a[7], b[7])))),
                 umax(umax(umax(umin(a[8], b[8]), umin(a[9], b[9])),
                             umax(umin(a[10], b[10]), umin(a[11], b[11]))),
                       umax(umax(umin(a[12], b[12]), umin(a[13], b[13])),
                             umax(umin(a[14], b[14]), umin(a[15], b[15])))))


@njit(cache=True, inline="always")
def _score_sad(v, p, t8):
    """Kraft 2008 eq. 1. Over the bright x, I_x - I_p - t is max(I_x - hi, 0) with
    hi = I_p + t (saturated: no x is bright when hi passes 255); likewise over the dark x."""
    bright = _sum(_margins(v, adds(p, t8), np.uint8(0)))
    dark = _sum(_margins(v, subs(p, t8), np.uint8(255)))
    return umax(bright, dark)


@njit(cache=True, inline="always")
def _best_margin(v, w, p, flag):
    """For a candidate of polarity ``flag`` (1 bright, 2 dark): its best arc's smallest margin
    (OpenCV's score is that minus 1).

    An arc of n = 8 + s pixels starting at i is the union of the windows of 8 starting at i
    and at i + s: w holds the circle values rotated by s, so the same doubling over it gives
    the second window. Arcs of the other polarity cannot beat the candidate's (p would be one
    of both), and margins saturated at 0 leave the best arc (margins > t >= 0) as it is and
    every other arc at most t.
    """
    flip = np.uint8(255) if flag == 2 else np.uint8(0)
    return _best_union(_windows_of_8(_margins(v, p, flip)), _windows_of_8(_margins(w, p, flip)))


@njit(cache=True, inline="always")
def _halves(a, b, darkest):
    """For a and b, the two halves of the circle (8 values each) in circular order, and the
    arcs of 9 starting in a (a from index i on, b up to index i): the largest of their minima,
    or for the ``darkest`` the smallest of their maxima. The running minima (maxima) of a
    from each index to its end and of b from its start to each index give them."""
    s7 = a[7]
    s6 = umin_or_umax(a[6], s7, darkest)
    s5 = umin_or_umax(a[5], s6, darkest)
    s4 = umin_or_umax(a[4], s5, darkest)
    s3 = umin_or_umax(a[3], s4, darkest)
    s2 = umin_or_umax(a[2], s3, darkest)
    s1 = umin_or_umax(a[1], s2, darkest)
    s0 = umin_or_umax(a[0], s1, darkest)
    p0 = b[0]
    p1 = umin_or_umax(p0, b[1], darkest)
    p2 = umin_or_umax(p1, b[2], darkest)
    p3 = umin_or_umax(p2, b[3], darkest)
    p4 = umin_or_umax(p3, b[4], darkest)
    p5 = umin_or_umax(p4, b[5], darkest)
    p6 = umin_or_umax(p5, b[6], darkest)
    p7 = umin_or_umax(p6, b[7], darkest)
    # The arc starting at index i of a: a from i on and b up to i.
    arc0 = umin_or_umax(s0, p0, darkest)
    arc1 = umin_or_umax(s1, p1, darkest)
    arc2 = umin_or_umax(s2, p2, darkest)
    arc3 = umin_or_umax(s3, p3, darkest)
    arc4 = umin_or_umax(s4, p4, darkest)
    arc5 = umin_or_umax(s5, p5, darkest)
    arc6 = umin_or_umax(s6, p6, darkest)
    arc7 = umin_or_umax(s7, p7, darkest)
    outer = not darkest
    return umin_or_umax(
        umin_or_umax(umin_or_umax(arc0, arc1, outer), umin_or_umax(arc2, arc3, outer), outer),
        umin_or_umax(umin_or_umax(arc4, arc5, outer), umin_or_umax(arc6, arc7, outer), outer),
        outer)


@njit(cache=True, inline="always")
def _extreme_arc_9(v, darkest):
    """The smallest value of the brightest arc of 9 of the circle values v, or for the
    ``darkest`` the largest value of the darkest. An arc of 9 is the end of one half of the
    circle (0..7 or 8..15) and the start of the other, so the running minima of the halves
    give all 16 (59 operations, where doubling windows takes 79 and keeps more values live)."""
    return umin_or_umax(_halves(v[:8], v[8:], darkest), _halves(v[8:], v[:8], darkest), not darkest)


@njit(cache=True, inline="always")
def _segment_test_9(v, p, t8):
    """_segment_test for arcs of 9, and the candidate's best margin (see _best_margin; any
    value when it is no candidate).

    An arc of 9 is bright when its smallest value is brighter than p + t8, so the brightest
    arc (the one whose smallest value is largest) decides, and the best margin over arcs of 9
    (saturated margins keep the order of the values) is that smallest value minus p; likewise
    for the dark ones. The test and the max-threshold score are then one computation."""
    bright = _extreme_arc_9(v, False)
    dark = _extreme_arc_9(v, True)
    is_bright = bright > adds(p, t8)
    is_dark = dark < subs(p, t8)
    margin = subs(bright, p) if is_bright else subs(p, dark)
    return np.uint8(is_bright) | add(np.uint8(is_dark), np.uint8(is_dark)), margin


# --- the phases of a row -------------------------------------------------------------------
# Each loops over the BLOCK pixels of a block whose first window starts at flat index
# ``first``; ``width`` is the image's (as uint64), ``centre`` the flat offset of a window's
# centre from its top-left corner. Blocks are as wide as the vectors, and a row's last block
# ends at the row's end and overlaps the one before it (whose results it recomputes,
# identically), so that no loop has a scalar remainder.

@njit(cache=True, inline="always")
def _block_start(block, count):
    """The first window position of block number ``block`` of a row of ``count``."""
    return np.uint64(min(block * BLOCK, count - BLOCK))


@njit(cache=True, inline="always")
def _screen(flat, top, count, width, centre, t8, screened_blocks):
    """Phase 1: the blocks of the row whose windows start at flat index ``top`` that hold a
    screened pixel, into screened_blocks without a branch (which would be mispredicted
    often); returns how many there are."""
    north = _ROW[0] * width + _COL[0]
    east = _ROW[4] * width + _COL[4]
    south = _ROW[8] * width + _COL[8]
    west = _ROW[12] * width + _COL[12]
    listed = 0
    for block in range(len(screened_blocks)):
        first = top + _block_start(block, count)
        screened = False
        for j in range(np.uint64(BLOCK)):
            i = first + j
            p = flat[i + centre]
            hi = adds(p, t8)
            lo = subs(p, t8)
            a, b = flat[i + north], flat[i + east]
            c, d = flat[i + south], flat[i + west]
            bright = ((a > hi) | (c > hi)) & ((b > hi) | (d > hi))
            dark = ((a < lo) | (c < lo)) & ((b < lo) | (d < lo))
            screened = screened | bright | dark
        screened_blocks[listed] = block
        listed += screened
    return listed


@njit(cache=True, inline="always")
def _test_block(flat, first, width, centre, t8, n8, result, arcs):
    """Phase 2: result[j] = _segment_test of the block's pixel j; for arcs of 9, those of both
    presets, also arcs[j] = its best margin (_segment_test_9), for the max-threshold score."""
    if n8 == 9:
        for j in range(np.uint64(BLOCK)):
            i = first + j
            v = _gather(flat, i, width, _ROW, _COL)
            result[j], arcs[j] = _segment_test_9(v, flat[i + centre], t8)
    else:
        for j in range(np.uint64(BLOCK)):
            i = first + j
            v = _gather(flat, i, width, _ROW, _COL)
            result[j] = _segment_test(v, flat[i + centre], t8, n8)


@njit(cache=True, inline="always")
def _score_block(flat, first, width, centre, rotated_rows, rotated_columns, t8, n, kind, result,
                 lanes, scores, row, sums, arcs):
    """Phase 3: the scores of the block's pixels into scores[row:row + lanes], 0 for those that
    are no candidates (result[j] == 0). rotated_rows and rotated_columns place the circle rotated
    by n - 8 (see _best_margin); sums and arcs hold a block's scores before they go to the
    score row; for arcs of 9, arcs holds the max-threshold margins already (_test_block).
    (OpenCV's score fits 8 bits: its loop keeps 32 pixels a vector if it leaves it so.)"""
    if kind == SAD:
        for j in range(np.uint64(BLOCK)):
            i = first + j
            v = _gather(flat, i, width, _ROW, _COL)
            sums[j] = _score_sad(v, flat[i + centre], t8)
        for j in range(lanes):
            scores[row + j] = sums[j] if result[j] else np.uint16(0)
    else:  # MAX_THRESHOLD
        if n != 9:
            for j in range(np.uint64(BLOCK)):
                i = first + j
                v = _gather(flat, i, width, _ROW, _COL)
                w = _gather(flat, i, width, rotated_rows, rotated_columns)
                arcs[j] = _best_margin(v, w, flat[i + centre], result[j])
        for j in range(lanes):
            score = add(np.uint16(arcs[j]), np.uint16(65535))  # minus 1
            scores[row + j] = score if result[j] else np.uint16(0)


@njit(cache=True, inline="always")
def _list_candidates(result_words, own, x, columns, slot, candidates):
    """Append the columns of the block's candidates to columns[slot] (candidates[slot] counts
    them):
    those of its pixels ``own`` and on (the last block's first pixels are its predecessor's);
    its pixel 0 is column x."""
    for q in range(BLOCK // 8):
        word = result_words[q]
        while word:
            j = q * 8 + np.int64(trailing_zeros(word) >> np.uint64(3))
            word &= word - np.uint64(1)
            if j >= own:
                columns[slot, candidates[slot]] = x + j
                candidates[slot] += 1


@njit(cache=True, inline="always")
def _suppress_row(q, width, half, keep, scores, stride, columns, candidates, all_candidates,
                  out, written, stop):
    """Phase 4: the candidates of row q (only the corners, those NMS keeps, unless
    ``all_candidates``) packed into out[written:stop]; returns the new ``written``, also past
    ``stop``."""
    middle = q % (2 * half + 1)
    row = np.uint64(middle * stride + _PAD)
    for c in range(candidates[middle]):
        x = columns[middle, c]
        score = scores[row + np.uint64(x)]
        # The largest score of the window around (q, x), not counting (q, x), as a tree of
        # maxima.
        best = np.uint16(0)
        if half == 1:
            above = np.uint64(((q - 1) % 3) * stride + _PAD - 1 + x)
            level = np.uint64(middle * stride + _PAD - 1 + x)
            below = np.uint64(((q + 1) % 3) * stride + _PAD - 1 + x)
            best = umax(umax(umax(scores[above], scores[above + 1]),
                               umax(scores[above + 2], scores[level])),
                         umax(umax(scores[level + 2], scores[below]),
                               umax(scores[below + 1], scores[below + 2])))
        elif half == 2:
            for d in range(5):
                window = np.uint64(((q - 2 + d) % 5) * stride + _PAD - 2 + x)
                sides = umax(umax(scores[window], scores[window + 1]),
                              umax(scores[window + 3], scores[window + 4]))
                best = umax(best, sides if d == 2 else umax(sides, scores[window + 2]))
        is_corner = half == 0 or (score >= best if keep else score > best)
        # Written whether it is kept or not: a branch on that would be mispredicted often.
        if written < stop:
            out[written] = (((np.int64(q) * width + x) << _INDEX_SHIFT)
                            | (np.int64(is_corner) << _SCORE_BITS) | np.int64(score))
        written += is_corner | all_candidates
    return written


# --- rows and bands ------------------------------------------------------------------------

@njit(cache=True)
def _scratch(width, nms):
    """The arrays that one thread's _band calls work in: the screened blocks of a row, a ring
    of score rows (0 = no candidate) padded so that no NMS window leaves its row, and each of
    those rows' candidate columns in raster order and their number. _band clears a row's part
    before it uses it."""
    ring = 2 * (nms // 2) + 1
    return (np.empty((width - 2 * RADIUS + BLOCK - 1) // BLOCK, dtype=np.int64),
            np.empty(ring * (width + 2 * _PAD), dtype=np.uint16),
            np.empty((ring, width), dtype=np.int64),
            np.empty(ring, dtype=np.int64))


@njit(cache=True)
def _band(flat, height, width, xlim, t, n, kind, nms, keep, y0, y1, all_candidates, scratch,
          out, start, stop):
    """The candidates of rows y0..y1-1 in raster order into out[start:stop] (only the corners,
    those NMS keeps, unless ``all_candidates``), each packed into one int64 (see unpack);
    returns how many there are, also when they did not all fit. Pixels at x >= RADIUS + xlim
    are never candidates (they pad an image narrower than a block). ``scratch`` is from _scratch.

    numba counts the references to the arrays that a call passes (atomic operations, at every
    call), which costs more than a call for one block does. The phases are therefore inlined
    into this function at the level of numba's IR (``inline="always"``): compiled, the loops
    are all in one function, without calls. An inlined phase still gets its arrays as
    variables of its own, whose references numba counts as well; so the arrays here are all
    uncounted (uncounted), which their owners, the caller's, allow as they outlive the call.
    (Counted, they made the kernel about 10% slower.)
    """
    flat = uncounted(flat)
    out = uncounted(out)
    screened_blocks = uncounted(scratch[0])
    scores = uncounted(scratch[1])
    columns = uncounted(scratch[2])
    candidates = uncounted(scratch[3])
    half = nms // 2
    ring = 2 * half + 1
    stride = len(scores) // ring  # of the score rows (see _scratch)
    count = width - 2 * RADIUS  # window positions per row
    w64 = np.uint64(width)
    centre = np.uint64(RADIUS) * w64 + np.uint64(RADIUS)
    # The circle rotated by n - 8 (see _best_margin).
    rotated_rows = _rotate(_ROW, n - 8)
    rotated_columns = _rotate(_COL, n - 8)
    t8 = np.uint8(t)
    n8 = np.uint8(n)
    # One block's segment test results, and its scores before they go to the score row.
    result = on_stack(BLOCK, np.uint8)
    result_words = result.view(np.uint64)
    sums = on_stack(BLOCK, np.uint16)
    arcs = on_stack(BLOCK, np.uint8)
    # BLOCK, but not known to the compiler: it unrolls a loop over a constant 32 pixels into
    # scalar code before it could vectorise it.
    lanes = np.uint64(min(BLOCK, count))
    written = start
    for r in range(y0 - half, y1 + half):
        slot = r % ring
        scores[slot * stride:(slot + 1) * stride] = 0
        candidates[slot] = 0
        if RADIUS <= r < height - RADIUS:
            top = np.uint64(r - RADIUS) * w64
            row = np.uint64(slot * stride + _PAD + RADIUS)  # pixel x's score: row + x - RADIUS
            listed = _screen(flat, top, count, w64, centre, t8, screened_blocks)
            for k in range(listed):
                block = screened_blocks[k]
                x0 = _block_start(block, count)
                _test_block(flat, top + x0, w64, centre, t8, n8, result, arcs)
                if xlim < count:
                    for j in range(max(xlim - np.int64(x0), 0), BLOCK):
                        result[j] = 0
                any_candidate = np.uint64(0)
                for q in range(BLOCK // 8):
                    any_candidate |= result_words[q]
                if any_candidate:
                    _score_block(flat, top + x0, w64, centre, rotated_rows, rotated_columns, t8,
                                 n, kind, result, lanes, scores, row + x0, sums, arcs)
                    _list_candidates(result_words, block * BLOCK - np.int64(x0),
                                     RADIUS + np.int64(x0), columns, slot, candidates)
        # Non-maximum suppression of the row whose window is now scored.
        if r - half >= y0:
            written = _suppress_row(r - half, width, half, keep, scores, stride, columns,
                                    candidates, all_candidates, out, written, stop)
    return written - start


@njit(cache=True)
def _band_rows(height, n_bands, b):
    """The first row of band b when the interior rows are cut into n_bands bands."""
    return RADIUS + (height - 2 * RADIUS) * b // n_bands


@njit(cache=True)
def _band_room(height, width, n_bands, share, b):
    """Where band b's candidates go in the output array: 1 / share of its pixels' worth."""
    return (_band_rows(height, n_bands, b) - RADIUS) * (width - 2 * RADIUS) // share


@njit(cache=True, nogil=True)
def detect_bands(flat, height, width, xlim, t, n, kind, nms, keep, all_candidates, n_bands,
                 share, counts, out):
    """Detect the bands of rows not yet claimed, one at a time, until none is left; every
    thread working on the image runs this. counts[0] counts the claims; band b writes its
    candidates to out[_band_room(.., b):_band_room(.., b + 1)] and their number to counts[1 + b]."""
    scratch = _scratch(width, nms)
    while True:
        b = claim(counts)
        if b >= n_bands:
            return
        counts[1 + b] = _band(flat, height, width, xlim, t, n, kind, nms, keep,
                              _band_rows(height, n_bands, b), _band_rows(height, n_bands, b + 1),
                              all_candidates, scratch, out,
                              _band_room(height, width, n_bands, share, b),
                              _band_room(height, width, n_bands, share, b + 1))


@njit(cache=True)
def overflowed(height, width, n_bands, share, counts):
    """Whether a band found more candidates than its room in the output array holds."""
    for b in range(n_bands):
        room = (_band_room(height, width, n_bands, share, b + 1)
                - _band_room(height, width, n_bands, share, b))
        if counts[1 + b] > room:
            return True
    return False


@njit(cache=True)
def unpack(height, width, n_bands, share, counts, out):
    """x, y, score and corner flag (after NMS) of every candidate of every band, in raster
    order."""
    total = counts[1:].sum()
    xs = np.empty(total, dtype=np.int32)
    ys = np.empty(total, dtype=np.int32)
    scores = np.empty(total, dtype=np.int32)
    corner_flags = np.empty(total, dtype=np.bool_)
    k = 0
    for b in range(n_bands):
        start = _band_room(height, width, n_bands, share, b)
        for i in range(start, start + counts[1 + b]):
            index = out[i] >> _INDEX_SHIFT
            ys[k] = index // width
            xs[k] = index % width
            scores[k] = out[i] & ((1 << _SCORE_BITS) - 1)
            corner_flags[k] = (out[i] >> _SCORE_BITS) & 1
            k += 1
    return xs, ys, scores, corner_flags
