"""ORB features at one level, in one place: the contract the golden model
(:func:`cornerpipe.model.reference_features`) and the CPU path (:mod:`cornerpipe.cpu.features`)
share, bit-exact with OpenCV's ``cv2.ORB_create(nlevels=1)`` (``WTA_K`` 2, ``patchSize`` 31).

A keypoint is a FAST corner of the ``opencv`` preset at least :data:`DEFAULT_EDGE` pixels from
every edge (:func:`inside_edge`). Its orientation is the intensity centroid of the unfiltered
picture over OpenCV's circular patch of radius 15 (:data:`PATCH_ROWS`, :func:`moments`), as
integer moments m01, m10, quantised exactly into :data:`BINS` bins (:func:`angle_bin`). Its
descriptor is 256 comparisons of the point pairs of OpenCV's ``bit_pattern_31_``
(:data:`PATTERN`), turned to the bin's angle (:func:`bin_angle`) and rounded as OpenCV's
``computeOrbDescriptors`` does (:data:`ROTATED_PATTERN`), on the picture smoothed as ORB's
``GaussianBlur(img, (7, 7), 2, 2, BORDER_REFLECT_101)`` smooths it (:func:`blur`).
docs/spec.md says why each choice matches OpenCV.

Beyond the picture both the moments and the samples read the picture mirrored as OpenCV's
``BORDER_REFLECT_101`` mirrors it (:func:`extend`): OpenCV's ORB works in a copy of the picture
framed by its mirror image, and smooths only the picture inside that frame. With the default
edge nothing reaches past the picture.
"""

from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np

from .spec import check_integer

__all__ = ["PRESET", "DEFAULT_THRESHOLD", "DEFAULT_EDGE", "PATCH_RADIUS", "PATCH_ROWS",
           "MAX_MOMENT", "BINS", "OCTANT_BINS", "BIN_DEGREES", "EDGE_FRACTIONS", "BLUR_KERNEL",
           "BLUR_RADIUS",
           "PATTERN", "ROTATED_PATTERN", "REACH", "DESCRIPTOR_BYTES", "check_edge",
           "check_nfeatures", "inside_edge", "retain_best", "keypoints", "extend", "blur",
           "moments", "angle_bin", "bin_angle", "describe"]

#: The FAST preset of ORB's keypoints (``FastFeatureDetector::create(fastThreshold, true)``).
PRESET = "opencv"
#: ORB's ``fastThreshold`` and ``edgeThreshold`` defaults.
DEFAULT_THRESHOLD = 20
DEFAULT_EDGE = 31
#: ``patchSize // 2``: the radius of the moments' patch.
PATCH_RADIUS = 15
DESCRIPTOR_BYTES = 32


def _patch_rows(radius):
    """OpenCV's ``umax``: the half width of each row v = 0..radius of the circular patch, made
    symmetric about the diagonal (the rows from the top take the columns' widths)."""
    umax = [0] * (radius + 2)
    vmax = int(np.floor(radius * np.sqrt(np.float32(2)) / 2 + 1))
    vmin = int(np.ceil(radius * np.sqrt(np.float32(2)) / 2))
    for v in range(vmax + 1):
        umax[v] = int(np.rint(np.sqrt(float(radius * radius - v * v))))
    v0 = 0
    for v in range(radius, vmin - 1, -1):
        while umax[v0] == umax[v0 + 1]:
            v0 += 1
        umax[v] = v0
        v0 += 1
    return tuple(umax[:radius + 1])


