"""The FAST detector contract, in one place.

Everything here is what docs/spec.md states: the Bresenham circle, the bright/dark rule, the arc
(segment) test, the two scores, the non-maximum suppression rule, the presets and the parameter
checks. The golden model (:mod:`cornerpipe.model`), the CPU kernel (:mod:`cornerpipe.cpu`) and the
gateware generator (:mod:`cornerpipe.gateware`) all import it, so a change to the contract is a
change in one file.

The rules are written on integer arrays so that numpy evaluates them for a whole image at once;
the gateware uses the same tables (:data:`CIRCLE`, :func:`arcs`) to wire its trees.
"""

import numbers
from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = [
    "CIRCLE", "RADIUS", "BORDER", "SCORES", "NMS_SIZES", "NMS_TIES", "PRESETS",
    "SCORE_BITS", "DetectorOptions", "DetectorParams", "resolve_options", "resolve_params",
    "check_image",
    "arcs", "is_bright", "is_dark", "arc_test", "score_sad", "score_max_threshold",
    "non_max_suppression",
]

#: The 16-pixel Bresenham circle of radius 3 as (dx, dy), clockwise from the top.
CIRCLE = (
    (0, -3), (1, -3), (2, -2), (3, -1), (3, 0), (3, 1), (2, 2), (1, 3),
    (0, 3), (-1, 3), (-2, 2), (-3, 1), (-3, 0), (-3, -1), (-2, -2), (-1, -3),
)
RADIUS = 3
#: Pixels closer than this to an edge are never corners.
BORDER = RADIUS

SCORES = ("sad", "max-threshold")
#: Bits a score needs: 16 terms of at most 255 for ``sad``; at most 254 for ``max-threshold``.
SCORE_BITS = {"sad": 12, "max-threshold": 8}
NMS_SIZES = (0, 3, 5)
NMS_TIES = ("keep", "suppress")
ARC_LENGTHS = range(9, 17)
THRESHOLDS = range(256)

PRESETS = {
    # The seed paper's processor (Kraft, Schmidt, Kasinski 2008): eq. 1 score, 5 x 5 NMS that
    # discards only corners "with V lower than its neighbours".
    "kraft2008": dict(arc_length=9, score="sad", nms=5, nms_ties="keep"),
    # cv2.FastFeatureDetector_create(t, True, TYPE_9_16).
    "opencv": dict(arc_length=9, score="max-threshold", nms=3, nms_ties="suppress"),
}
DEFAULT_PRESET = "kraft2008"
#: The threshold of the paper's figures: the command line's default, the demo's, the one the
#: synthesis reports simulate a frame at, and the IP core's THRESHOLD after reset.
DEFAULT_THRESHOLD = 35


@dataclass(frozen=True)
class DetectorOptions:
    """The checked parameters fixed when gateware is generated: everything but the threshold."""
    arc_length: int
    score: str
    nms: int
    nms_ties: str
    preset: str

    @property
    def nms_radius(self):
        return self.nms // 2

    def to_dict(self):
        return asdict(self)

    def describe(self, threshold=None, *, preset=True):
        """The options in words, as every message and report gives them: "preset kraft2008,
        t=35, n=9, score sad, nms 5x5 keep ties" (the threshold only when given)."""
        nms = "off" if self.nms == 0 else f"{self.nms}x{self.nms} {self.nms_ties} ties"
        parts = [f"preset {self.preset}"] if preset else []
        if threshold is not None:
            parts.append(f"t={threshold}")
        parts += [f"n={self.arc_length}", f"score {self.score}", f"nms {nms}"]
        return ", ".join(parts)


_OPTION_NAMES = frozenset(field.name for field in fields(DetectorOptions))


@dataclass(frozen=True)
class DetectorParams:
    """A complete, checked set of detection parameters: the threshold and the
    :class:`DetectorOptions`, whose fields read through (``params.score`` is
    ``params.options.score``)."""
    threshold: int
    options: DetectorOptions

    def __getattr__(self, name):
        # Only called for names the instance does not have: the options' fields.
        if name in _OPTION_NAMES:
            return getattr(self.options, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def to_dict(self):
        """Flat: the threshold, then the options' fields."""
        return {"threshold": self.threshold, **self.options.to_dict()}

    def describe(self):
        return self.options.describe(self.threshold)


def _check_int(name, value, allowed):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer in {allowed.start}..{allowed.stop - 1}, "
                        f"not {value!r}")
    if value not in allowed:
        raise ValueError(f"{name} must be an integer in {allowed.start}..{allowed.stop - 1}, "
                         f"not {value!r}")
    return int(value)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(str, choices))}, not {value!r}")
    return value


