"""The CPU path's prefilter: :func:`cornerpipe.spec.prefilter` as a numba kernel.

The kernel takes the binomial taps as an array, so that one compiled function serves every
prefilter; the row pass keeps exact integer sums, the column pass rounds them as the spec does.
"""

import numpy as np
from numba import njit

from .. import spec

__all__ = ["filtered", "prefilter_kernel"]


@njit(cache=True, nogil=True)
def prefilter_kernel(image, taps, shift, out):
    height, width = image.shape
    inner_height, inner_width = out.shape
    rows = np.zeros((height, inner_width), dtype=np.int32)
    for y in range(height):
        for k in range(taps.size):
            tap = taps[k]
            for x in range(inner_width):
                rows[y, x] += tap * np.int32(image[y, x + k])
    half = np.int32(1) << (shift - 1)
    for y in range(inner_height):
        total = np.zeros(inner_width, dtype=np.int32)
        for k in range(taps.size):
            tap = taps[k]
            for x in range(inner_width):
                total[x] += tap * rows[y + k, x]
        for x in range(inner_width):
            out[y, x] = np.uint8((total[x] + half) >> shift)


def filtered(image, name):
    """``spec.prefilter(image, name)``, bit for bit."""
    r = spec.prefilter_radius(name)
    height, width = image.shape
    out = np.empty((height - 2 * r, width - 2 * r), dtype=np.uint8)
    prefilter_kernel(np.ascontiguousarray(image), np.array(spec.PREFILTERS[name], dtype=np.int32),
            np.int32(spec.prefilter_shift(name)), out)
    return out
