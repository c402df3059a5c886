"""The payloads of the processor's streams: its input and outputs, and every stream between
its stages (and their parts: the line buffers', the NMS's and the keypoint queue's).

Kept in one module so that the stage that produces a payload and the stage that consumes it
cannot drift apart. The flag before NMS is ``candidate`` (the segment test) and the flag after
it ``corner`` in every one of them, as in :class:`cornerpipe.CornerMaps`; the thresholder's
flags are ``bright`` and ``dark``.
"""

from amaranth.hdl import Cat, signed
from amaranth.lib import data

from .. import orb as _orb
from ..spec import CIRCLE, SCORE_BITS

__all__ = ["PIXEL_BITS", "LANES", "BOUND_COPIES", "bound_copy", "complemented", "input_layout",
           "Tags", "beat_layout", "beat_rest_layout", "line_buffers_layout", "columns_layout",
           "window_layout", "terms_layout", "term", "flags_layout", "segment_layout",
           "score_layout", "candidate_layout", "nms_input_layout", "output_layout",
           "nms_output_layout", "dense_layout", "queued_layout", "keypoint_layout",
           "HARRIS_SUM_BITS", "harris_layout", "orb_fields"]

PIXEL_BITS = 8
THRESHOLD_BITS = 8
CIRCLE_SIZE = len(CIRCLE)

#: Pixels per beat the processor can be generated for.
LANES = (1, 2, 4, 8, 16)


def input_layout(lanes):
    """The processor's input: AXI4-Stream video, ``lanes`` consecutive pixels per beat (the
    leftmost in the low bits), TUSER = sof, TLAST = eol."""
    return data.StructLayout({"pixels": data.ArrayLayout(PIXEL_BITS, lanes), "sof": 1, "eol": 1})


#: What the front end (FrameSync) works out for each pixel of a beat and the later stages carry
#: along: ``line_end`` says the beat after the newest one is at column 0 (the newest is the last
#: of its line, or of a frame: the line buffers read the next beat's column at address 0),
#: ``interior`` says this lane's window centre may be a corner, and
#: ``emit``/``sof``/``eol``/``eof`` describe this lane's output pixel, the one that leaves the
#: processor with this beat (``eof``: the frame's last pixel).
Tags = data.StructLayout({"line_end": 1, "interior": 1, "emit": 1, "sof": 1, "eol": 1,
                          "eof": 1})


def beat_layout(lanes):
    return data.StructLayout({"pixels": data.ArrayLayout(PIXEL_BITS, lanes),
                              "threshold": THRESHOLD_BITS,
                              "tags": data.ArrayLayout(Tags, lanes)})


def beat_rest_layout(lanes):
    """A beat without its pixels: what the window's line buffers carry along beside them."""
    return data.StructLayout({"threshold": THRESHOLD_BITS, "tags": data.ArrayLayout(Tags, lanes)})


def line_buffers_layout(value_shape, rest_shape):
    """A beat into the line buffers: the ``value`` to keep the lines of, whether it ends its
    line, and the ``rest``, carried along unchanged."""
    return data.StructLayout({"value": value_shape, "line_end": 1, "rest": rest_shape})


def columns_layout(value_shape, count, rest_shape):
    """A beat out of the line buffers: the ``column`` of values (element k is k lines old) and
    the beat's ``rest``."""
    return data.StructLayout({"column": data.ArrayLayout(value_shape, count + 1),
                              "rest": rest_shape})


#: How many copies of the bounds the window presents, each for its share of the circle.
BOUND_COPIES = 2


def bound_copy(index):
    """The copy of the bounds that circle pixel ``index`` is compared with."""
    return index // (CIRCLE_SIZE // BOUND_COPIES)


def complemented(bound):
    """A bound as the window presents it to the thresholder of one cycle (``route_registers``
    off): its low byte complemented, its top bit as it is. ``pixel + ~b`` and ``pixel + ~b + 1``
    are then additions of two registers, where ``b - pixel`` or ``pixel - b`` first invert
    one operand in logic of its own (on iCE40 a LUT per bit, in front of every subtractor)."""
    return Cat(~bound[:PIXEL_BITS], bound[PIXEL_BITS])

#: ``upper`` = I_p + t (0..510) and ``lower`` = I_p - t (-255..255), the bounds the circle
#: pixels are compared with,
#: in BOUND_COPIES copies: copy k serves circle pixels 16k/BOUND_COPIES on. Without the route
#: registers (Window, Thresholder) they are :func:`complemented`.
window_layout = data.StructLayout({
    "centre": PIXEL_BITS,
    "upper": data.ArrayLayout(PIXEL_BITS + 1, BOUND_COPIES),
    "lower": data.ArrayLayout(signed(PIXEL_BITS + 1), BOUND_COPIES),
    "circle": data.ArrayLayout(PIXEL_BITS, CIRCLE_SIZE),
    "threshold": THRESHOLD_BITS,
    "tags": Tags,
})

