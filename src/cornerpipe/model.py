"""The golden model: the spec evaluated on a whole image with numpy, no loop over pixels.

It is deliberately plain; every faster path (the CPU kernel, the gateware) is tested against it.
"""

from dataclasses import replace

import numpy as np

from . import harris, orb, spec
from .results import CornerMaps

__all__ = ["reference_maps", "reference_harris", "reference_features"]


def reference_maps(image, params):
    """Per-pixel candidate flag (the segment test), score and corner flag (after NMS) for a
    checked ``image``."""
    height, width = image.shape
    r = spec.RADIUS
    pixels = image.astype(np.int16)  # I_x - I_p - t must not wrap around
    edge = spec.prefilter_radius(params.prefilter)
    if edge:
        # The filtered picture where it is defined; the pixels left in the frame around it are
        # read only by pixels in the grown border, which are never corners.
        pixels[edge:height - edge, edge:width - edge] = spec.prefilter(image, params.prefilter)
    centre = pixels[r:height - r, r:width - r]
    ring = np.stack([pixels[r + dy:height - r + dy, r + dx:width - r + dx]
                     for dx, dy in spec.CIRCLE])

    t, n = params.threshold, params.arc_length
    inner_candidate = (spec.arc_test(spec.is_bright(ring, centre, t), n)
                       | spec.arc_test(spec.is_dark(ring, centre, t), n))
    if params.score == "sad":
        inner_score = spec.score_sad(ring, centre, t)
    else:
        inner_score = spec.score_max_threshold(ring, centre, n)

    # Border pixels are never corners: the interior results sit in a frame of zeros, as wide
    # as the border (3, and the prefilter's radius more).
    b = params.options.border
    candidate = np.zeros(image.shape, dtype=bool)
    candidate[r:height - r, r:width - r] = inner_candidate
    candidate[:b] = candidate[height - b:] = candidate[:, :b] = candidate[:, width - b:] = False
    score = np.zeros(image.shape, dtype=np.int32)
    score[r:height - r, r:width - r] = inner_score
    score[~candidate] = 0
    corner = spec.non_max_suppression(score, candidate, params.nms, params.nms_ties)
    return CornerMaps(candidate=candidate, score=score, corner=corner, params=params)


def reference_harris(image, corners):
    """``corners`` of ``image`` with their Harris responses (:mod:`cornerpipe.harris`)."""
    a, b, c = harris.sums(image, corners.x, corners.y)
    return replace(corners, harris=harris.response(a, b, c),
                   harris_exact=harris.exact_response(a, b, c))


def reference_features(image, params, edge, nfeatures=None):
    """ORB features (:mod:`cornerpipe.orb`) of a checked ``image``: ORB's keypoints among the
    corners of ``params`` (the ``opencv`` preset), with their Harris responses, angles and
    descriptors."""
    corners = orb.keypoints(reference_maps(image, params).corners(), edge, nfeatures,
                            lambda kept: reference_harris(image, kept))
    m01, m10 = orb.moments(orb.extend(image), corners.x, corners.y)
    bins = orb.angle_bin(m01, m10)
    # OpenCV smooths the picture only: its frame stays unfiltered.
    smoothed = orb.extend(image)
    smoothed[orb.REACH:-orb.REACH, orb.REACH:-orb.REACH] = orb.blur(image)
    return replace(corners, angle=orb.bin_angle(bins),
                   descriptors=orb.describe(smoothed, corners.x, corners.y, bins))