def resolve_options(preset=DEFAULT_PRESET, *, arc_length=None, score=None, nms=None,
                    nms_ties=None):
    """Check the options and fill the ones left as ``None`` from ``preset``."""
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, not {preset!r}")
    base = PRESETS[preset]
    arc_length = _check_int("arc_length", base["arc_length"] if arc_length is None
                            else arc_length, ARC_LENGTHS)
    score = _check_choice("score", base["score"] if score is None else score, SCORES)
    nms = base["nms"] if nms is None else nms
    if isinstance(nms, bool) or not isinstance(nms, numbers.Integral) or nms not in NMS_SIZES:
        raise ValueError(f"nms must be one of 0, 3, 5, not {nms!r}")
    nms_ties = _check_choice("nms_ties", base["nms_ties"] if nms_ties is None else nms_ties,
                             NMS_TIES)
    return DetectorOptions(arc_length, score, int(nms), nms_ties, preset)


def resolve_params(threshold, preset=DEFAULT_PRESET, *, arc_length=None, score=None, nms=None,
                   nms_ties=None):
    """Check the parameters and fill the ones left as ``None`` from ``preset``."""
    threshold = _check_int("threshold", threshold, THRESHOLDS)
    options = resolve_options(preset, arc_length=arc_length, score=score, nms=nms,
                              nms_ties=nms_ties)
    return DetectorParams(threshold, options)


def check_image(image, name="image"):
    """Reject anything that is not a 2-D ``uint8`` array of at least 7 x 7."""
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, not {type(image).__name__}")
    if image.dtype != np.uint8:
        raise TypeError(f"{name} must have dtype uint8, not {image.dtype}")
    if image.ndim != 2:
        raise ValueError(f"{name} must be 2-D (height, width), not {image.ndim}-D with shape "
                         f"{image.shape}")
    size = 2 * RADIUS + 1
    if image.shape[0] < size or image.shape[1] < size:
        raise ValueError(f"{name} must be at least {size} x {size} pixels, not "
                         f"{image.shape[1]} x {image.shape[0]} (width x height)")
    return image


def arcs(arc_length):
    """The 16 arcs of ``arc_length`` circularly contiguous circle indices."""
    return tuple(tuple((start + k) % 16 for k in range(arc_length)) for start in range(16))


# The rules below take integer arrays: ``ring`` has the 16 circle pixels on axis 0 (in CIRCLE
# order), ``centre`` broadcasts against ``ring[0]``. Use a signed type wide enough for I_x - I_p.

def is_bright(ring, centre, threshold):
    return ring > centre + threshold


def is_dark(ring, centre, threshold):
    return ring < centre - threshold


def arc_test(flags, arc_length):
    """True where some arc of ``arc_length`` contiguous flags (axis 0, circular) is all set."""
    return np.logical_or.reduce([np.logical_and.reduce(flags[list(arc)]) for arc in
                                 arcs(arc_length)])


def score_sad(ring, centre, threshold):
    """Kraft 2008 eq. 1: the larger of the bright and dark sums over *all* such pixels."""
    bright_sum = np.where(is_bright(ring, centre, threshold), ring - centre - threshold, 0)
    dark_sum = np.where(is_dark(ring, centre, threshold), centre - ring - threshold, 0)
    return np.maximum(bright_sum.sum(axis=0), dark_sum.sum(axis=0))


def score_max_threshold(ring, centre, arc_length):
    """OpenCV's score: the largest t' at which p is still a corner, i.e. the best arc's smallest
    margin minus 1. Only meaningful where p is a corner."""
    margin = ring - centre
    best = np.maximum.reduce([np.maximum(margin[list(arc)].min(axis=0),
                                         (-margin[list(arc)]).min(axis=0))
                              for arc in arcs(arc_length)])
    return best - 1


def non_max_suppression(score, candidate, size, ties):
    """The corners: the candidates (the segment test's map) that beat every other pixel of the
    ``size`` x ``size`` window centred on them.

    ``score`` is the full score map (0 for non-candidates); pixels outside the image count as
    0. ``ties="keep"`` keeps p when V_p >= V_q for all q, ``"suppress"`` needs V_p > V_q.
    """
    if size == 0:
        return candidate.copy()
    half = size // 2
    height, width = score.shape
    padded = np.pad(score, half)
    beats = np.greater_equal if ties == "keep" else np.greater
    corner = candidate.copy()
    for dy in range(-half, half + 1):
        for dx in range(-half, half + 1):
            if dx or dy:
                neighbour = padded[half + dy:half + dy + height, half + dx:half + dx + width]
                corner &= beats(score, neighbour)
    return corner
