"""The quality benchmark's runs: every detector on every pair, at every count, scored by
:mod:`.metrics`, and the scores averaged over the pictures of each level."""

import hashlib
import threading
from collections import defaultdict

import numpy as np

from ..batch import ordered_map
from .metrics import HOMOGRAPHY_PX, coverage, match_pair, score_pair

__all__ = ["score", "average", "DEFAULT_COUNTS", "DEFAULT_EPSILONS", "DEFAULT_THRESHOLD",
           "DEFAULT_MARGIN"]

#: The counts each detector is compared at (its N strongest), and the distances (px) within
#: which a keypoint is repeated.
DEFAULT_COUNTS = (100, 300, 500, 1000)
DEFAULT_EPSILONS = (1, 2, 3, 5)
#: The FAST threshold of cornerpipe's configurations and OpenCV's FAST: low, so that every
#: picture has more corners than the largest count, and the count, not the threshold, decides.
DEFAULT_THRESHOLD = 5
#: Keypoints closer than this to the edge of either picture are left out: ORB finds none
#: within its edgeThreshold of 31, and no detector is charged for what it cannot see.
DEFAULT_MARGIN = 32

_memo, _memo_lock = {}, threading.Lock()


def _found(detector, pixels, count, threshold):
    """What ``detector`` finds in ``pixels``: its features (points, descriptors, norm) if it
    describes them, else its keypoints."""
    if detector.describes:
        return detector.features(pixels, count, threshold)
    return detector.keypoints(pixels, count, threshold)


def _kept(detector, pixels, count, threshold):
    """:func:`_found`, kept for a picture that many pairs share (the unwarped one)."""
    key = (detector.name, hashlib.sha1(pixels.tobytes()).hexdigest(), pixels.shape, count,
           threshold)
    with _memo_lock:
        found = _memo.get(key)
    if found is None:
        found = _found(detector, pixels, count, threshold)
        with _memo_lock:
            if len(_memo) > 4096:
                _memo.clear()
            _memo[key] = found
    return found


def _score_one(task):
    pair, detectors, counts, epsilons, threshold, margin = task
    largest = max(counts)
    rows = []
    for detector in detectors:
        found_a = _kept(detector, pair.a, largest, threshold)
        found_b = _found(detector, pair.b, largest, threshold)
        points_a, points_b = (found_a[0], found_b[0]) if detector.describes else \
            (found_a, found_b)
        figures = {}
        for count in counts:
            a, b = points_a[:count], points_b[:count]
            scores = score_pair(a, b, pair.homography, pair.a.shape, pair.b.shape, epsilons,
                                margin)
            figures[count] = {
                "keypoints": [len(a), len(b)],
                "counted": scores.counted,
                "repeatability": scores.repeatability,
                "localisation_px": scores.localisation,
                "coverage": (coverage(a, pair.a.shape) + coverage(b, pair.b.shape)) / 2,
            }
            if detector.describes:
                matched = match_pair(tuple(part[:count] if index < 2 else part
                                           for index, part in enumerate(found_a)),
                                     tuple(part[:count] if index < 2 else part
                                           for index, part in enumerate(found_b)),
                                     pair.homography, pair.a.shape, pair.b.shape, epsilons,
                                     margin)
                error = matched["homography_error_px"]
                figures[count].update(
                    matching_score=matched["matching_score"], homography_error_px=error,
                    homography_success=float(error is not None and error <= HOMOGRAPHY_PX))
        rows.append({"family": pair.family, "level": pair.level, "source": pair.source,
                     "detector": detector.name, "hardware": detector.hardware,
                     "counts": figures})
    return rows


def score(pairs, detectors, *, counts=DEFAULT_COUNTS, epsilons=DEFAULT_EPSILONS,
          threshold=DEFAULT_THRESHOLD, margin=DEFAULT_MARGIN, jobs=None, scheduler=None):
    """Yield, for each of ``pairs`` in order, the rows of every one of ``detectors`` on it
    (dicts: family, level, source, detector, hardware, and per count the keypoints found, those
    counted, repeatability and localisation error per epsilon, and coverage)."""
    tasks = ((pair, tuple(detectors), tuple(counts), tuple(epsilons), threshold, margin)
             for pair in pairs)
    yield from ordered_map(_score_one, tasks, jobs=jobs, scheduler=scheduler)


def _mean(values):
    values = [value for value in values if value is not None]
    return float(np.mean(values)) if values else None


def average(rows):
    """The rows of each (family, level, detector) averaged over their sources: the same
    shape, with ``sources`` the number averaged."""
    groups = defaultdict(list)
    for row in rows:
        groups[row["family"], row["level"], row["detector"]].append(row)
    averaged = []
    for (family, level, detector), group in groups.items():
        counts = {}
        for count in group[0]["counts"]:
            per = [row["counts"][count] for row in group]
            counts[count] = {
                "counted": int(sum(figure["counted"] for figure in per)),
                "repeatability": {epsilon: _mean(figure["repeatability"][epsilon]
                                                 for figure in per)
                                  for epsilon in per[0]["repeatability"]},
                "localisation_px": {epsilon: _mean(figure["localisation_px"][epsilon]
                                                   for figure in per)
                                    for epsilon in per[0]["localisation_px"]},
                "coverage": _mean(figure["coverage"] for figure in per),
            }
            if "matching_score" in per[0]:
                counts[count].update(
                    matching_score={epsilon: _mean(figure["matching_score"][epsilon]
                                                   for figure in per)
                                    for epsilon in per[0]["matching_score"]},
                    homography_success=_mean(figure["homography_success"] for figure in per))
        averaged.append({"family": family, "level": level, "detector": detector,
                         "hardware": group[0]["hardware"], "sources": len(group),
                         "counts": counts})
    return averaged
