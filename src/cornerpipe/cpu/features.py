"""ORB features on the CPU: :mod:`cornerpipe.orb` as numba kernels, bit-exact with
:func:`cornerpipe.model.reference_features`.

The keypoints are ORB's (:func:`cornerpipe.orb.keypoints`) among the CPU path's FAST corners
(:func:`cornerpipe.cpu.driver.cpu_corners`), with their Harris responses
(:func:`cornerpipe.cpu.harris.cpu_harris`); the kernels here do the per-pixel and
per-keypoint work: the blur, row by row through a ring of seven row sums, the moments, the
bins and the descriptors. They all run on the calling thread.

The kernels read the picture around a keypoint with an ``origin``, the keypoint's offset in the
array they are given: 0 for the picture itself, :data:`cornerpipe.orb.REACH` for the picture
framed by its mirror image (:func:`cornerpipe.orb.extend`), which only an edge smaller than
what a patch or a sample reaches needs.
"""

import time
from dataclasses import replace

import numpy as np
from numba import njit

from .. import orb, spec
from .driver import cpu_corners
from .harris import cpu_harris, mirrored
from .intrinsics import fma

__all__ = ["cpu_features", "warm_up_features"]

_KERNEL = orb.BLUR_KERNEL
_TAPS = np.concatenate([_KERNEL[:0:-1], _KERNEL])
_RADIUS = orb.BLUR_RADIUS
assert _RADIUS == 3   # _blur writes the 7 taps out
_PATCH = orb.PATCH_RADIUS
# The patch as two (31, 31) int32 weight tables over (v, u): 1 and u inside it, 0 outside, so
# that each row's sums run over a fixed 31 pixels, which LLVM vectorises.
_INSIDE = np.array([[int(abs(u) <= orb.PATCH_ROWS[abs(v)]) for u in range(-_PATCH, _PATCH + 1)]
                    for v in range(-_PATCH, _PATCH + 1)], dtype=np.int32)
_COLUMN = _INSIDE * np.arange(-_PATCH, _PATCH + 1, dtype=np.int32)
# The bin edges' fractions as (numerator, denominator) rows.
_EDGES = np.array([(edge.numerator, edge.denominator) for edge in orb.EDGE_FRACTIONS],
                  dtype=np.int64)
_OCTANT_BINS = orb.OCTANT_BINS
# Bin k's samples: pair i compares (dx, dy) = _OFFSETS[k, i, 0] with _OFFSETS[k, i, 1].
_OFFSETS = np.ascontiguousarray(orb.ROTATED_PATTERN, dtype=np.int64)


@njit(cache=True)
def _blur(image, out):
    """orb.blur of ``image`` into ``out`` (its shape): the row sums of rows y - 3 .. y + 3,
    mirrored at the top and bottom, in a ring of 7 rows, then down the columns. The row sums
    run over a float32 copy of the row, the 7 taps written out, in scratch rows of their own:
    loops that LLVM vectorises (the taps and radius are constants, so no index can be
    negative); the rows' mirrored ends go again one pixel at a time."""
    height, width = image.shape
    span = 2 * _RADIUS + 1
    ring = np.empty((span, width), dtype=np.float32)
    pixels = np.empty(width, dtype=np.float32)
    sums = np.empty(width, dtype=np.float32)
    total = np.empty(width, dtype=np.float32)
    for y in range(-2 * _RADIUS, height):   # row sums from row -3 on, output from row 0
        row = image[mirrored(y + _RADIUS, height)]
        for x in range(width):
            pixels[x] = row[x]
        for x in range(_RADIUS, width - _RADIUS):
            part = fma(pixels[x - 3], _TAPS[0], np.float32(0))
            part = fma(pixels[x - 2], _TAPS[1], part)
            part = fma(pixels[x - 1], _TAPS[2], part)
            part = fma(pixels[x], _TAPS[3], part)
            part = fma(pixels[x + 1], _TAPS[4], part)
            part = fma(pixels[x + 2], _TAPS[5], part)
            sums[x] = fma(pixels[x + 3], _TAPS[6], part)
        for end in range(2 * _RADIUS):   # the mirrored ends: x = 0, 1, 2, W - 3, W - 2, W - 1
            x = end if end < _RADIUS else width - 2 * _RADIUS + end
            part = np.float32(0)
            for k in range(span):
                part = fma(np.float32(row[mirrored(x + k - _RADIUS, width)]), _TAPS[k], part)
            sums[x] = part
        ring[(y + _RADIUS + span) % span] = sums
        if y < 0:
            continue
        centre = ring[y % span]
        below1, above1 = ring[(y + 1) % span], ring[(y - 1 + span) % span]
        below2, above2 = ring[(y + 2) % span], ring[(y - 2 + span) % span]
        below3, above3 = ring[(y + 3) % span], ring[(y - 3 + span) % span]
        for x in range(width):
            part = fma(centre[x], _KERNEL[0], np.float32(0))
            part = fma(below1[x] + above1[x], _KERNEL[1], part)
            part = fma(below2[x] + above2[x], _KERNEL[2], part)
            total[x] = fma(below3[x] + above3[x], _KERNEL[3], part)
        for x in range(width):
            out[y, x] = np.uint8(min(np.rint(total[x]), np.float32(255)))


