"""Each pipeline stage alone in Amaranth's simulator, against a reference written here or the
rules in cornerpipe.spec.

Every stage runs twice: with steady traffic, where each output must leave exactly ``latency``
cycles after its input went in, and with random valid gaps and ready stalls on 35 % of the
cycles, where the outputs must be the same. The pure pipeline stages are also checked on every
cycle for their stall rule, ``i.ready == o.ready``.
"""

import random

import numpy as np
import pytest
from amaranth.hdl import Module
from amaranth.lib import data
from hypothesis import given, settings
from hypothesis import strategies as st

from cornerpipe import spec
from cornerpipe.gateware.layouts import (
    BOUND_COPIES,
    Tags,
    beat_layout,
    candidate_layout,
    flags_layout,
    input_layout,
    nms_input_layout,
    nms_output_layout,
    score_layout,
    terms_layout,
    window_layout,
)
from cornerpipe.gateware.processor import FastProcessor, ProcessorConfig
from cornerpipe.gateware.stages.candidate import Candidate
from cornerpipe.gateware.stages.frame_sync import FrameSync
from cornerpipe.gateware.stages.line_buffers import LineBuffers
from cornerpipe.gateware.stages.nms import NonMaxSuppression
from cornerpipe.gateware.stages.score import MaxThresholdScore, SadScore
from cornerpipe.gateware.stages.segment_test import SegmentTest
from cornerpipe.gateware.stages.thresholder import Thresholder
from cornerpipe.gateware.stages.window import Window
from cornerpipe.sim.amaranth import StreamSink, StreamSource, pauses, run_bench, stall_rule
from cornerpipe.sim.codec import decode, encode
from unused_elaboratables import attributes, construction_error

#: (gaps, stalls): steady traffic, where latency is measured, and heavy random backpressure.
TRAFFIC = {"steady": (0.0, 0.0), "stalls": (0.35, 0.35)}
TAG_NAMES = [name for name, _ in Tags]


@pytest.fixture(params=sorted(TRAFFIC), ids=sorted(TRAFFIC))
def traffic(request):
    return request.param


def run_traffic(dut, beats, gaps, stalls, seed, before=None, ready_follows=True, errors=None):
    """Run ``dut`` with ``gaps`` and ``stalls`` (chances per cycle), checking the stall rule
    unless told otherwise."""
    source = StreamSource(dut.i, beats, pause=pauses(gaps, seed), seed=seed, before=before)
    sink = StreamSink(dut.o, pause=pauses(stalls, seed + 1), after=source)
    return run_bench(dut, source, sink, errors=errors, top=_with_lane_enables(dut),
                     checks=[stall_rule(dut)] if ready_follows else ())


def _with_lane_enables(dut):
    """None for most stages; for one whose lanes stall on enables of their own (PerLane's
    ``enable_per_lane``), ``dut`` with every one of them driven by ``o.ready``, as the
    processor's copies of its enable are."""
    if not hasattr(dut, "enables"):
        return None
    m = Module()
    m.submodules.dut = dut
    m.d.comb += dut.enables.eq(dut.o.ready.replicate(len(dut.enables)))
    return m


def run_stage(dut, beats, traffic, seed=0, paired=None, **options):
    """Run ``dut`` and check the traffic-dependent facts: in steady traffic each output leaves
    ``dut.latency`` cycles after its input (for the first ``paired`` beats, default all); the
    stall rule holds unless told otherwise."""
    run = run_traffic(dut, beats, *TRAFFIC[traffic], seed, **options)
    if traffic == "steady":
        count = len(beats) if paired is None else paired
        assert len(run.accepted) >= count and len(run.delivered) >= count > 0
        latencies = {out - into for into, out in zip(run.accepted[:count],
                                                     run.delivered[:count])}
        assert latencies == {dut.latency}, f"measured {latencies}, documented {dut.latency}"
    return run


def window_beat(centre, circle, threshold, tags, route_registers=True):
    """A window payload: the pixels, the threshold, the tags, and the bounds I_p + t and
    I_p - t (``upper``, ``lower``), formed once per beat for the thresholder's 32 comparisons;
    without ``route_registers``, with their low bytes complemented (top bit kept, ``lower``
    read back as a signed 9-bit field)."""
    upper, lower = centre + threshold, centre - threshold
    if not route_registers:
        upper = (upper & 0x1FF) ^ 0xFF
        lower = (lower & 0x1FF) ^ 0xFF
        lower -= 0x200 if lower & 0x100 else 0
    return {"centre": centre, "circle": circle, "threshold": threshold, "tags": tags,
            "upper": [upper] * BOUND_COPIES, "lower": [lower] * BOUND_COPIES}


