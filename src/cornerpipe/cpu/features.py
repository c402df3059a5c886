"""ORB features on the CPU: :mod:`cornerpipe.orb` as numba kernels, bit-exact with
:func:`cornerpipe.model.reference_features`.

The keypoints are the CPU path's FAST corners (:func:`cornerpipe.cpu.driver.cpu_corners`)
inside the edge, and their bins come from :func:`cornerpipe.orb.angle_bin` itself (numpy on N
keypoints is cheap); the kernels here do the per-pixel and per-keypoint work: the blur, row by
row through a ring of seven row sums, the moments and the descriptors. They all run on the
calling thread.

The kernels read the picture around a keypoint with an ``origin``, the keypoint's offset in the
array they are given: 0 for the picture itself, :data:`cornerpipe.orb.REACH` for the picture
framed by its mirror image (:func:`cornerpipe.orb.extend`), which only an edge smaller than
what a patch or a sample reaches needs.
"""

from dataclasses import replace

import numpy as np
from numba import njit

from .. import orb
from .driver import cpu_corners

__all__ = ["cpu_features"]

_KERNEL = orb.BLUR_KERNEL
_TAPS = np.concatenate([_KERNEL[:0:-1], _KERNEL])
_RADIUS = orb.BLUR_RADIUS
_ROWS = np.array(orb.PATCH_ROWS, dtype=np.int64)
# Bin k's samples: pair i compares (dx, dy) = _OFFSETS[k, i, 0] with _OFFSETS[k, i, 1].
_OFFSETS = np.ascontiguousarray(orb.ROTATED_PATTERN, dtype=np.int64)


@njit(cache=True, inline="always")
def _fma(a, b, c):
    # One rounding, as a fused multiply-add: exact in float64 for these magnitudes (orb._fma).
    return np.float32(np.float64(a) * np.float64(b) + np.float64(c))


@njit(cache=True, inline="always")
def _mirror(index, size):
    # BORDER_REFLECT_101 for an index at most size - 1 beyond the picture.
    if index < 0:
        return -index
    if index >= size:
        return 2 * size - 2 - index
    return index


@njit(cache=True)
def _row_sums(row, taps, out):
    """The blur along one row of pixels into ``out``: the taps from left to right."""
    width = row.shape[0]
    radius = taps.shape[0] // 2
    for x in range(min(radius, width)):
        total = np.float32(0)
        for k in range(taps.shape[0]):
            total = _fma(row[_mirror(x + k - radius, width)], taps[k], total)
        out[x] = total
    for x in range(radius, width - radius):
        total = np.float32(0)
        for k in range(taps.shape[0]):
            total = _fma(row[x + k - radius], taps[k], total)
        out[x] = total
    for x in range(max(width - radius, radius), width):
        total = np.float32(0)
        for k in range(taps.shape[0]):
            total = _fma(row[_mirror(x + k - radius, width)], taps[k], total)
        out[x] = total


@njit(cache=True)
def _blur(image, taps, kernel, out):
    """orb.blur of ``image`` into ``out`` (its shape): row sums of the rows y - 3 .. y + 3,
    mirrored at the top and bottom, in a ring of 7 rows, then down the columns."""
    height, width = image.shape
    radius = kernel.shape[0] - 1
    span = 2 * radius + 1
    ring = np.empty((span, width), dtype=np.float32)
    for y in range(-radius, radius):   # the rows above the first output row's last
        _row_sums(image[_mirror(y, height)], taps, ring[(y + span) % span])
    for y in range(height):
        _row_sums(image[_mirror(y + radius, height)], taps, ring[(y + radius) % span])
        centre = ring[y % span]
        for x in range(width):
            total = _fma(centre[x], kernel[0], np.float32(0))
            for d in range(1, radius + 1):
                pair = ring[(y + d) % span][x] + ring[(y - d + span) % span][x]
                total = _fma(pair, kernel[d], total)
            out[y, x] = np.uint8(min(np.rint(total), 255.0))


@njit(cache=True)
def _moments(picture, origin, xs, ys, rows):
    """m01 and m10 of each keypoint over the patch of half widths ``rows``."""
    count = xs.shape[0]
    m01 = np.empty(count, dtype=np.int64)
    m10 = np.empty(count, dtype=np.int64)
    radius = rows.shape[0] - 1
    for n in range(count):
        x, y = xs[n] + origin, ys[n] + origin
        vertical = 0
        horizontal = 0
        for u in range(-radius, radius + 1):
            horizontal += u * np.int64(picture[y, x + u])
        for v in range(1, radius + 1):
            below = picture[y + v]
            above = picture[y - v]
            difference = 0
            for u in range(-rows[v], rows[v] + 1):
                plus, minus = np.int64(below[x + u]), np.int64(above[x + u])
                difference += plus - minus
                horizontal += u * (plus + minus)
            vertical += v * difference
        m01[n] = vertical
        m10[n] = horizontal
    return m01, m10


@njit(cache=True)
def _describe(smoothed, origin, xs, ys, bins, offsets):
    """The (N, 32) descriptors: bit j of byte i set if pair 8i + j's first sample is darker."""
    count = xs.shape[0]
    pairs = offsets.shape[1]
    out = np.zeros((count, pairs // 8), dtype=np.uint8)
    for n in range(count):
        x, y = xs[n] + origin, ys[n] + origin
        pattern = offsets[bins[n]]
        for i in range(pairs // 8):
            byte = 0
            for j in range(8):
                pair = pattern[8 * i + j]
                first = smoothed[y + pair[0, 1], x + pair[0, 0]]
                second = smoothed[y + pair[1, 1], x + pair[1, 0]]
                byte |= np.int64(first < second) << j
            out[n, i] = byte
    return out


def cpu_features(image, params, edge):
    """ORB features of a checked ``image`` with checked ``params`` (the opencv preset) and
    ``edge``, exactly as :func:`cornerpipe.model.reference_features` gives them."""
    corners = cpu_corners(image, params)
    corners = corners[orb.inside_edge(corners.x, corners.y, corners.width, corners.height,
                                      edge)]
    xs, ys = corners.x.astype(np.int64), corners.y.astype(np.int64)
    pixels = np.ascontiguousarray(image)
    if edge >= orb.PATCH_RADIUS:
        m01, m10 = _moments(pixels, 0, xs, ys, _ROWS)
    else:
        m01, m10 = _moments(orb.extend(pixels), orb.REACH, xs, ys, _ROWS)
    bins = orb.angle_bin(m01, m10).astype(np.int64)
    if edge >= orb.REACH:
        smoothed, origin = np.empty_like(pixels), 0
        _blur(pixels, _TAPS, _KERNEL, smoothed)
    else:
        # OpenCV smooths the picture only: the frame stays as extend() mirrors it.
        smoothed, origin = orb.extend(pixels), orb.REACH
        _blur(pixels, _TAPS, _KERNEL, smoothed[origin:-origin, origin:-origin])
    return replace(corners, angle=orb.bin_angle(bins),
                   descriptors=_describe(smoothed, origin, xs, ys, bins, _OFFSETS))
