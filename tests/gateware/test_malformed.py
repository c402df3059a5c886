"""Malformed input and resets: the processor never hangs, counts each malformed frame on
``errors``, keeps its output well-formed, and the next good frame is bit-exact.

A frame broken by a short line (the first one too, down to an EOL on the SOF beat), a long
line or an SOF inside it still comes out at its full size (its content is undefined, its
SOF/EOL flags are not); a frame announced with a width or height out of range, and beats
outside any frame, give no output at all.
"""

import numpy as np
import pytest
from amaranth.hdl import ResetInserter, Signal

from cornerpipe.gateware import FastProcessor
from cornerpipe.gateware.layouts import input_layout
from cornerpipe.sim.amaranth import (
    RESET,
    StreamSink,
    StreamSource,
    pauses,
    run_amaranth,
    run_bench,
    settings_hook,
)
from cornerpipe.sim.codec import decode_frame, frame_beats, line_beats
from oracles import check_frame
from pictures import pattern

pytestmark = pytest.mark.amaranth_sim

MAX_WIDTH, MAX_HEIGHT = 20, 16
STALLS = {"steady": 0.0, "stalls": 0.35}


class Segment:
    """A piece of the input: its beats, the settings (threshold, width, height) in force from
    its first beat, what must come out for it (``"exact"``: the model's frame; ``"padded"``: a
    well-formed frame of the announced size; ``None``: nothing) and the errors it counts."""

    def __init__(self, beats, settings, output, errors):
        self.beats, self.settings, self.output, self.errors = beats, settings, output, errors


def good(image, threshold):
    segment = Segment(frame_beats(image), (threshold, image.shape[1], image.shape[0]),
                      "exact", 0)
    segment.image, segment.threshold = image, threshold
    return segment


def broken(image, kind, threshold=20, where=None):
    """``image`` sent with one fault of ``kind``; ``where`` is the line (or for ``early-sof``
    the number of beats before the next frame's SOF)."""
    height, width = image.shape
    lines = image.tolist()
    settings = (threshold, width, height)
    if kind == "short-line":
        lines[where] = lines[where][:-1 - (where % 3)]
        return Segment(line_beats(lines), settings, "padded", 1)
    if kind == "one-pixel-first-line":  # the first line ends on its SOF beat
        lines[0] = lines[0][:1]
        return Segment(line_beats(lines), settings, "padded", 1)
    if kind == "eol-on-sof":  # an EOL ends the first line on its SOF beat; the pixels go on
        beats = line_beats(lines)
        beats[0] |= 1 << input_layout(1)["eol"].offset
        return Segment(beats, settings, "padded", 1)
    if kind == "long-line":
        lines[where] = lines[where] + [17] * (1 + where % 3)
        return Segment(line_beats(lines), settings, "padded", 1)
    if kind == "early-sof":  # the next segment's SOF cuts this frame short
        return Segment(line_beats(lines)[:where], settings, "padded", 1)
    if kind in ("narrow", "wide", "short", "tall"):
        settings = {"narrow": (threshold, 6, height), "wide": (threshold, MAX_WIDTH + 1, height),
                    "short": (threshold, width, 6), "tall": (threshold, width, MAX_HEIGHT + 1)
                    }[kind]
        return Segment(line_beats(lines), settings, None, 1)
    assert kind == "stray"  # pixels with EOLs but no SOF
    beats = line_beats(lines[:2])[1:]
    return Segment(beats, settings, None, 1)


def run_segments(segments, stalls, seed, preset="kraft2008"):
    """Stream the segments; check the output beat count, the flags of every output frame and
    the content of the good ones, and the error count."""
    config = dict(preset=preset)
    processor = FastProcessor(max_width=MAX_WIDTH, max_height=MAX_HEIGHT, **config)
    beats, starts = [], {}
    for segment in segments:
        starts[len(beats)] = segment.settings
        beats += segment.beats
    run = run_amaranth(processor, beats, starts, stalls=stalls, seed=seed, max_cycles=20_000)
    start = 0
    shapes = [(s.settings[2], s.settings[1]) for s in segments if s.output is not None]
    assert len(run.outputs) == sum(height * width for height, width in shapes)
    for segment in segments:
        if segment.output is None:
            continue
        height, width = segment.settings[2], segment.settings[1]
        words = run.outputs[start:start + width * height]
        if segment.output == "exact":
            check_frame(words, segment.image, segment.threshold, config)
        else:
            # A well-formed frame of the announced size: decode_frame checks the flags.
            decode_frame(words, (height, width), processor.config.options)
        start += width * height
    assert run.errors == sum(segment.errors for segment in segments)