def random_tags(rng, count, **fixed):
    tags = [{name: int(rng.integers(2)) for name in TAG_NAMES} for _ in range(count)]
    for tag, values in fixed.items():
        for beat, value in zip(tags, values):
            beat[tag] = int(value)
    return tags


# -- constructor checks ---------------------------------------------------------------------

@pytest.mark.parametrize("options, message", [
    (dict(count=0, depth=16), "count must be a positive integer, not 0"),
    (dict(count=-2, depth=16), "count must be a positive integer, not -2"),
    (dict(count=2.0, depth=16), "count must be a positive integer, not 2.0"),
    (dict(count=6, depth=1), "depth must be an integer of at least 2, not 1"),
    (dict(count=6, depth="512"), "depth must be an integer of at least 2, not '512'"),
])
def test_line_buffers_parameters(options, message):
    assert construction_error(LineBuffers, value_shape=8, rest_shape=1, **options) == \
        (ValueError, message)


@pytest.mark.parametrize("options, message", [
    (dict(max_width=3), "max_width must be an integer of at least 7, not 3"),
    (dict(max_width=6), "max_width must be an integer of at least 7, not 6"),
    (dict(max_width=True), "max_width must be an integer of at least 7, not True"),
    (dict(max_width=64.0), "max_width must be an integer of at least 7, not 64.0"),
    (dict(max_height=0), "max_height must be an integer of at least 7, not 0"),
    (dict(max_height="480"), "max_height must be an integer of at least 7, not '480'"),
    (dict(preset="fast9"), "preset must be one of kraft2008, opencv, not 'fast9'"),
    (dict(arc_length=8), "arc_length must be an integer in 9..16, not 8"),
    (dict(score="harris"), "score must be one of sad, max-threshold, not 'harris'"),
    (dict(nms=4), "nms must be one of 0, 3, 5, not 4"),
    (dict(nms_ties="drop"), "nms_ties must be one of keep, suppress, not 'drop'"),
])
def test_processor_parameters(options, message):
    assert construction_error(FastProcessor, **{"max_width": 64, "max_height": 64, **options}) \
        == (ValueError, message)


@pytest.mark.parametrize("options, lag", [
    (dict(), 5), (dict(preset="opencv"), 4), (dict(nms=0), 3), (dict(nms=3), 4),
    (dict(preset="opencv", nms=5), 5),
])
def test_processor_lag(options, lag):
    assert attributes(FastProcessor, ["lag"], max_width=16, max_height=16, **options) == (lag,)


# -- FrameSync ------------------------------------------------------------------------------

def frame_sync_reference(image, threshold, lag):
    """Every beat FrameSync emits for one frame: the pixel (None for padding), the threshold
    and the tags from the three raster positions (newest, window centre, output pixel)."""
    height, width = image.shape
    beats = []
    count = width * height + lag * width + lag
    for k in range(count):
        centre, out = k - (spec.RADIUS * width + spec.RADIUS), k - (lag * width + lag)
        cx, cy = centre % width, centre // width
        ox, oy = out % width, out // width
        border = spec.BORDER
        tags = {
            "line_end": int(k % width == width - 1 or k == count - 1),
            "interior": int(border <= cx < width - border and border <= cy < height - border),
            "emit": int(0 <= oy < height),
            "sof": int(ox == 0 and oy == 0),
            "eol": int(ox == width - 1),
            "eof": int(ox == width - 1 and oy == height - 1),
        }
        pixel = int(image.flat[k]) if k < width * height else None
        beats.append((pixel, threshold, tags))
    return beats


def input_beats(image):
    height, width = image.shape
    return [encode(input_layout(1), {"pixels": [image[y, x]], "sof": int(x == 0 and y == 0),
                                  "eol": int(x == width - 1)})
            for y in range(height) for x in range(width)]