@njit(cache=True)
def _moments(picture, origin, xs, ys):
    """m01 and m10 of each keypoint over the patch, whose rows the weight tables _INSIDE and
    _COLUMN give as 31 pixels each. Pixels are read by unsigned flat index, which numba tests
    for nothing."""
    count = xs.shape[0]
    m01 = np.empty(count, dtype=np.int64)
    m10 = np.empty(count, dtype=np.int64)
    side = 2 * _PATCH + 1
    flat = picture.reshape(-1)
    stride = picture.shape[1]
    for n in range(count):
        corner = np.uint64((ys[n] + origin - _PATCH) * stride + xs[n] + origin - _PATCH)
        vertical = 0
        horizontal = 0
        for v in range(side):
            start = corner + np.uint64(v * stride)
            plain = 0
            for u in range(side):
                pixel = np.int32(flat[start + np.uint64(u)])
                plain += _INSIDE[v, u] * pixel
                horizontal += _COLUMN[v, u] * pixel
            vertical += (v - _PATCH) * plain
        m01[n] = vertical
        m10[n] = horizontal
    return m01, m10


@njit(cache=True)
def _bins(m01, m10):
    """orb.angle_bin, one keypoint at a time (the same folding and comparisons)."""
    bins = np.empty(m01.shape[0], dtype=np.int64)
    for n in range(m01.shape[0]):
        x, y = m10[n], m01[n]
        if x == 0 and y == 0:
            bins[n] = 0
            continue
        quadrant = 0
        while not (x > 0 and y >= 0):
            x, y, quadrant = y, -x, quadrant + 1
        lower = y < x or (y == x and quadrant % 2 == 0)
        steps = 0
        for k in range(_EDGES.shape[0]):
            p, q = _EDGES[k, 0], _EDGES[k, 1]
            steps += (y * q >= x * p) if lower else (x * q <= y * p)
        bins[n] = 2 * _OCTANT_BINS * quadrant + (steps if lower else _OCTANT_BINS + steps)
    return bins


@njit(cache=True)
def _describe(smoothed, origin, xs, ys, bins, offsets):
    """The (N, 32) descriptors: bit j of byte i set if pair 8i + j's first sample is darker.
    ``offsets`` are the pairs' flat offsets in ``smoothed``, per bin, as uint64: added to a
    keypoint's flat index they wrap around to the sample's, and numba tests no index for
    being negative."""
    count = xs.shape[0]
    pairs = offsets.shape[1]
    flat = smoothed.reshape(-1)
    stride = smoothed.shape[1]
    out = np.empty((count, pairs // 8), dtype=np.uint8)
    for n in range(count):
        centre = np.uint64((ys[n] + origin) * stride + xs[n] + origin)
        pattern = offsets[bins[n]]
        for i in range(pairs // 8):
            byte = 0
            for j in range(8):
                pair = 8 * i + j
                byte |= np.int64(flat[centre + pattern[pair, 0]]
                                 < flat[centre + pattern[pair, 1]]) << j
            out[n, i] = byte
    return out


def _flat_offsets(stride):
    """Each bin's sample offsets (dy * stride + dx) in a picture of rows ``stride`` long."""
    return np.ascontiguousarray(_OFFSETS[..., 1] * stride + _OFFSETS[..., 0]).view(np.uint64)


def cpu_features(image, params, edge, nfeatures=None):
    """ORB features of a checked ``image`` with checked ``params`` (the opencv preset),
    ``edge`` and ``nfeatures``, exactly as :func:`cornerpipe.model.reference_features` gives
    them."""
    return cpu_describe(image, cpu_corners(image, params), edge, nfeatures)


def cpu_describe(image, corners, edge, nfeatures=None):
    """ORB features of ``corners``, the opencv preset's FAST corners of ``image`` in raster
    order from wherever they were found (this CPU path, a simulated processor, a board): ORB's
    keypoints among them, with their Harris responses, angles and descriptors."""
    corners = orb.keypoints(corners, edge, nfeatures, lambda kept: cpu_harris(image, kept))
    xs, ys = corners.x.astype(np.int64), corners.y.astype(np.int64)
    pixels = np.ascontiguousarray(image)
    if edge >= orb.PATCH_RADIUS:
        m01, m10 = _moments(pixels, 0, xs, ys)
    else:
        m01, m10 = _moments(orb.extend(pixels), orb.REACH, xs, ys)
    bins = _bins(m01, m10)
    if edge >= orb.REACH:
        smoothed, origin = np.empty_like(pixels), 0
        _blur(pixels, smoothed)
    else:
        # OpenCV smooths the picture only: the frame stays as extend() mirrors it.
        smoothed, origin = orb.extend(pixels), orb.REACH
        _blur(pixels, smoothed[origin:-origin, origin:-origin])
    descriptors = _describe(smoothed, origin, xs, ys, bins, _flat_offsets(smoothed.shape[1]))
    return replace(corners, angle=orb.bin_angle(bins), descriptors=descriptors)


def warm_up_features():
    """Compile the ORB kernels, or load them from numba's disk cache (as
    :func:`cornerpipe.cpu.warm_up` does the detector's); returns the seconds taken."""
    begin = time.perf_counter()
    blank = np.zeros((2 * orb.DEFAULT_EDGE + 8,) * 2, dtype=np.uint8)
    params = spec.resolve_params(orb.DEFAULT_THRESHOLD, orb.PRESET)
    cpu_features(blank, params, orb.DEFAULT_EDGE)
    cpu_features(blank, params, 0)   # the framed picture's array layout too
    return time.perf_counter() - begin
