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
    "SCORE_BITS", "DetectorOptions", "DetectorParams", "ParameterError", "check_integer",
    "resolve_options", "resolve_params", "check_image", "check_mask",
    "arcs", "is_bright", "is_dark", "arc_test", "score_sad", "score_max_threshold",
    "non_max_suppression", "PREFILTERS", "prefilter_radius", "prefilter_shift",
    "prefilter",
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
#: The threshold of the paper's figures: the command line's default and the Python API's
#: (detect, corner_maps, simulate, resolve_params), the demo's, the one the synthesis reports
#: simulate a frame at, and the IP core's THRESHOLD after reset.
DEFAULT_THRESHOLD = 35

#: The prefilters before the segment test: binomial kernels, applied along rows, then along
#: columns, as OpenCV's 8-bit ``GaussianBlur(image, (k, k), 0)`` computes them (its fixed-point
#: path, for these sizes exact: the integer sum of the k x k product kernel, rounded half up).
PREFILTERS = {"gauss3": (1, 2, 1), "gauss5": (1, 4, 6, 4, 1)}


@dataclass(frozen=True)
class DetectorOptions:
    """The checked parameters fixed when gateware is generated: everything but the threshold."""
    arc_length: int
    score: str
    nms: int
    nms_ties: str
    preset: str
    prefilter: str | None = None

    @property
    def nms_radius(self):
        return self.nms // 2

    @property
    def border(self):
        """Pixels closer than this to an edge are never corners: 3, and the prefilter's
        radius more (the filtered picture is defined only that far in)."""
        return BORDER + prefilter_radius(self.prefilter)

    def to_dict(self):
        record = asdict(self)
        if self.prefilter is None:
            # As before there were prefilters: the JSON records and the builds' keys.
            del record["prefilter"]
        return record

    def describe(self, threshold=None, *, preset=True):
        """The options in words, as every message and report gives them: "preset kraft2008,
        t=35, n=9, score sad, nms 5x5 keep ties" (the threshold only when given)."""
        nms = "off" if self.nms == 0 else f"{self.nms}x{self.nms} {self.nms_ties} ties"
        parts = [f"preset {self.preset}"] if preset else []
        if threshold is not None:
            parts.append(f"t={threshold}")
        parts += [f"n={self.arc_length}", f"score {self.score}", f"nms {nms}"]
        if self.prefilter is not None:
            parts.append(f"prefilter {self.prefilter}")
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


class ParameterError(ValueError):
    """A value that a parameter does not take.

    ``parameter`` is the parameter's name as the library spells it (``max_width``), ``reason``
    what is wrong with the value ("must be an integer in 0..255, not 300"); ``str(error)`` is
    the two together. A reason that names other parameters writes each as ``{name}`` and lists
    it in ``mentions``, so that a caller who knows
    the parameters by other names (the command line's ``--max-width``) can word the whole
    message in its own terms with :meth:`worded`. ``parameter`` is None for a problem that is
    not one parameter's but names some (a picture that needs ``from_16_bit``).
    """

    def __init__(self, parameter, reason, mentions=()):
        super().__init__(parameter, reason, tuple(mentions))
        self.parameter, self.reason, self.mentions = parameter, reason, tuple(mentions)

    def worded(self, name=str):
        """The message, with every parameter it names called ``name(parameter)``."""
        reason = self.reason
        for each in self.mentions:
            reason = reason.replace(f"{{{each}}}", name(each))
        return reason if self.parameter is None else f"{name(self.parameter)} {reason}"

    def __str__(self):
        return self.worded()


def check_integer(name, value, *, least=None, most=None, choices=None, expected=None):
    """``value`` as an ``int`` if it is one that the integer parameter ``name`` takes; else
    :class:`ParameterError`: the one check of every integer parameter of the package.

    The one rule: a value that is not an integer (a bool, a float even when whole, a string,
    None) is as wrong as an integer out of range, and both raise :class:`ParameterError`, a
    ValueError, whose message says what was expected and what came; numpy integers are
    integers. TypeError is left for arguments that are no parameter's value at all (an image
    that is not an array).

    What is expected: one of ``choices``; or an integer in ``least``..``most``; or at least
    ``least`` ("a positive integer" for 1); ``expected`` words it otherwise ("a positive
    integer or None", for a caller that takes None itself).
    """
    if choices is not None:
        wanted, fits = f"one of {', '.join(map(str, choices))}", lambda number: number in choices
    elif most is not None:
        wanted, fits = f"an integer in {least}..{most}", lambda number: least <= number <= most
    else:
        wanted = "a positive integer" if least == 1 else f"an integer of at least {least}"
        fits = lambda number: number >= least  # noqa: E731
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not fits(value):
        raise ParameterError(name, f"must be {expected or wanted}, not {value!r}")
    return int(value)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ParameterError(name, f"must be one of {', '.join(map(str, choices))}, not "
                                   f"{value!r}")
    return value