@pytest.mark.parametrize("sizes, lag", [
    (((7, 7), (16, 12)), 3),
    (((13, 9), (9, 11)), 4),
    (((16, 12), (7, 8)), 5),
])
def test_frame_sync_tags_and_padding(sizes, lag, traffic):
    """Two frames of different sizes: each is padded out by exactly lag lines and lag pixels,
    the tags follow the three positions, and threshold/width/height are the ones sampled with
    the SOF even when the inputs change during the frame."""
    rng = np.random.default_rng(lag)
    dut = FrameSync(max_width=16, max_height=12, lag=lag)
    images = [rng.integers(0, 256, (height, width), dtype=np.uint8) for width, height in sizes]
    thresholds = [int(t) for t in rng.integers(0, 256, len(images))]
    beats, starts = [], {}
    for image, threshold in zip(images, thresholds):
        starts[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += input_beats(image)

    def before(ctx, index):
        if index in starts:
            threshold, width, height = starts[index]
        else:  # mid-frame changes must not matter
            threshold, width, height = rng.integers(256), rng.integers(17), rng.integers(13)
        ctx.set(dut.threshold, int(threshold))
        ctx.set(dut.width, int(width))
        ctx.set(dut.height, int(height))

    first = images[0].size  # beats after it wait for the first frame's padding
    run = run_stage(dut, beats, traffic, seed=lag, paired=first, before=before,
                    ready_follows=False, errors=dut.errors)
    expected = [beat for image, threshold in zip(images, thresholds)
                for beat in frame_sync_reference(image, threshold, lag)]
    assert len(run.outputs) == len(expected)
    for index, (word, (pixel, threshold, tags)) in enumerate(zip(run.outputs, expected)):
        beat = decode(beat_layout(1), word)
        assert beat["tags"] == [tags], index
        if tags["interior"]:  # elsewhere the threshold cannot change the output
            assert beat["threshold"] == threshold, index
        if pixel is not None:
            assert beat["pixels"] == [pixel], index
    assert run.errors == 0


# -- LineBuffers ----------------------------------------------------------------------------

@pytest.mark.parametrize("value_shape, count, depth, width, registered", [
    (8, 6, 16, 16, False), (8, 2, 24, 9, False), (candidate_layout("sad"), 4, 12, 7, False),
    (8, 1, 2, 2, False), (8, 6, 16, 16, True), (8, 1, 3, 3, True),
])
def test_line_buffers_columns(value_shape, count, depth, width, registered, traffic):
    """With lines of one width, column element k is the value k lines up (numpy reference);
    a registered output changes only the latency."""
    rng = np.random.default_rng(count * depth)
    height = 9
    bits = data.Layout.cast(value_shape).size if isinstance(value_shape, data.Layout) \
        else value_shape
    image = rng.integers(0, 1 << bits, (height, width))
    dut = LineBuffers(value_shape, count=count, depth=depth, rest_shape=16,
                      registered=registered)
    assert dut.latency == 1 + registered
    layout = dut.i.payload.shape()
    beats = [encode(layout, {"value": image[y, x], "line_end": int(x == width - 1),
                             "rest": y * width + x})
             for y in range(height) for x in range(width)]
    run = run_stage(dut, beats, traffic, seed=count)
    assert len(run.outputs) == len(beats)
    columns = np.zeros((height * width, count + 1), dtype=np.int64)
    for index, word in enumerate(run.outputs):
        beat = decode(dut.o.payload.shape(), word)
        assert beat["rest"] == index
        columns[index] = [encode(value_shape, value) for value in beat["column"]]
    columns = columns.reshape(height, width, count + 1)
    for age in range(count + 1):
        np.testing.assert_array_equal(columns[age:, :, age], image[:height - age], f"age {age}")


@given(lengths=st.lists(st.integers(2, 10), min_size=4, max_size=14),
       seed=st.integers(0, 2**16))
@settings(max_examples=8, deadline=None)
@pytest.mark.parametrize("registered", [False, True])
def test_line_buffers_any_line_length(registered, lengths, seed):
    """Lines of changing length up to the depth: element k is the value written k lines ago at
    the same column, whatever the lengths of the lines in between (a history per address).
    Lines are at least latency + 1 beats long (see LineBuffers)."""
    count, depth = 3, 10
    rng = np.random.default_rng(seed)
    dut = LineBuffers(8, count=count, depth=depth, rest_shape=1, registered=registered)
    lengths = [max(length, dut.latency + 1) for length in lengths]
    layout, out_layout = dut.i.payload.shape(), dut.o.payload.shape()
    values = [int(v) for v in rng.integers(0, 256, sum(lengths))]
    beats, addresses = [], []
    for length in lengths:
        for x in range(length):
            beats.append(encode(layout, {"value": values[len(beats)],
                                         "line_end": int(x == length - 1), "rest": 0}))
            addresses.append(x)
    run = run_traffic(dut, beats, 0.3, 0.3, seed)
    assert len(run.outputs) == len(beats)
    history = {}
    for address, value, word in zip(addresses, values, run.outputs):
        column = decode(out_layout, word)["column"]
        older = history.setdefault(address, [])
        assert column[0] == value
        for age in range(1, min(count, len(older)) + 1):
            assert column[age] == older[-age], (address, age)
        older.append(value)


# -- Window ---------------------------------------------------------------------------------

@pytest.mark.parametrize("max_width, width, route_registers",
                         [(16, 16, True), (24, 11, True), (24, 11, False)])
def test_window_circle_and_centre(max_width, width, route_registers, traffic):
    """The 16 circle pixels (spec.CIRCLE order) and the centre of the 7 x 7 window whose newest
    pixel is the beat's, wherever that window lies inside the image, and its bounds (without
    route registers complemented, as the thresholder of one cycle takes them); threshold and
    tags travel with their beat."""
    rng = np.random.default_rng(width)
    height = 10
    image = rng.integers(0, 256, (height, width))
    dut = Window(max_width=max_width, route_registers=route_registers)
    count = width * height
    thresholds = rng.integers(0, 256, count)
    tags = random_tags(rng, count, line_end=[k % width == width - 1 for k in range(count)])
    beats = [encode(beat_layout(1), {"pixels": [image.flat[k]], "threshold": thresholds[k],
                                     "tags": [tags[k]]}) for k in range(count)]
    run = run_stage(dut, beats, traffic, seed=width)
    assert len(run.outputs) == count
    checked = 0
    for k, word in enumerate(run.outputs):
        [beat] = decode(data.ArrayLayout(window_layout, 1), word)
        assert beat["threshold"] == thresholds[k] and beat["tags"] == tags[k], k
        y, x = divmod(k, width)
        if x >= 2 * spec.RADIUS and y >= 2 * spec.RADIUS:
            cy, cx = y - spec.RADIUS, x - spec.RADIUS
            assert beat["centre"] == image[cy, cx], (x, y)
            assert beat["circle"] == [image[cy + dy, cx + dx] for dx, dy in spec.CIRCLE], (x, y)
            bounds = window_beat(int(image[cy, cx]), None, int(thresholds[k]), None,
                                 route_registers)
            assert (beat["upper"], beat["lower"]) == (bounds["upper"], bounds["lower"]), (x, y)
            checked += 1
    assert checked == (width - 6) * (height - 6)


# -- Thresholder ----------------------------------------------------------------------------

def reference_terms(centre, circle, threshold):
    """The thresholder's contract, pixel by pixel in Python integers."""
    bright = [x - centre - threshold if x > centre + threshold else 0 for x in circle]
    dark = [centre - x - threshold if x < centre - threshold else 0 for x in circle]
    return bright, dark


def window_cases(rng, count):
    """(centre, circle, threshold) with many circle pixels at exactly |I_x - I_p| == t, one
    above and one below, and the extremes of the pixel and threshold ranges."""
    cases = []
    for _ in range(count):
        centre = int(rng.choice([0, 255, *rng.integers(0, 256, 6)]))
        threshold = int(rng.choice([0, 1, 255, *rng.integers(0, 40, 6)]))
        circle = []
        for _ in range(16):
            offset = int(rng.choice([-1, 1])) * (threshold + int(rng.integers(-1, 2)))
            near = centre + offset
            circle.append(near if 0 <= near <= 255 and rng.random() < 0.7
                          else int(rng.integers(0, 256)))
        cases.append((centre, circle, threshold))
    return cases


@pytest.mark.parametrize("route_registers", [True, False], ids=["two_cycles", "one_cycle"])
def test_thresholder_terms(route_registers, traffic):
    rng = np.random.default_rng(3)
    cases = window_cases(rng, 300)
    on_threshold = sum(abs(x - c) == t for c, circle, t in cases for x in circle)
    assert on_threshold > 500  # the |d| == t boundary really is exercised
    run_thresholder(cases, traffic, seed=3, route_registers=route_registers)


@pytest.mark.parametrize("route_registers", [True, False], ids=["two_cycles", "one_cycle"])
@given(cases=st.lists(st.tuples(st.integers(0, 255), st.lists(st.integers(0, 255), min_size=16,
                                                             max_size=16),
                                st.integers(0, 255)), min_size=1, max_size=40))
@settings(max_examples=10, deadline=None)
def test_thresholder_terms_hypothesis(route_registers, cases):
    run_thresholder(cases, "stalls", seed=len(cases), route_registers=route_registers)


def run_thresholder(cases, traffic, seed, route_registers):
    rng = np.random.default_rng(seed)
    dut = Thresholder(route_registers=route_registers)
    tags = random_tags(rng, len(cases))
    beats = [encode(window_layout, window_beat(c, circle, t, tag, route_registers))
             for (c, circle, t), tag in zip(cases, tags)]
    run = run_stage(dut, beats, traffic, seed=seed)
    assert len(run.outputs) == len(cases)
    for (centre, circle, threshold), tag, word in zip(cases, tags, run.outputs):
        beat = decode(terms_layout, word)
        bright, dark = reference_terms(centre, circle, threshold)
        ring = np.array(circle, dtype=np.int16)
        is_bright = list(spec.is_bright(ring, centre, threshold))
        is_dark = list(spec.is_dark(ring, centre, threshold))
        assert [bool(beat["bright"] >> i & 1) for i in range(16)] == is_bright
        assert [bool(beat["dark"] >> i & 1) for i in range(16)] == is_dark
        # The margins, masked by the flags as the scores mask them (layouts.term), are the
        # reference terms.
        assert [margin if flag else 0 for margin, flag in zip(beat["margin"], is_bright)] \
            == bright, (centre, circle, threshold)
        assert [margin if flag else 0 for margin, flag in zip(beat["margin"], is_dark)] \
            == dark, (centre, circle, threshold)
        assert beat["threshold"] == threshold and beat["tags"] == tag


# -- Scores ---------------------------------------------------------------------------------

def corner_rings(rng, count, arc_length):
    """(ring (16, count), centre (count,), threshold (count,)): mostly corners, with an arc of
    ``arc_length`` or more bright or dark pixels and random pixels elsewhere."""
    ring = rng.integers(0, 256, (16, count)).astype(np.int16)
    threshold = rng.integers(0, 50, count).astype(np.int16)
    centre = rng.integers(0, 256, count).astype(np.int16)
    for k in range(count):
        if rng.random() < 0.15:
            continue
        t = int(threshold[k])
        bright = rng.random() < 0.5
        if bright:
            centre[k] = rng.integers(0, 255 - t)
            low, high = centre[k] + t + 1, 256
        else:
            centre[k] = rng.integers(t + 1, 256)
            low, high = 0, centre[k] - t
        start, length = rng.integers(16), rng.integers(arc_length, 17)
        for i in range(length):
            ring[(start + i) % 16, k] = rng.integers(low, high)
    return ring, centre, threshold


def terms_beat(circle, centre, threshold, tags, rng):
    """A thresholder output beat from the reference terms: each pixel's margin, its flags,
    and a random margin where the pixel is neither bright nor dark (no meaning there)."""
    bright, dark = reference_terms(centre, circle, threshold)
    margins = [b or d or int(rng.integers(256)) for b, d in zip(bright, dark)]
    return {"margin": margins,
            "bright": sum(int(b != 0) << i for i, b in enumerate(bright)),
            "dark": sum(int(d != 0) << i for i, d in enumerate(dark)),
            "threshold": threshold, "tags": tags}


def run_score(dut, ring, centre, threshold, traffic, seed):
    rng = np.random.default_rng(seed)
    count = ring.shape[1]
    tags = random_tags(rng, count)
    beats = []
    for k in range(count):
        beats.append(encode(terms_layout, terms_beat(ring[:, k].tolist(), int(centre[k]),
                                                     int(threshold[k]), tags[k], rng)))
    run = run_stage(dut, beats, traffic, seed=seed)
    assert len(run.outputs) == count
    beats = [decode(score_layout(dut.score), word) for word in run.outputs]
    for k, beat in enumerate(beats):
        assert beat["tags"] == tags[k], k
    return np.array([beat["score"] for beat in beats])


def test_sad_score(traffic):
    rng = np.random.default_rng(5)
    ring, centre, threshold = corner_rings(rng, 200, 9)
    # The largest sums, 16 x 255 bright and 16 x 255 dark: they must fit in 12 bits.
    ring[:, 0], centre[0], threshold[0] = 255, 0, 0
    ring[:, 1], centre[1], threshold[1] = 0, 255, 0
    scores = run_score(SadScore(arc_length=9), ring, centre, threshold, traffic, seed=5)
    expected = spec.score_sad(ring, centre, threshold)
    assert expected.max() == 16 * 255
    np.testing.assert_array_equal(scores, expected)


@pytest.mark.parametrize("arc_length", [9, 12, 16])
def test_max_threshold_score(arc_length, traffic):
    """OpenCV's score for every corner (the stage's score of a non-corner is never used)."""
    rng = np.random.default_rng(arc_length)
    ring, centre, threshold = corner_rings(rng, 160, arc_length)
    ring[:, 0], centre[0], threshold[0] = 255, 0, 0     # the largest score, 254
    scores = run_score(MaxThresholdScore(arc_length=arc_length), ring, centre, threshold,
                       traffic, seed=arc_length)
    corner = (spec.arc_test(spec.is_bright(ring, centre, threshold), arc_length)
              | spec.arc_test(spec.is_dark(ring, centre, threshold), arc_length))
    assert corner.sum() > 100 and not corner.all()
    expected = spec.score_max_threshold(ring, centre, arc_length)
    assert expected[0] == 254
    np.testing.assert_array_equal(scores[corner], expected[corner])


# -- SegmentTest ----------------------------------------------------------------------------

def flag_runs(rng, count, arc_length):
    """(16, count) bool flags: a run of about ``arc_length`` set flags plus random extras."""
    flags = rng.random((16, count)) < 0.25
    for k in range(count):
        start = rng.integers(16)
        length = rng.integers(arc_length - 2, arc_length + 2)
        flags[[(start + i) % 16 for i in range(min(length, 16))], k] = True
    return flags


@pytest.mark.parametrize("arc_length", [9, 12, 16])
def test_segment_test(arc_length, traffic):
    rng = np.random.default_rng(arc_length)
    count = 240
    bright, dark = flag_runs(rng, count, arc_length), flag_runs(rng, count, arc_length)
    swap = rng.random(count) < 0.5
    bright[:, swap] = rng.random((16, swap.sum())) < 0.2   # half: only the dark run counts
    interior = rng.random(count) < 0.8
    dut = SegmentTest(arc_length=arc_length)

    def mask(flags):
        return sum(int(flag) << i for i, flag in enumerate(flags))

    beats = [encode(flags_layout, {"bright": mask(bright[:, k]), "dark": mask(dark[:, k]),
                                   "interior": int(interior[k])})
             for k in range(count)]
    run = run_stage(dut, beats, traffic, seed=arc_length)
    assert len(run.outputs) == count
    candidate = interior & (spec.arc_test(bright, arc_length) | spec.arc_test(dark, arc_length))
    assert 0 < candidate.sum() < interior.sum()
    assert run.outputs == [int(flag) for flag in candidate]


def test_candidate_joins_score_and_segment_test(traffic):
    """The score and the contiguity test run side by side: the pixel is the candidate flag
    and the score where it is set, 0 elsewhere, with the beat's tags."""
    rng = np.random.default_rng(11)
    ring, centre, threshold = corner_rings(rng, 160, 9)
    tags = random_tags(rng, ring.shape[1])
    dut = Candidate(score="sad", arc_length=9)
    beats = []
    for k in range(ring.shape[1]):
        beats.append(encode(terms_layout, terms_beat(ring[:, k].tolist(), int(centre[k]),
                                                     int(threshold[k]), tags[k], rng)))
    run = run_stage(dut, beats, traffic, seed=11)
    interior = np.array([tag["interior"] for tag in tags], dtype=bool)
    candidate = interior & (spec.arc_test(spec.is_bright(ring, centre, threshold), 9)
                            | spec.arc_test(spec.is_dark(ring, centre, threshold), 9))
    assert 0 < candidate.sum() < len(candidate)
    score = np.where(candidate, spec.score_sad(ring, centre, threshold), 0)
    assert len(run.outputs) == len(beats)
    for k, word in enumerate(run.outputs):
        beat = decode(nms_input_layout("sad"), word)
        assert beat == {"pixel": {"candidate": int(candidate[k]), "score": int(score[k])},
                        "tags": tags[k]}, k


# -- NonMaxSuppression ----------------------------------------------------------------------

@pytest.mark.parametrize("size, ties, score", [
    (0, "keep", "sad"), (3, "keep", "max-threshold"), (3, "suppress", "sad"),
    (5, "keep", "sad"), (5, "suppress", "max-threshold"),
])
def test_non_max_suppression(size, ties, score, traffic):
    """A dense candidate map with many equal scores (border pixels are never candidates, as in
    the processor): the corners equal spec.non_max_suppression; the output pixel is size // 2
    lines and pixels behind the input beat, whose tags it leaves with."""
    rng = np.random.default_rng(size)
    width, height, half = 14, 12, size // 2
    candidate = np.zeros((height, width), dtype=bool)
    candidate[3:-3, 3:-3] = rng.random((height - 6, width - 6)) < 0.6
    levels = np.where(rng.random(candidate.shape) < 0.8, rng.integers(0, 4, candidate.shape),
                      rng.integers(0, 1 << spec.SCORE_BITS[score], candidate.shape))
    scores = np.where(candidate, levels, 0)
    corner = spec.non_max_suppression(scores, candidate, size, ties)
    assert corner.sum() > 0 and (size == 0 or corner.sum() < candidate.sum())

    count = width * height + half * width + half       # then padding, as FrameSync sends
    tags = random_tags(rng, count, line_end=[k % width == width - 1 for k in range(count)])
    beats = [encode(data.ArrayLayout(nms_input_layout(score), 1),
                    [{"pixel": {"candidate": candidate.flat[k] if k < candidate.size else 0,
                                "score": scores.flat[k] if k < candidate.size else 0},
                      "tags": tags[k]}]) for k in range(count)]
    dut = NonMaxSuppression(size=size, ties=ties, score=score, max_width=16)
    run = run_stage(dut, beats, traffic, seed=size)
    assert len(run.outputs) == count
    for k, word in enumerate(run.outputs):
        [beat] = decode(data.ArrayLayout(nms_output_layout(score), 1), word)
        pixel = beat["pixel"]
        assert (beat["emit"], pixel["sof"], pixel["eol"]) == \
            (tags[k]["emit"], tags[k]["sof"], tags[k]["eol"]), k
        centre = k - half * width - half
        if centre >= 0:
            y, x = divmod(centre, width)
            assert pixel == {"corner": int(corner[y, x]), "candidate": int(candidate[y, x]),
                             "score": int(scores[y, x]), "sof": pixel["sof"],
                             "eol": pixel["eol"]}, (x, y)


# -- every stage's declared latency ---------------------------------------------------------

#: Processors whose stage tables between them hold every stage and every latency rule.
LATENCY_CONFIGS = [
    dict(), dict(preset="opencv"), dict(nms=0), dict(nms=3, nms_ties="keep", lanes=2),
    dict(registered_rams=True, lanes=4), dict(arc_length=12, preset="opencv", lanes=2),
    dict(prefilter="gauss3"), dict(prefilter="gauss5", registered_rams=True, lanes=4),
]


@pytest.mark.parametrize("options", LATENCY_CONFIGS, ids=lambda options: str(options) or "{}")
def test_every_stage_takes_its_declared_latency(options):
    """Each stage of the processor's stage table (the one FastProcessor is built from and its
    latency summed from), built alone and fed random beats in steady traffic, delivers every
    beat exactly ``latency_for(...)`` cycles after taking it, and follows the stall rule. The
    front end makes its own beats from frames and is measured in test_frame_sync_*."""
    config = ProcessorConfig.create(max_width=16, max_height=16, **options)
    rng = random.Random(str(options))
    for name, (stage, parameters) in config.stages().items():
        if stage is FrameSync:
            continue
        dut = stage(**parameters)
        assert dut.latency == stage.latency_for(**parameters), name
        width = len(dut.i.payload.as_value())
        # Payloads are random: latency does not depend on them (line starts included).
        beats = [rng.getrandbits(width) for _ in range(48)]
        run = run_stage(dut, beats, "steady")
        assert len(run.outputs) == len(beats), name
