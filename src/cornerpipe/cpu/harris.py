"""The CPU path's Harris sums: :func:`cornerpipe.harris.sums` as a numba loop over the
corners, bit-exact with it (the float and exact responses then come from the sums by the
spec's own functions)."""

from dataclasses import replace

import numpy as np
from numba import njit

from .. import harris

__all__ = ["sums_kernel", "harris_sums", "cpu_harris"]

# The loop below spells out OpenCV's derivative; the spec's tables must be that one.
assert harris.DERIVATIVE_X == ((-1, 0, 1), (-2, 0, 2), (-1, 0, 1))
assert tuple(zip(*harris.DERIVATIVE_X)) == harris.DERIVATIVE_Y
_RADIUS = harris.BLOCK_RADIUS


@njit(cache=True, inline="always")
def _mirrored(k, size):
    """BORDER_REFLECT_101 for the one pixel past an edge that a corner's block reads."""
    if k < 0:
        return -k
    if k >= size:
        return 2 * size - 2 - k
    return k


@njit(cache=True, nogil=True)
def sums_kernel(image, xs, ys, out):
    height, width = image.shape
    for n in range(xs.shape[0]):
        a = b = c = np.int64(0)
        for dy in range(-_RADIUS, _RADIUS + 1):
            y = ys[n] + dy
            above, row, below = (_mirrored(y - 1, height), _mirrored(y, height),
                                 _mirrored(y + 1, height))
            for dx in range(-_RADIUS, _RADIUS + 1):
                x = xs[n] + dx
                left, right = _mirrored(x - 1, width), _mirrored(x + 1, width)
                up_left, up, up_right = (np.int64(image[above, left]), np.int64(image[above, x]),
                                         np.int64(image[above, right]))
                down_left, down, down_right = (np.int64(image[below, left]),
                                               np.int64(image[below, x]),
                                               np.int64(image[below, right]))
                ix = ((np.int64(image[row, right]) - np.int64(image[row, left])) * 2
                      + (up_right - up_left) + (down_right - down_left))
                iy = (down - up) * 2 + (down_left - up_left) + (down_right - up_right)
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