def images(seed, count, sizes=((18, 11), (13, 9), (20, 16), (9, 12))):
    rng = np.random.default_rng(seed)
    return [pattern(("blocks", "grid", "noise")[k % 3], *sizes[k % len(sizes)], rng)
            for k in range(count)]


FAULTS = [("short-line", 0), ("short-line", 5), ("short-line", 10),
          ("one-pixel-first-line", None), ("eol-on-sof", None), ("long-line", 3),
          ("long-line", 10), ("early-sof", 1), ("early-sof", 47), ("narrow", None),
          ("wide", None), ("short", None), ("tall", None), ("stray", None)]


@pytest.mark.parametrize("kind, where", FAULTS, ids=[f"{k}-{w}" for k, w in FAULTS])
def test_fault_then_good_frame(kind, where):
    first, second = images(len(kind) + (where or 0), 2)
    segments = [broken(first, kind, where=where), good(second, 25)]
    run_segments(segments, STALLS["stalls"], seed=where or 0)


def test_stray_beats_before_the_first_frame():
    first, second = images(4, 2)
    run_segments([broken(first, "stray"), good(second, 30), broken(first, "stray"),
                  good(first, 15)], STALLS["stalls"], seed=4)


@pytest.mark.parametrize("stalls, preset", [("steady", "kraft2008"), ("stalls", "opencv")])
def test_every_fault_in_one_run(stalls, preset):
    """One stream with every kind of fault, some right after another: each is counted once,
    the good frames between them are bit-exact."""
    a, b, c, d = images(9, 4)
    segments = [
        good(a, 20), broken(b, "short-line", where=4), broken(c, "long-line", where=2),
        broken(d, "early-sof", where=30), good(a, 35), broken(b, "stray"),
        broken(c, "narrow"), broken(d, "short-line", where=8), broken(a, "tall"),
        broken(b, "wide"), good(c, 12), broken(d, "long-line", where=d.shape[0] - 1),
        good(b, 28),
    ]
    run_segments(segments, STALLS[stalls], seed=9, preset=preset)


@pytest.mark.parametrize("stalls", sorted(STALLS))
@pytest.mark.parametrize("source", ["carries-on", "restarts", "during-padding"])
def test_reset_in_the_middle_of_a_frame(source, stalls):
    """The processor's reset (its sync domain's, through ResetInserter) is asserted while a
    frame is in flight. Everything that comes out afterwards is exactly the next good frame.
    If the source carries on with the interrupted frame, its rest is one run of stray beats."""
    interrupted, after = images(2, 2)
    processor = FastProcessor(max_width=MAX_WIDTH, max_height=MAX_HEIGHT)
    reset = Signal()
    cut = {"carries-on": 100, "restarts": 100, "during-padding": interrupted.size}[source]
    first = frame_beats(interrupted)
    beats = first[:cut] + [RESET] + (first[cut:] if source == "carries-on" else []) \
        + frame_beats(after)
    second = len(beats) - after.size - 1   # the index of the good frame's SOF (RESET aside)
    settings = {0: (20, *interrupted.shape[::-1]), second: (30, *after.shape[::-1])}
    seed = len(source)
    pixels = StreamSource(processor.i, beats, pause=pauses(STALLS[stalls], seed), seed=seed,
                          before=settings_hook(processor, settings), reset=reset)
    sink = StreamSink(processor.o, pause=pauses(STALLS[stalls], seed + 1), after=pixels)
    listing = StreamSink(processor.keypoints, pause=pauses(STALLS[stalls], seed + 2),
                         after=pixels)
    run = run_bench(processor, pixels, sink, keypoints=listing, errors=processor.errors,
                    top=ResetInserter(reset)(processor), max_cycles=20_000)
    [reset_cycle] = run.resets
    assert run.accepted[cut - 1] < reset_cycle
    afterwards = [word for word, cycle in zip(run.outputs, run.delivered) if cycle > reset_cycle]
    assert len(afterwards) == after.size
    check_frame(afterwards, after, 30, dict(preset="kraft2008"))
    assert run.errors == (1 if source == "carries-on" else 0)
