"""The detectors the quality benchmark compares: cornerpipe configurations, run through the
CPU path (bit-exact with the processor, so their figures are the hardware's), and OpenCV's
FAST, ORB (one level and eight), GFTT (Shi-Tomasi and Harris) and SIFT as references.

Every detector gives its keypoints strongest first by its own response, so that its ``n``
strongest are the first ``n``.
"""

from dataclasses import dataclass, field

import numpy as np

from .. import spec
from ..spec import ParameterError

__all__ = ["Detector", "configuration", "reference", "REFERENCES", "DEFAULT_CONFIGURATIONS",
           "PREFILTERS", "RANKS"]

#: The prefilters a configuration may name (``opencv+gauss3``).
PREFILTERS = tuple(spec.PREFILTERS)
#: The responses a configuration may rank by besides the corner score (``opencv+harris``).
RANKS = ("harris",)
#: The grid a configuration may spread its keypoints over (``opencv+grid``): cells of 32 x 32
#: pixels, at most PER_CELL each (the gateware's most), capped every cell's best first, then the
#: strongest of the rest (:func:`cornerpipe.grid.strongest`); ``+fallback`` adds ORB-SLAM's
#: second threshold (its 7 against 20: about a third of the main one) where a cell found none.
GRID, PER_CELL = (32, 32), 16

#: cornerpipe's configurations in the default report.
DEFAULT_CONFIGURATIONS = ("kraft2008", "opencv", "opencv+harris", "opencv+gauss3",
                          "opencv+gauss5", "opencv+gauss3+harris", "opencv+gauss5+harris",
                          "kraft2008+gauss3", "opencv+grid", "opencv+harris+grid",
                          "opencv+grid+fallback", "opencv+orb")

#: OpenCV's detectors, by the names the report gives them.
REFERENCES = ("cv2-fast", "orb-1", "orb-8", "gftt", "gftt-harris", "sift")


@dataclass(frozen=True)
class Detector:
    """One detector: ``keypoints(pixels, n, threshold)`` gives its ``n`` strongest (x, y),
    strongest first; one with descriptors (:attr:`describes`) gives (points, descriptors,
    OpenCV norm) from ``features(pixels, n, threshold)``."""
    name: str
    hardware: bool          # a cornerpipe configuration, which the processor computes too
    options: dict = field(default_factory=dict)

    @property
    def describes(self):
        return self.options.get("orb", False) if self.hardware else self.name in _DESCRIBED

    def keypoints(self, pixels, n, threshold):
        return self.features(pixels, n, threshold)[0] if self.describes else \
            self._keypoints(pixels, n, threshold)

    def _keypoints(self, pixels, n, threshold):
        if self.hardware:
            return _cornerpipe(pixels, n, threshold, **self.options)
        return _OPENCV[self.name](pixels, n, threshold)

    def features(self, pixels, n, threshold):
        if self.hardware:
            return _cornerpipe_features(pixels, n, threshold, **self.options)
        return _DESCRIBED[self.name](pixels, n, threshold)


def configuration(name):
    """The :class:`Detector` of a cornerpipe configuration: a preset, then ``+`` and any of
    a prefilter (:data:`PREFILTERS`), a ranking (:data:`RANKS`), ``grid`` and, after it,
    ``fallback`` (:data:`GRID`), e.g. ``opencv+gauss3`` or ``opencv+harris+grid``."""
    preset, *parts = name.split("+")
    if preset not in spec.PRESETS:
        raise ParameterError("configurations", f"{name!r} must start with a preset "
                                               f"({', '.join(spec.PRESETS)})")
    options = {"preset": preset}
    for part in parts:
        if part in PREFILTERS and "prefilter" not in options:
            options["prefilter"] = part
        elif part in RANKS and "rank" not in options:
            options["rank"] = part
        elif part == "grid" and "grid" not in options:
            options["grid"] = True
        elif part == "fallback" and "grid" in options and "fallback" not in options:
            options["fallback"] = True
        elif part == "orb" and preset == "opencv" and len(options) == 1:
            options["orb"] = True
        else:
            raise ParameterError("configurations", f"{name!r}: {part!r} is not a prefilter "
                                 f"({', '.join(PREFILTERS)}), a ranking ({', '.join(RANKS)}), "
                                 "grid or fallback after grid, or orb alone after opencv, or is "
                                 "given twice")
    return Detector(name, True, options)


