"""The one beat codec: images into the processor's input beats, its output beats back into
corner maps and keypoints.

Beats are raw integers packed by their layouts (``amaranth.lib.data``): the simulators pass
them as such, which is much faster than field-by-field access.
"""

import numpy as np
from amaranth.hdl import Shape
from amaranth.lib import data

from .. import harris, orb
from ..gateware.layouts import PIXEL_BITS, input_layout, output_layout
from ..results import CornerMaps, Corners
from . import HardwareError

__all__ = ["encode", "decode", "frame_beats", "line_beats", "decode_frame",
           "decode_keypoints", "split_keypoint_frames"]


def encode(shape, value):
    """Pack a nested dict (StructLayout) / list (ArrayLayout) into a raw word; an integer
    stands for itself."""
    if not isinstance(shape, data.Layout) or not isinstance(value, (dict, list)):
        return int(value) & ((1 << Shape.cast(shape).width) - 1)
    word = 0
    for key, item in shape:
        word |= encode(item.shape, value[key]) << item.offset
    return word


def decode(shape, word):
    """The inverse of :func:`encode`: dicts for structs, lists for arrays, ints for the rest
    (negative for a signed shape with its top bit set)."""
    if not isinstance(shape, data.Layout):
        shape = Shape.cast(shape)
        value = word & ((1 << shape.width) - 1)
        return value - (1 << shape.width) if shape.signed and value >> (shape.width - 1) \
            else value
    fields = {key: decode(item.shape, word >> item.offset) for key, item in shape}
    if isinstance(shape, data.ArrayLayout):
        return [fields[index] for index in range(shape.length)]
    return fields


def _pixel_words(pixels, lanes):
    """The input words, flags aside, of beats of ``lanes`` pixels: the last axis of the array
    ``pixels`` is a beat's lanes. In int64 arithmetic where a beat fits (a frame at 1 lane
    packs in milliseconds), in Python integers where it does not."""
    layout = input_layout(lanes)
    dtype = np.int64 if layout.size < 63 else object
    shifts = layout["pixels"].offset + PIXEL_BITS * np.arange(lanes, dtype=dtype)
    return ((np.asarray(pixels, dtype=np.int64) & 0xFF).astype(dtype) << shifts).sum(axis=-1)


def line_beats(lines, lanes=1):
    """The input beats of ``lines`` (rows of pixels, of any lengths that are multiples of
    ``lanes``): ``lanes`` pixels a beat, SOF on the first beat, EOL on the last beat of each
    line. A well-formed frame is an image's rows; other lines make malformed frames."""
    eol = 1 << input_layout(lanes)["eol"].offset
    beats = []
    for line in lines:
        words = _pixel_words(np.reshape(line, (-1, lanes)), lanes).tolist()
        if words:
            words[-1] |= eol
        beats += words
    if beats:
        beats[0] |= 1 << input_layout(lanes)["sof"].offset
    return beats


def frame_beats(image, lanes=1):
    """The input beats of one frame: ``lanes`` pixels a beat, in raster order (the rows of
    ``image`` as :func:`line_beats`, at once)."""
    height, width = np.shape(image)
    layout = input_layout(lanes)
    words = _pixel_words(np.reshape(image, (height, width // lanes, lanes)), lanes)
    words[:, -1] |= 1 << layout["eol"].offset
    words[0, 0] |= 1 << layout["sof"].offset
    return words.ravel().tolist()


def _lane_words(outputs, lanes, width):
    """The per-pixel words of dense output beats of ``lanes`` words of ``width`` bits."""
    mask = (1 << width) - 1
    if width * lanes < 63:
        beats = np.asarray(outputs, dtype=np.int64)[:, None]
        return (beats >> (width * np.arange(lanes))) & mask
    return np.array([[(int(beat) >> (width * lane)) & mask for lane in range(lanes)]
                     for beat in outputs], dtype=np.int64).reshape(-1, lanes)


def decode_frame(outputs, shape, params, lanes=1):
    """The maps of one output frame; checks the beat count and the SOF/EOL flags."""
    height, width = shape
    layout = output_layout(params.score)
    if len(outputs) != width * height // lanes:
        raise HardwareError(f"expected {width * height // lanes} output beats for a {width} x "
                            f"{height} frame at {lanes} pixel(s) per beat, got {len(outputs)}")
    words = _lane_words(outputs, lanes, layout.size).reshape(height, width)

    def field(name):
        return (words >> layout[name].offset) & ((1 << layout[name].width) - 1)

    sof, eol = field("sof"), field("eol")
    expected_sof = np.zeros(shape, dtype=np.int64)
    expected_sof[0, 0] = 1
    expected_eol = np.zeros(shape, dtype=np.int64)
    expected_eol[:, -1] = 1
    if not (np.array_equal(sof, expected_sof) and np.array_equal(eol, expected_eol)):
        raise HardwareError("output SOF/EOL flags are not on the first pixel / line ends")
    return CornerMaps(candidate=field("candidate").astype(bool),
                      score=field("score").astype(np.int32), corner=field("corner").astype(bool),
                      params=params)


def split_keypoint_frames(keypoints, config):
    """The keypoint-list beats of several frames, cut after each end beat."""
    end = config.keypoint_layout()["end"].offset
    frames, current = [], []
    for word in keypoints:
        current.append(word)
        if (word >> end) & 1:
            frames.append(current)
            current = []
    if current:
        raise HardwareError(f"the keypoint list ends with {len(current)} beats after the last "
                            "end-of-frame beat")
    return frames


def decode_keypoints(keypoints, shape, config, params):
    """The corners of one frame from the processor's keypoint list; checks that the list ends
    with one end beat whose count is the number of keypoints, and that each keypoint's count
    is its index. A processor generated with ``harris`` lists each keypoint's Harris sums:
    the corners then carry the responses computed from them (:mod:`cornerpipe.harris`)."""
    height, width = shape
    beats = [decode(config.keypoint_layout(), int(word)) for word in keypoints]

    if not beats or not beats[-1]["end"] or any(beat["end"] for beat in beats[:-1]):
        raise HardwareError("the keypoint list does not end with exactly one end-of-frame beat")
    *listed, end = beats
    if end["count"] != len(listed) or any(beat["count"] != index
                                          for index, beat in enumerate(listed)):
        raise HardwareError(f"the keypoint list holds {len(listed)} keypoints but counts "
                            f"{end['count']}")
    responses = {}
    if config.harris:
        a, b, c = (np.array([beat["harris"][name] for beat in listed], dtype=np.int64)
                   for name in "abc")
        responses = dict(harris=harris.response(a, b, c),
                         harris_exact=harris.exact_response(a, b, c))
    if config.orb:
        responses["angle"] = orb.bin_angle(np.array([beat["angle"] for beat in listed],
                                                    dtype=np.int64))
        responses["descriptors"] = np.array(
            [list(beat["descriptor"].to_bytes(orb.DESCRIPTOR_BYTES, "little"))
             for beat in listed], dtype=np.uint8).reshape(-1, orb.DESCRIPTOR_BYTES)
    return Corners(x=np.array([beat["x"] for beat in listed], dtype=np.int32),
                   y=np.array([beat["y"] for beat in listed], dtype=np.int32),
                   score=np.array([beat["score"] for beat in listed], dtype=np.int32),
                   width=width, height=height, params=params, **responses)
