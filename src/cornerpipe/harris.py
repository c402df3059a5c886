"""The Harris response of a corner, as OpenCV's ORB ranks its FAST corners (``HarrisResponses``
in ``modules/features2d/src/orb.cpp``, block 7, k = 0.04): part of the contract beside
:mod:`cornerpipe.spec`, shared by the golden model, the CPU path and the gateware.

Three integer sums over the 7 x 7 block centred on the corner, of a 3 x 3 Sobel derivative
at each of its pixels (so the block reads the 9 x 9 neighbourhood):
``a = sum Ix^2``, ``b = sum Iy^2``, ``c = sum Ix * Iy``. They are exact. From them come

- :func:`response`, OpenCV's float: ``((a * b - c * c) - (k * (a + b)) * (a + b)) * scale^4``
  in float32, operation by operation in OpenCV's order, which makes it bit-identical to
  ``cv2.ORB_create(..., scoreType=cv2.ORB_HARRIS_SCORE)``'s ``KeyPoint.response``;
- :func:`exact_response`, the integer ``25 * (a * b - c * c) - (a + b)^2``, which is 25 times
  the Harris measure ``det - trace^2 / 25`` with no rounding at all: what ranks corners (in
  hardware too), ties going to the first in raster order. Its order is the float's except where
  float32 rounding makes two responses equal or swaps two very close ones.

Corners lie at least :data:`cornerpipe.spec.BORDER` (3) pixels inside the picture, so the
9 x 9 neighbourhood reaches at most one pixel past an edge: that pixel is the picture's own
mirrored about the edge pixel (OpenCV's ``BORDER_REFLECT_101``, ``x = -1`` reads ``x = 1``),
as in ORB, which pads its picture that way before it looks at it.
"""

import numpy as np

__all__ = ["BLOCK_SIZE", "BLOCK_RADIUS", "REACH", "DERIVATIVE_X", "DERIVATIVE_Y", "HARRIS_K",
           "K_DENOMINATOR", "SCALE", "SCALE_SQ_SQ", "EXACT_BITS", "neighbourhoods", "sums",
           "response", "exact_response"]

#: The block the sums run over, and its half width.
BLOCK_SIZE = 7
BLOCK_RADIUS = BLOCK_SIZE // 2
#: How far from the corner a pixel is read: the block's half width and the derivative's.
REACH = BLOCK_RADIUS + 1

#: OpenCV's derivative (rows are dy = -1, 0, 1; columns dx = -1, 0, 1): Ix is
#: ``(I[x+1] - I[x-1]) * 2`` plus the same on the rows above and below, Iy its transpose.
DERIVATIVE_X = ((-1, 0, 1), (-2, 0, 2), (-1, 0, 1))
DERIVATIVE_Y = ((-1, -2, -1), (0, 0, 0), (1, 2, 1))

#: ORB's HARRIS_K, a float32 (0.04f, not exactly 1/25).
HARRIS_K = np.float32(0.04)
#: The exact form's k is 1 / K_DENOMINATOR.
K_DENOMINATOR = 25
#: ``1.f / ((1 << 2) * blockSize * 255.f)`` and its fourth power, as three float32 products.
SCALE = np.float32(1) / (np.float32((1 << 2) * BLOCK_SIZE) * np.float32(255))
SCALE_SQ_SQ = SCALE * SCALE * SCALE * SCALE
#: Bits of the exact response, signed: |Ix|, |Iy| <= 4 * 255, so a, b < 49 * 1020^2 < 2^26,
#: and -(a + b)^2 <= exact <= 5.25 (a + b)^2 (as c^2 <= a * b <= ((a + b) / 2)^2).
EXACT_BITS = 57


def neighbourhoods(image, x, y):
    """The (N, 9, 9) int32 neighbourhoods (rows, then columns) centred on the corners at
    ``x``, ``y`` (arrays of N), edges mirrored as OpenCV's BORDER_REFLECT_101."""
    padded = np.pad(image.astype(np.int32), 1, mode="reflect")   # numpy's reflect is _101
    span = np.arange(-REACH, REACH + 1)
    rows = (np.asarray(y, dtype=np.intp) + 1)[:, None, None] + span[None, :, None]
    columns = (np.asarray(x, dtype=np.intp) + 1)[:, None, None] + span[None, None, :]
    return padded[rows, columns]


def _derivative(around, weights):
    """``weights`` (3 x 3) applied at each pixel of the inner 7 x 7 of (N, 9, 9) ``around``."""
    size = 2 * BLOCK_RADIUS + 1
    return sum(weight * around[:, dy:dy + size, dx:dx + size]
               for dy, row in enumerate(weights) for dx, weight in enumerate(row) if weight)


def sums(image, x, y):
    """The integer sums a, b, c (int64 arrays) of the corners at ``x``, ``y`` of ``image``."""
    around = neighbourhoods(image, x, y)
    ix = _derivative(around, DERIVATIVE_X).astype(np.int64)
    iy = _derivative(around, DERIVATIVE_Y).astype(np.int64)
    return (ix * ix).sum(axis=(1, 2)), (iy * iy).sum(axis=(1, 2)), (ix * iy).sum(axis=(1, 2))


def response(a, b, c):
    """OpenCV's float32 response from the sums: each ``int`` converted to float32 where
    ``HarrisResponses`` converts it, and every product and sum rounded to float32 in its order
    (numpy float32 arithmetic, no fused multiply-add)."""
    a, b, c = (np.asarray(v).astype(np.float32) for v in (a, b, c))
    trace = a + b
    return ((a * b - c * c) - HARRIS_K * trace * trace) * SCALE_SQ_SQ


def exact_response(a, b, c):
    """The exact integer form, int64: ``25 * (a * b - c * c) - (a + b)^2``."""
    a, b, c = (np.asarray(v, dtype=np.int64) for v in (a, b, c))
    return K_DENOMINATOR * (a * b - c * c) - (a + b) * (a + b)
