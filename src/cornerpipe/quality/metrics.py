"""How good a detector's keypoints are on a pair of pictures with a known homography:
repeatability at equal counts, localisation error and spatial coverage.

Repeatability follows Rosten and Drummond (and Mikolajczyk's protocol for what counts): each
detector gives its ``n`` strongest keypoints in each picture; a keypoint counts only where
both pictures see it, that is when it and its image under the homography lie at least
``margin`` pixels inside their pictures; a counted keypoint is *repeated* when a counted
keypoint of the other picture lies within ``epsilon`` pixels of its image. Both directions are
pooled: repeatability is (repeated in A + repeated in B) / (counted in A + counted in B).

Nearest neighbours come from a k-d tree (scipy's ``cKDTree``), never from an N x N table.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["PairScores", "project", "visible", "score_pair", "coverage", "match_pair", "CELL",
           "HOMOGRAPHY_PX"]

#: The side of the grid cells of the coverage figure, in pixels.
CELL = 32
#: A homography estimated from the matches is a success when it puts the first picture's
#: corners within this many pixels (mean) of where the true one does (HPatches' middle
#: threshold).
HOMOGRAPHY_PX = 5.0


def project(homography, points):
    """``points`` ((k, 2) x, y) mapped by the 3 x 3 ``homography``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ones = np.ones((len(points), 1))
    mapped = np.hstack([points, ones]) @ np.asarray(homography, dtype=np.float64).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return mapped[:, :2] / mapped[:, 2:3]


def _inside(points, shape, margin):
    height, width = shape
    x, y = points[:, 0], points[:, 1]
    return ((x >= margin) & (y >= margin) & (x <= width - 1 - margin)
            & (y <= height - 1 - margin) & np.isfinite(x) & np.isfinite(y))


def visible(points, own_shape, other_shape, homography, margin):
    """Which of ``points`` both pictures see: at least ``margin`` pixels inside their own
    picture, and mapped by ``homography`` at least ``margin`` pixels inside the other."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return _inside(points, own_shape, margin) & _inside(project(homography, points),
                                                        other_shape, margin)


def _nearest(points, targets):
    """The distance from each of ``points`` to the nearest of ``targets`` (inf if none)."""
    if len(points) == 0:
        return np.zeros(0)
    if len(targets) == 0:
        return np.full(len(points), np.inf)
    from scipy.spatial import cKDTree
    distances, _ = cKDTree(targets).query(points, k=1)
    return distances


@dataclass(frozen=True)
class PairScores:
    """The figures of one detector on one pair at one count, per epsilon."""
    counted: int                 # keypoints both pictures see, A's and B's together
    repeatability: dict          # epsilon -> share of the counted keypoints repeated
    localisation: dict           # epsilon -> mean distance of the repeated ones (px), or None


def score_pair(points_a, points_b, homography, shape_a, shape_b, epsilons, margin):
    """Repeatability and localisation error of keypoints ``points_a`` in picture A and
    ``points_b`` in B, where ``homography`` maps A's pixels to B's (a :class:`PairScores`)."""
    homography = np.asarray(homography, dtype=np.float64)
    inverse = np.linalg.inv(homography)
    points_a = np.asarray(points_a, dtype=np.float64).reshape(-1, 2)
    points_b = np.asarray(points_b, dtype=np.float64).reshape(-1, 2)
    seen_a = points_a[visible(points_a, shape_a, shape_b, homography, margin)]
    seen_b = points_b[visible(points_b, shape_b, shape_a, inverse, margin)]
    distances = np.concatenate([_nearest(project(homography, seen_a), seen_b),
                                _nearest(project(inverse, seen_b), seen_a)])
    counted = len(distances)
    repeatability, localisation = {}, {}
    for epsilon in epsilons:
        repeated = distances[distances <= epsilon]
        repeatability[epsilon] = len(repeated) / counted if counted else 0.0
        localisation[epsilon] = float(repeated.mean()) if len(repeated) else None
    return PairScores(counted=counted, repeatability=repeatability, localisation=localisation)


def coverage(points, shape, cell=CELL):
    """The share of the ``cell`` x ``cell`` grid cells of a picture of ``shape`` that hold at
    least one of ``points`` (the last cells of a row or column may be smaller)."""
    height, width = shape
    columns, rows = -(-width // cell), -(-height // cell)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return 0.0
    column = np.clip(np.floor(points[:, 0] / cell).astype(np.int64), 0, columns - 1)
    row = np.clip(np.floor(points[:, 1] / cell).astype(np.int64), 0, rows - 1)
    return len(np.unique(row * columns + column)) / (rows * columns)


def _corner_error(estimated, true, shape):
    height, width = shape
    corners = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]],
                       dtype=np.float64)
    return float(np.mean(np.hypot(*(project(estimated, corners)
                                    - project(true, corners)).T)))


def match_pair(features_a, features_b, homography, shape_a, shape_b, epsilons, margin):
    """How well descriptors match across a pair: ``features_*`` are (points, descriptors,
    norm) of each picture (norm: OpenCV's NORM_HAMMING or NORM_L2). Of the keypoints both
    pictures see, the cross-checked nearest descriptors are matched; the matching score is
    the share of correct matches (within epsilon of the true position) in the smaller of the
    two sets; RANSAC's homography from the matches is scored by the mean distance of A's
    corners under it to under the true one. Returns {"matching_score": {epsilon: share},
    "homography_error_px": px or None}."""
    import cv2
    homography = np.asarray(homography, dtype=np.float64)
    (points_a, descriptors_a, norm), (points_b, descriptors_b, _) = features_a, features_b
    seen_a = visible(points_a, shape_a, shape_b, homography, margin)
    seen_b = visible(points_b, shape_b, shape_a, np.linalg.inv(homography), margin)
    points_a, descriptors_a = np.asarray(points_a)[seen_a], descriptors_a[seen_a]
    points_b, descriptors_b = np.asarray(points_b)[seen_b], descriptors_b[seen_b]
    smaller = min(len(points_a), len(points_b))
    if smaller == 0:
        return {"matching_score": dict.fromkeys(epsilons, 0.0),
                "homography_error_px": None}
    matches = cv2.BFMatcher(norm, crossCheck=True).match(descriptors_a, descriptors_b)
    pairs = np.array([(m.queryIdx, m.trainIdx) for m in matches], dtype=np.int64).reshape(-1, 2)
    source, target = points_a[pairs[:, 0]], points_b[pairs[:, 1]]
    distances = np.hypot(*(project(homography, source) - target).T) if len(pairs) else \
        np.zeros(0)
    error = None
    if len(pairs) >= 4:
        estimated, _ = cv2.findHomography(source.astype(np.float32), target.astype(np.float32),
                                          cv2.RANSAC, 3.0)
        if estimated is not None:
            error = _corner_error(estimated, homography, shape_a)
    return {"matching_score": {epsilon: float((distances <= epsilon).sum() / smaller)
                               for epsilon in epsilons},
            "homography_error_px": error}