def reference(name):
    """The :class:`Detector` of one of OpenCV's (:data:`REFERENCES`)."""
    if name not in REFERENCES:
        raise ParameterError("references", f"{name!r} is not one of {', '.join(REFERENCES)}")
    return Detector(name, False)


def _cornerpipe(pixels, n, threshold, *, preset, prefilter=None, rank="score", grid=False,
                fallback=False):
    """``detect``'s ``n`` best, in the order it gives them: strongest first by ``rank``, or
    with the grid every cell's best first (so that the first of them are the grid's too)."""
    from ..detect import detect
    options = {"prefilter": prefilter} if prefilter else {}
    if grid:
        options.update(grid=GRID, per_cell=PER_CELL)
    if fallback:
        options["fallback_threshold"] = max(1, threshold * 7 // 20)
    corners = detect(pixels, threshold, preset=preset, max_corners=n, rank=rank, **options)
    return np.column_stack([corners.x, corners.y]).astype(np.float64)


def _cornerpipe_features(pixels, n, threshold, *, preset, orb):
    """ORB features at one level (:func:`cornerpipe.features`), ORB's ``n`` best."""
    import cv2

    from ..detect import features
    found = features(pixels, threshold, nfeatures=n)
    order = np.argsort(-found.harris, kind="stable")
    points = np.column_stack([found.x, found.y]).astype(np.float64)[order]
    return points, found.descriptors[order], cv2.NORM_HAMMING


def _described(make, norm):
    """An OpenCV detector-extractor's ``n`` best features, strongest first."""
    def extract(pixels, n, threshold):
        import cv2
        keypoints, descriptors = make(cv2, n).detectAndCompute(pixels, None)
        points = np.array([keypoint.pt for keypoint in keypoints], dtype=np.float64)
        order = _strongest_order(keypoints, n)
        if descriptors is None:
            descriptors = np.zeros((0, 32), np.uint8)
        return points.reshape(-1, 2)[order], descriptors[order], getattr(cv2, norm)
    return extract


def _strongest_order(keypoints, n):
    """The indices of OpenCV ``keypoints``, strongest first (of equal responses, in the order
    OpenCV gave them), one per position (SIFT gives a point once per orientation), at most
    ``n``."""
    points = np.array([keypoint.pt for keypoint in keypoints], dtype=np.float64).reshape(-1, 2)
    response = np.array([keypoint.response for keypoint in keypoints], dtype=np.float64)
    order = np.argsort(-response, kind="stable")
    _, first = np.unique(points[order], axis=0, return_index=True)
    return order[np.sort(first)][:n]


def _strongest(keypoints, n):
    """The (x, y) of OpenCV ``keypoints`` in :func:`_strongest_order`."""
    points = np.array([keypoint.pt for keypoint in keypoints], dtype=np.float64).reshape(-1, 2)
    return points[_strongest_order(keypoints, n)]


def _fast(pixels, n, threshold):
    import cv2
    detector = cv2.FastFeatureDetector_create(threshold=int(threshold), nonmaxSuppression=True,
                                              type=cv2.FAST_FEATURE_DETECTOR_TYPE_9_16)
    return _strongest(detector.detect(pixels), n)


def _gftt(harris):
    def detect(pixels, n, threshold):
        import cv2
        detector = cv2.GFTTDetector_create(maxCorners=n, qualityLevel=0.001, minDistance=1,
                                           blockSize=3, useHarrisDetector=harris)
        return _strongest(detector.detect(pixels), n)
    return detect


_DESCRIBED = {
    "orb-1": _described(lambda cv2, n: cv2.ORB_create(nfeatures=n, nlevels=1), "NORM_HAMMING"),
    "orb-8": _described(lambda cv2, n: cv2.ORB_create(nfeatures=n, nlevels=8), "NORM_HAMMING"),
    "sift": _described(lambda cv2, n: cv2.SIFT_create(nfeatures=n), "NORM_L2"),
}
_OPENCV = {"cv2-fast": _fast, "gftt": _gftt(False), "gftt-harris": _gftt(True)}
