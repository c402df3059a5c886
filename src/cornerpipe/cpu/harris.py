"""The CPU path's Harris sums: :func:`cornerpipe.harris.sums` as a numba loop over the
corners, bit-exact with it (the float and exact responses then come from the sums by the
spec's own functions)."""

from dataclasses import replace

import numpy as np
from numba import njit

from .. import harris

__all__ = ["sums_kernel", "harris_sums", "cpu_harris", "mirrored"]

# The loop below spells out OpenCV's derivative; the spec's tables must be that one.
assert harris.DERIVATIVE_X == ((-1, 0, 1), (-2, 0, 2), (-1, 0, 1))
assert tuple(zip(*harris.DERIVATIVE_X)) == harris.DERIVATIVE_Y
_REACH = harris.REACH


@njit(cache=True, inline="always")
def mirrored(k, size):
    """BORDER_REFLECT_101 for an index at most ``size - 1`` past an edge: the one pixel a
    corner's block reads past it here, or the samples of an ORB patch (:mod:`.features`)."""
    if k < 0:
        return -k
    if k >= size:
        return 2 * size - 2 - k
    return k


@njit(cache=True, nogil=True)
def sums_kernel(image, xs, ys, out):
    height, width = image.shape
    side = 2 * _REACH + 1
    rows = np.empty(side, dtype=np.int64)
    columns = np.empty(side, dtype=np.int64)
    around = np.empty((side, side), dtype=np.int64)
    for n in range(xs.shape[0]):
        # The corner's 9 x 9 neighbourhood, copied once: each pixel is read by six derivatives.
        for k in range(side):
            rows[k] = mirrored(ys[n] - _REACH + k, height)
            columns[k] = mirrored(xs[n] - _REACH + k, width)
        for j in range(side):
            for i in range(side):
                around[j, i] = image[rows[j], columns[i]]
        a = b = c = np.int64(0)
        for y in range(1, side - 1):
            for x in range(1, side - 1):
                ix = ((around[y, x + 1] - around[y, x - 1]) * 2
                      + (around[y - 1, x + 1] - around[y - 1, x - 1])
                      + (around[y + 1, x + 1] - around[y + 1, x - 1]))
                iy = ((around[y + 1, x] - around[y - 1, x]) * 2
                      + (around[y + 1, x - 1] - around[y - 1, x - 1])
                      + (around[y + 1, x + 1] - around[y - 1, x + 1]))
                a += ix * ix
                b += iy * iy
                c += ix * iy
        out[n, 0], out[n, 1], out[n, 2] = a, b, c


def harris_sums(image, xs, ys):
    """The sums a, b, c (int64 arrays) of the corners at ``xs``, ``ys`` of ``image``."""
    out = np.empty((len(xs), 3), dtype=np.int64)
    sums_kernel(np.ascontiguousarray(image), np.asarray(xs, dtype=np.int64),
          np.asarray(ys, dtype=np.int64), out)
    return out[:, 0], out[:, 1], out[:, 2]


def cpu_harris(image, corners):
    """``corners`` of ``image`` with their Harris responses, as
    :func:`cornerpipe.model.reference_harris` gives them."""
    a, b, c = harris_sums(image, corners.x, corners.y)
    return replace(corners, harris=harris.response(a, b, c),
                   harris_exact=harris.exact_response(a, b, c))