#: The half width of row v (and -v) of the patch: pixel (u, v) is in it if |u| <= PATCH_ROWS[|v|].
PATCH_ROWS = _patch_rows(PATCH_RADIUS)
#: The largest |m10| (and |m01|, the patch being symmetric): 255 times the patch's sum of |u|.
MAX_MOMENT = 255 * sum((2 if v else 1) * d * (d + 1) // 2 for v, d in enumerate(PATCH_ROWS))

#: Orientation bins: 128, so that the bin edges fall on the octants' (see angle_bin), 16 to an
#: octant. Finer bins turn the pattern closer to OpenCV's own angle: on the tracker's
#: synthetic path the matches' inlier ratio is within a thousandth of OpenCV ORB's from 128
#: bins on, and short of it at 32 and 64 (docs/spec.md, "Orientation bin").
BINS = 128
#: The bins of an octant: its bin edges are multiples of 45 / OCTANT_BINS degrees.
OCTANT_BINS = BINS // 8
BIN_DEGREES = 360 / BINS


def _tangents(prec=50):
    """tan(k * 45 / OCTANT_BINS degrees) for k = 1 .. OCTANT_BINS - 1 in ``prec`` digits:
    halving from tan 45 = 1 (tan(x/2) = tan x / (1 + sec x)) to the first edge, then adding it
    (tan(a + b) = (tan a + tan b) / (1 - tan a tan b))."""
    getcontext().prec = prec
    step, halvings = Decimal(1), OCTANT_BINS.bit_length() - 1
    assert 1 << halvings == OCTANT_BINS  # bin edges at 45 / 2**j degrees
    for _ in range(halvings):
        step = step / (1 + (1 + step * step).sqrt())
    tangents = [step]
    while len(tangents) < OCTANT_BINS - 1:
        last = tangents[-1]
        tangents.append((last + step) / (1 - last * step))
    return tangents


def _edge_fractions():
    """For each bin edge inside the first octant (k * 45 / OCTANT_BINS degrees), a fraction p/q
    with q > MAX_MOMENT that no ratio m01/m10 of two moments lies between it and the tangent.

    It is the first convergent of the tangent's continued fraction past MAX_MOMENT: a fraction
    between a convergent p/q and the number it approximates has a denominator larger than q.
    The tangents come from :func:`_tangents`, in 50 digits, far more than the convergents need.
    """
    fractions = []
    for tangent in _tangents():
        rest, (p0, p1), (q0, q1) = tangent, (0, 1), (1, 0)
        while q1 <= MAX_MOMENT:
            term = int(rest)
            p0, p1, q0, q1 = p1, term * p1 + p0, q1, term * q1 + q0
            rest = 1 / (rest - term)
        fractions.append(Fraction(p1, q1))
    return tuple(fractions)


#: The tangents of the bin edges inside the first octant as fractions exact for every pair of
#: moments.
EDGE_FRACTIONS = _edge_fractions()
#: No cross-multiplication of angle_bin's reaches this: a moment times a fraction's numerator
#: or denominator.
assert MAX_MOMENT * max(edge.denominator for edge in EDGE_FRACTIONS) < 2 ** 62

#: getGaussianKernel(7, 2, CV_32F): the Gaussian of sigma 2 over 7 taps, summing to 1, in
#: float32 (the taps from the centre out; the kernel is symmetric).
BLUR_KERNEL = np.array([float.fromhex(tap) for tap in (
    "0x1.ba95c0p-3", "0x1.869472p-3", "0x1.0c70fcp-3", "0x1.1f5f62p-4")], dtype=np.float32)
BLUR_RADIUS = len(BLUR_KERNEL) - 1

#: OpenCV's bit_pattern_31_: descriptor bit i compares point 2i with point 2i + 1 (x, y).
PATTERN = np.array((
    (8, -3, 9, 5), (4, 2, 7, -12), (-11, 9, -8, 2), (7, -12, 12, -13),
    (2, -13, 2, 12), (1, -7, 1, 6), (-2, -10, -2, -4), (-13, -13, -11, -8),
    (-13, -3, -12, -9), (10, 4, 11, 9), (-13, -8, -8, -9), (-11, 7, -9, 12),
    (7, 7, 12, 6), (-4, -5, -3, 0), (-13, 2, -12, -3), (-9, 0, -7, 5),
    (12, -6, 12, -1), (-3, 6, -2, 12), (-6, -13, -4, -8), (11, -13, 12, -8),
    (4, 7, 5, 1), (5, -3, 10, -3), (3, -7, 6, 12), (-8, -7, -6, -2),
    (-2, 11, -1, -10), (-13, 12, -8, 10), (-7, 3, -5, -3), (-4, 2, -3, 7),
    (-10, -12, -6, 11), (5, -12, 6, -7), (5, -6, 7, -1), (1, 0, 4, -5),
    (9, 11, 11, -13), (4, 7, 4, 12), (2, -1, 4, 4), (-4, -12, -2, 7),
    (-8, -5, -7, -10), (4, 11, 9, 12), (0, -8, 1, -13), (-13, -2, -8, 2),
    (-3, -2, -2, 3), (-6, 9, -4, -9), (8, 12, 10, 7), (0, 9, 1, 3),
    (7, -5, 11, -10), (-13, -6, -11, 0), (10, 7, 12, 1), (-6, -3, -6, 12),
    (10, -9, 12, -4), (-13, 8, -8, -12), (-13, 0, -8, -4), (3, 3, 7, 8),
    (5, 7, 10, -7), (-1, 7, 1, -12), (3, -10, 5, 6), (2, -4, 3, -10),
    (-13, 0, -13, 5), (-13, -7, -12, 12), (-13, 3, -11, 8), (-7, 12, -4, 7),
    (6, -10, 12, 8), (-9, -1, -7, -6), (-2, -5, 0, 12), (-12, 5, -7, 5),
    (3, -10, 8, -13), (-7, -7, -4, 5), (-3, -2, -1, -7), (2, 9, 5, -11),
    (-11, -13, -5, -13), (-1, 6, 0, -1), (5, -3, 5, 2), (-4, -13, -4, 12),
    (-9, -6, -9, 6), (-12, -10, -8, -4), (10, 2, 12, -3), (7, 12, 12, 12),
    (-7, -13, -6, 5), (-4, 9, -3, 4), (7, -1, 12, 2), (-7, 6, -5, 1),
    (-13, 11, -12, 5), (-3, 7, -2, -6), (7, -8, 12, -7), (-13, -7, -11, -12),
    (1, -3, 12, 12), (2, -6, 3, 0), (-4, 3, -2, -13), (-1, -13, 1, 9),
    (7, 1, 8, -6), (1, -1, 3, 12), (9, 1, 12, 6), (-1, -9, -1, 3),
    (-13, -13, -10, 5), (7, 7, 10, 12), (12, -5, 12, 9), (6, 3, 7, 11),
    (5, -13, 6, 10), (2, -12, 2, 3), (3, 8, 4, -6), (2, 6, 12, -13),
    (9, -12, 10, 3), (-8, 4, -7, 9), (-11, 12, -4, -6), (1, 12, 2, -8),
    (6, -9, 7, -4), (2, 3, 3, -2), (6, 3, 11, 0), (3, -3, 8, -8),
    (7, 8, 9, 3), (-11, -5, -6, -4), (-10, 11, -5, 10), (-5, -8, -3, 12),
    (-10, 5, -9, 0), (8, -1, 12, -6), (4, -6, 6, -11), (-10, 12, -8, 7),
    (4, -2, 6, 7), (-2, 0, -2, 12), (-5, -8, -5, 2), (7, -6, 10, 12),
    (-9, -13, -8, -8), (-5, -13, -5, -2), (8, -8, 9, -13), (-9, -11, -9, 0),
    (1, -8, 1, -2), (7, -4, 9, 1), (-2, 1, -1, -4), (11, -6, 12, -11),
    (-12, -9, -6, 4), (3, 7, 7, 12), (5, 5, 10, 8), (0, -4, 2, 8),
    (-9, 12, -5, -13), (0, 7, 2, 12), (-1, 2, 1, 7), (5, 11, 7, -9),
    (3, 5, 6, -8), (-13, -4, -8, 9), (-5, 9, -3, -3), (-4, -7, -3, -12),
    (6, 5, 8, 0), (-7, 6, -6, 12), (-13, 6, -5, -2), (1, -10, 3, 10),
    (4, 1, 8, -4), (-2, -2, 2, -13), (2, -12, 12, 12), (-2, -13, 0, -6),
    (4, 1, 9, 3), (-6, -10, -3, -5), (-3, -13, -1, 1), (7, 5, 12, -11),
    (4, -2, 5, -7), (-13, 9, -9, -5), (7, 1, 8, 6), (7, -8, 7, 6),
    (-7, -4, -7, 1), (-8, 11, -7, -8), (-13, 6, -12, -8), (2, 4, 3, 9),
    (10, -5, 12, 3), (-6, -5, -6, 7), (8, -3, 9, -8), (2, -12, 2, 8),
    (-11, -2, -10, 3), (-12, -13, -7, -9), (-11, 0, -10, -5), (5, -3, 11, 8),
    (-2, -13, -1, 12), (-1, -8, 0, 9), (-13, -11, -12, -5), (-10, -2, -10, 11),
    (-3, 9, -2, -13), (2, -3, 3, 2), (-9, -13, -4, 0), (-4, 6, -3, -10),
    (-4, 12, -2, -7), (-6, -11, -4, 9), (6, -3, 6, 11), (-13, 11, -5, 5),
    (11, 11, 12, 6), (7, -5, 12, -2), (-1, 12, 0, 7), (-4, -8, -3, -2),
    (-7, 1, -6, 7), (-13, -12, -8, -13), (-7, -2, -6, -8), (-8, 5, -6, -9),
    (-5, -1, -4, 5), (-13, 7, -8, 10), (1, 5, 5, -13), (1, 0, 10, -13),
    (9, 12, 10, -1), (5, -8, 10, -9), (-1, 11, 1, -13), (-9, -3, -6, 2),
    (-1, -10, 1, 12), (-13, 1, -8, -10), (8, -11, 10, -6), (2, -13, 3, -6),
    (7, -13, 12, -9), (-10, -10, -5, -7), (-10, -8, -8, -13), (4, -6, 8, 5),
    (3, 12, 8, -13), (-4, 2, -3, -3), (5, -13, 10, -12), (4, -13, 5, -1),
    (-9, 9, -4, 3), (0, 3, 3, -9), (-12, 1, -6, 1), (3, 2, 4, -8),
    (-10, -10, -10, 9), (8, -13, 12, 12), (-8, -12, -6, -5), (2, 2, 3, 7),
    (10, 6, 11, -8), (6, 8, 8, -12), (-7, 10, -6, 5), (-3, -9, -3, 9),
    (-1, -13, -1, 5), (-3, -7, -3, 4), (-8, -2, -8, 3), (4, 2, 12, 12),
    (2, -5, 3, 11), (6, -9, 11, -13), (3, -1, 7, 12), (11, -1, 12, 4),
    (-3, 0, -3, 6), (4, -11, 4, 12), (2, -4, 2, 1), (-10, -6, -8, 1),
    (-13, 7, -11, 1), (-13, 12, -11, -13), (6, 0, 11, -13), (0, -1, 1, 4),
    (-13, 3, -9, -2), (-9, 8, -6, -3), (-13, -6, -8, -2), (5, -9, 8, 10),
    (2, 7, 3, -9), (-1, -6, -1, -1), (9, 5, 11, -2), (11, -3, 12, -8),
    (3, 0, 3, 5), (-1, 4, 0, 10), (3, -6, 4, 5), (-13, 0, -10, 5),
    (5, 8, 12, 11), (8, 9, 9, -6), (7, -4, 8, -12), (-10, 4, -10, 9),
    (7, 3, 12, 4), (9, -7, 10, -2), (7, 0, 12, -2), (-1, -6, 0, -11),
), dtype=np.int32).reshape(256, 2, 2)
PATTERN.setflags(write=False)


def bin_angle(bins):
    """The angle of each bin, in degrees as ``cv2.KeyPoint.angle``: the bin's centre, exact in
    float32 (a multiple of 45 / (2 OCTANT_BINS), a power of two's fraction of 45)."""
    return ((np.asarray(bins) + 0.5) * BIN_DEGREES).astype(np.float32)


def _rotated_pattern():
    """PATTERN turned to every bin's angle, as OpenCV rounds it: float32 throughout, the angle
    to radians by float32(pi / 180), a = cos and b = sin rounded to float32, then
    x' = cvRound(x a - y b), y' = cvRound(x b + y a), each product rounded to float32 (no fused
    multiply-add) and halves to even."""
    radians = bin_angle(np.arange(BINS)) * np.float32(np.pi / 180)
    a = np.cos(radians.astype(np.float64)).astype(np.float32)[:, None, None]
    b = np.sin(radians.astype(np.float64)).astype(np.float32)[:, None, None]
    x, y = PATTERN[..., 0].astype(np.float32), PATTERN[..., 1].astype(np.float32)
    turned_x = np.rint(x * a - y * b).astype(np.int32)
    turned_y = np.rint(x * b + y * a).astype(np.int32)
    return np.stack([turned_x, turned_y], axis=-1)


#: (BINS, 256, 2, 2): bin k's sample offsets (dx, dy) of each pair.
ROTATED_PATTERN = _rotated_pattern()
ROTATED_PATTERN.setflags(write=False)
#: How far from its keypoint a moment or a sample reads.
REACH = max(PATCH_RADIUS, int(np.abs(ROTATED_PATTERN).max()))


def check_edge(edge):
    """ORB's ``edgeThreshold``: an integer of at least 0 (0 keeps every corner)."""
    return check_integer("edge", edge, least=0)


def inside_edge(x, y, width, height, edge):
    """Which keypoints ORB keeps (``KeyPointsFilter::runByImageBorder``): those in the
    rectangle from (edge, edge) to (width - edge, height - edge), the far side excluded, so
    edge <= x < width - edge; none at all in a picture of at most 2 edge pixels across."""
    if edge == 0:
        return np.ones(len(x), dtype=bool)
    if width <= 2 * edge or height <= 2 * edge:
        return np.zeros(len(x), dtype=bool)
    return (x >= edge) & (x < width - edge) & (y >= edge) & (y < height - edge)


def check_nfeatures(nfeatures):
    """ORB's ``nfeatures``: a positive integer, or None for every keypoint."""
    if nfeatures is None:
        return None
    return check_integer("nfeatures", nfeatures, least=1, expected="a positive integer or None")


def retain_best(responses, count):
    """Which of the keypoints ORB's ``KeyPointsFilter::retainBest(keypoints, count)`` keeps:
    all if there are at most ``count``, else those whose response is at least the count-th
    largest (ties at that response all stay, whatever their order)."""
    if len(responses) <= count:
        return np.ones(len(responses), dtype=bool)
    return responses >= np.partition(responses, len(responses) - count)[len(responses) - count]


def keypoints(corners, edge, nfeatures, with_harris):
    """ORB's keypoints among FAST ``corners`` (a Corners, in raster order, which they keep):
    those inside ``edge``; with ``nfeatures`` N, the 2N of highest FAST score, then, their
    Harris responses added by ``with_harris(corners)``, the N of highest Harris response, each
    cut as retain_best cuts (ORB's HARRIS_SCORE, at one level)."""
    corners = corners[inside_edge(corners.x, corners.y, corners.width, corners.height, edge)]
    if nfeatures is not None:
        corners = corners[retain_best(corners.score, 2 * nfeatures)]
    corners = with_harris(corners)
    return corners if nfeatures is None else corners[retain_best(corners.harris, nfeatures)]


def extend(picture, border=REACH):
    """``picture`` framed by ``border`` pixels of its mirror image (``BORDER_REFLECT_101``,
    the edge pixel not repeated; numpy's ``reflect``)."""
    return np.pad(picture, border, mode="reflect")


def _fma(a, b, c):
    """a * b + c rounded once to float32: the product of two float32 values and the sum are
    exact in float64 for the magnitudes of a blur of 8-bit pixels."""
    return (np.float64(a) * b + c).astype(np.float32)


def blur(image):
    """The smoothing of OpenCV's ORB, ``GaussianBlur(img, (7, 7), 2, 2, BORDER_REFLECT_101)`` on
    the picture inside its frame (a submatrix), which takes OpenCV's float path, that of
    ``sepFilter2D(img, -1, k, k)`` with the float32 BLUR_KERNEL k (see docs/spec.md): along
    each row the taps from left to right, each added by a fused multiply-add to the float32
    sum; down each column the centre tap times the row sum, then for d = 1, 2, 3 the tap d
    times (row sum d above + row sum d below), fused likewise; rounded halves to even."""
    height, width = image.shape
    taps = np.concatenate([BLUR_KERNEL[:0:-1], BLUR_KERNEL])
    framed = np.pad(image, BLUR_RADIUS, mode="reflect").astype(np.float32)
    rows = np.zeros((height + 2 * BLUR_RADIUS, width), dtype=np.float32)
    for k, tap in enumerate(taps):
        rows = _fma(framed[:, k:k + width], tap, rows)
    row = lambda d: rows[BLUR_RADIUS + d:BLUR_RADIUS + d + height]  # noqa: E731
    both = _fma(row(0), BLUR_KERNEL[0], np.float32(0))
    for d in range(1, BLUR_RADIUS + 1):
        both = _fma(row(d) + row(-d), BLUR_KERNEL[d], both)
    return np.clip(np.rint(both), 0, 255).astype(np.uint8)


def moments(extended, x, y):
    """m01 and m10 (int64 arrays) of the keypoints (x, y) over the patch, from the picture
    ``extended`` by REACH: m10 = sum u I(x + u, y + v), m01 = sum v I(x + u, y + v)."""
    m01 = np.zeros(len(x), dtype=np.int64)
    m10 = np.zeros(len(x), dtype=np.int64)
    for v in range(-PATCH_RADIUS, PATCH_RADIUS + 1):
        for u in range(-PATCH_ROWS[abs(v)], PATCH_ROWS[abs(v)] + 1):
            pixels = extended[y + REACH + v, x + REACH + u].astype(np.int64)
            m01 += v * pixels
            m10 += u * pixels
    return m01, m10


def angle_bin(m01, m10):
    """The bin of the angle atan2(m01, m10) in 0..360 degrees: floor(angle / BIN_DEGREES),
    exactly, from the integer moments; except that m01 = m10 = 0 is bin 0 and an angle of
    exactly 45 or 225 degrees (m01 = m10) is in the bin below, where OpenCV's fastAtan2 puts
    them.

    Turned by quarter turns into the first quadrant, (x, y) with x > 0 and y >= 0, the angle is
    below 45 degrees if y < x, and its bin in the octant counts the EDGE_FRACTIONS that y / x
    reaches (by cross-multiplication); above, 90 degrees less the angle has the tangent x / y,
    and the bin is OCTANT_BINS more than the count of the EDGE_FRACTIONS that x / y does not
    exceed. Works on int64 arrays (or Python ints): no product reaches 2**62.
    """
    x, y = np.asarray(m10, dtype=np.int64), np.asarray(m01, dtype=np.int64)
    # Quadrant q holds x > 0, y >= 0 turned by q quarter turns.
    quadrant = np.where(y >= 0, np.where(x > 0, 0, np.where(y > 0, 1, 2)), np.where(x < 0, 2, 3))
    x, y = np.choose(quadrant, (x, y, -x, -y)), np.choose(quadrant, (y, -x, -y, x))
    # On the diagonal through the first and third quadrants fastAtan2 gives 44.99 and 224.99
    # degrees: those angles take the octant below (in the other two it gives 135 and 315).
    lower = (y < x) | ((y == x) & (quadrant % 2 == 0))
    steps = sum(np.where(lower, y * edge.denominator >= x * edge.numerator,
                         x * edge.denominator <= y * edge.numerator).astype(np.int64)
                for edge in EDGE_FRACTIONS)
    octant_bin = np.where(lower, steps, OCTANT_BINS + steps)
    return np.where((x == 0) & (y == 0), 0, 2 * OCTANT_BINS * quadrant + octant_bin)


def describe(smoothed, x, y, bins):
    """The (N, 32) uint8 descriptors of the keypoints (x, y) with their bins, from the smoothed
    picture ``smoothed`` (already extended by REACH): bit j of byte i (bit 8i + j) is set if the
    pair's first sample is darker than its second."""
    offsets = ROTATED_PATTERN[bins]                            # (N, 256, 2, 2)
    columns = x[:, None, None] + REACH + offsets[..., 0]
    rows = y[:, None, None] + REACH + offsets[..., 1]
    samples = smoothed[rows, columns]
    bits = (samples[..., 0] < samples[..., 1]).reshape(-1, DESCRIPTOR_BYTES, 8)
    return np.packbits(bits, axis=-1, bitorder="little")[..., 0]