def _given_alone(kind, overrides):
    if any(value is not None for value in overrides):
        raise TypeError(f"a {kind} comes with every parameter set: give it alone, or the "
                        "preset and its overrides instead")


def resolve_options(preset=DEFAULT_PRESET, *, arc_length=None, score=None, nms=None,
                    nms_ties=None, prefilter=None):
    """Check the options and fill the ones left as ``None`` from ``preset``; ``prefilter``
    (one of :data:`PREFILTERS`) is no preset's, None meaning none.

    ``preset`` may be a :class:`DetectorOptions` instead, checked when it was made: it is
    returned as it is (and no override may come with it)."""
    if isinstance(preset, DetectorOptions):
        _given_alone("DetectorOptions", (arc_length, score, nms, nms_ties, prefilter))
        return preset
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ParameterError("preset", f"must be one of {', '.join(PRESETS)}, not {preset!r}")
    base = PRESETS[preset]
    arc_length = check_integer("arc_length", base["arc_length"] if arc_length is None
                               else arc_length, least=ARC_LENGTHS[0], most=ARC_LENGTHS[-1])
    score = _check_choice("score", base["score"] if score is None else score, SCORES)
    nms = check_integer("nms", base["nms"] if nms is None else nms, choices=NMS_SIZES)
    nms_ties = _check_choice("nms_ties", base["nms_ties"] if nms_ties is None else nms_ties,
                             NMS_TIES)
    prefilter = _check_choice("prefilter", prefilter, (None, *PREFILTERS))
    return DetectorOptions(arc_length, score, nms, nms_ties, preset, prefilter)


def resolve_params(threshold=DEFAULT_THRESHOLD, preset=DEFAULT_PRESET, *, arc_length=None,
                   score=None, nms=None, nms_ties=None, prefilter=None):
    """Check the parameters and fill the ones left as ``None`` from ``preset``; the threshold
    defaults to the command line's, :data:`DEFAULT_THRESHOLD`.

    ``threshold`` may be a :class:`DetectorParams` instead, checked when it was made: it is
    returned as it is (and nothing else may come with it), so that a caller passes one set of
    parameters down without their being checked again at every level (``preset`` may be a
    :class:`DetectorOptions` the same way)."""
    if isinstance(threshold, DetectorParams):
        _given_alone("DetectorParams", (None if preset == DEFAULT_PRESET else preset,
                                        arc_length, score, nms, nms_ties, prefilter))
        return threshold
    threshold = check_integer("threshold", threshold, least=THRESHOLDS[0], most=THRESHOLDS[-1])
    options = resolve_options(preset, arc_length=arc_length, score=score, nms=nms,
                              nms_ties=nms_ties, prefilter=prefilter)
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


def check_mask(mask, shape):
    """``mask`` as a boolean array if it is one the ``mask`` parameter takes for an image of
    ``shape`` (height, width): a bool or uint8 array of that shape, as OpenCV's masks, whose
    non-zero pixels keep corners; None stays None. Else :class:`ParameterError`."""
    if mask is None:
        return None
    expected = "a bool or uint8 array"
    if not isinstance(mask, np.ndarray):
        raise ParameterError("mask", f"must be {expected}, not {type(mask).__name__}")
    if mask.dtype not in (np.bool_, np.uint8):
        raise ParameterError("mask", f"must be {expected}, not an array of dtype {mask.dtype}")
    if mask.ndim != 2:
        raise ParameterError("mask", f"must be 2-D (height, width) like the image, not "
                                     f"{mask.ndim}-D with shape {mask.shape}")
    if mask.shape != tuple(shape):
        raise ParameterError("mask", f"must have the image's size, {shape[1]} x {shape[0]} "
                                     f"(width x height), not {mask.shape[1]} x {mask.shape[0]}")
    return mask != 0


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


def prefilter_radius(name):
    """How far the prefilter ``name`` (or None) reaches from its centre pixel."""
    return 0 if name is None else len(PREFILTERS[name]) // 2


def prefilter_shift(name):
    """The bits the prefilter's sum is shifted right by: the k x k kernel sums to
    2 ** (2 (k - 1))."""
    return 2 * (len(PREFILTERS[name]) - 1)


def prefilter(image, name):
    """The picture the segment test sees through the prefilter ``name``: ``image`` filtered
    where the kernel lies inside it, i.e. (H - 2r) x (W - 2r) pixels, the first of them at
    (r, r) in ``image``; equal there to ``cv2.GaussianBlur(image, (k, k), 0)``."""
    taps, r = PREFILTERS[name], prefilter_radius(name)
    height, width = image.shape
    pixels = image.astype(np.int32)
    rows = sum(tap * pixels[:, k:width - 2 * r + k] for k, tap in enumerate(taps))
    total = sum(tap * rows[k:height - 2 * r + k] for k, tap in enumerate(taps))
    shift = prefilter_shift(name)
    return ((total + (1 << (shift - 1))) >> shift).astype(np.uint8)