#: Per circle pixel: its margin, I_x - I_p - t where it is bright and I_p - I_x - t where it
#: is dark (else of no meaning), and the bright and dark flags (the paper's 16 + 16 bits). A
#: pixel is never both, so one margin serves both polarities: :func:`term` masks it with the
#: flag into that polarity's term (0 where the pixel is not of it).
terms_layout = data.StructLayout({
    "margin": data.ArrayLayout(PIXEL_BITS, CIRCLE_SIZE),
    "bright": CIRCLE_SIZE,
    "dark": CIRCLE_SIZE,
    "threshold": THRESHOLD_BITS,
    "tags": Tags,
})


def term(beat, polarity, index):
    """Circle pixel ``index``'s ``"bright"`` or ``"dark"`` term, from a beat of
    ``terms_layout``: its margin where it is of that polarity, else 0."""
    flag = (beat.bright if polarity == "bright" else beat.dark)[index]
    return beat.margin[index] & flag.replicate(PIXEL_BITS)


#: What the contiguity test looks at: the flags, and whether the pixel may be a corner at all.
flags_layout = data.StructLayout({"bright": CIRCLE_SIZE, "dark": CIRCLE_SIZE, "interior": 1})

#: What the contiguity test finds: ``candidate``, the pixel passes the segment test (before NMS).
segment_layout = data.StructLayout({"candidate": 1})


def score_layout(score):
    return data.StructLayout({"score": SCORE_BITS[score], "tags": Tags})


def candidate_layout(score):
    """A pixel after the segment test: its score (0 unless a candidate) and its
    ``candidate`` flag, the segment test before NMS."""
    return data.StructLayout({"score": SCORE_BITS[score], "candidate": 1})


def nms_input_layout(score):
    return data.StructLayout({"pixel": candidate_layout(score), "tags": Tags})


def output_layout(score):
    """The processor's output, one beat per input pixel: ``corner`` after NMS, ``candidate``
    the segment test before NMS, the pixel's ``score``, and the frame flags."""
    return data.StructLayout({"corner": 1, "candidate": 1, "score": SCORE_BITS[score],
                              "sof": 1, "eol": 1})


def nms_output_layout(score):
    """A pixel leaving the NMS: the processor's output pixel, whether it is emitted (it lies
    in the frame, and the beat is valid) and whether it ends its frame."""
    return data.StructLayout({"pixel": output_layout(score), "emit": 1, "eof": 1})


def dense_layout(score, lanes):
    """The processor's dense output beat: one :func:`output_layout` per lane."""
    return data.ArrayLayout(output_layout(score), lanes)


#: Bits of the Harris sums a and b (c takes one more, signed): |Ix|, |Iy| <= 4 x 255, so each
#: is at most 49 x 1020^2 < 2^26, and |c| <= sqrt(a b) (cornerpipe.harris).
HARRIS_SUM_BITS = 26

#: The Harris sums of a pixel (:func:`cornerpipe.harris.sums`): a = sum Ix^2, b = sum Iy^2,
#: c = sum Ix Iy over the 7 x 7 block.
harris_layout = data.StructLayout({"a": HARRIS_SUM_BITS, "b": HARRIS_SUM_BITS,
                                   "c": signed(HARRIS_SUM_BITS + 1)})


def queued_layout(score, lanes, harris=False):
    """A dense output beat as it waits in the keypoint queue: the lanes, whether the beat ends
    its frame, and whether any of its lanes is a corner (worked out before the queue, so that
    the keypoint list's decisions on the queue's head wait for no OR of the lanes); with
    ``harris``, each lane's Harris sums too."""
    sums = {"harris": data.ArrayLayout(harris_layout, lanes)} if harris else {}
    return data.StructLayout({"pixels": dense_layout(score, lanes), "eof": 1, "any_corner": 1,
                              **sums})


def orb_fields():
    """What the ORB unit (stages.orb_features) adds to a keypoint beat: the orientation bin
    ``angle`` (:data:`cornerpipe.orb.BINS` of them) and the 256 bits of the ``descriptor``,
    bit i pair i's (bit j of byte i of OpenCV's descriptor is bit 8i + j); both 0 on the end
    beat."""
    return {"angle": range(_orb.BINS), "descriptor": 8 * _orb.DESCRIPTOR_BYTES}


def keypoint_layout(score, *, max_width, max_height, harris=False, orb=False):
    """A beat of the keypoint list: a corner that survived NMS, its position and score, and
    ``count``, the number of keypoints before it in its frame. The frame ends with one beat
    with ``end`` set whose ``count`` is the frame's number of keypoints (its score is 0, its x
    and y those of the frame's last beat). With ``harris``, the corner's Harris sums follow
    (:data:`harris_layout`; 0 on the end beat); with ``orb``, the ORB features
    (:func:`orb_fields`; ``count`` then counts the keypoints the ORB unit sent)."""
    sums = {"harris": harris_layout} if harris else {}
    features = orb_fields() if orb else {}
    return data.StructLayout({
        "x": range(max_width), "y": range(max_height), "score": SCORE_BITS[score],
        "count": range(max_width * max_height + 1), "end": 1, **sums, **features,
    })

