"""The whole FastProcessor in Amaranth's simulator against the golden model, bit for bit.

Every output beat is compared with cornerpipe.corner_maps(backend="reference"): the corner
flag after NMS, the candidate before it, the score, and the SOF/EOL flags. Frames are small
(Amaranth simulates about a thousand cycles a second) but dense in corners: noise, blocks,
stripes and checkerboards at random thresholds, several frames of different sizes back to back
in one run, with steady traffic and with gaps and stalls on 35 % of the cycles.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cornerpipe
from cornerpipe import spec
from cornerpipe.gateware import FastProcessor
from cornerpipe.sim.amaranth import (
    StreamSink,
    StreamSource,
    run_amaranth,
    run_bench,
    settings_hook,
)
from cornerpipe.sim.codec import frame_beats
from oracles import check_frame
from pictures import KINDS, pattern
from unused_elaboratables import attributes

pytestmark = pytest.mark.amaranth_sim

#: Generation-time options: both presets, arc length 12, and every NMS size and tie rule.
CONFIGS = {
    "kraft2008": dict(preset="kraft2008"),
    "opencv": dict(preset="opencv"),
    "n12-sad-nms3-keep": dict(arc_length=12, nms=3),
    "n12-opencv": dict(preset="opencv", arc_length=12),
    "sad-nms0": dict(nms=0),
    "max-threshold-nms0-n10": dict(preset="opencv", nms=0, arc_length=10),
    "sad-nms3-suppress": dict(nms=3, nms_ties="suppress"),
    "sad-nms5-suppress": dict(nms=5, nms_ties="suppress"),
    "max-threshold-nms3-keep": dict(preset="opencv", nms_ties="keep"),
    "max-threshold-nms5-keep": dict(preset="opencv", nms=5, nms_ties="keep"),
}
#: The ones every run covers (the rest are drawn by hypothesis): both presets, n = 12, NMS
#: off, and 3 x 3 and 5 x 5 with each tie rule.
MATRIX = ("kraft2008", "opencv", "n12-sad-nms3-keep", "max-threshold-nms0-n10",
          "sad-nms5-suppress", "max-threshold-nms5-keep")
STALLS = {"steady": 0.0, "stalls": 0.35}
MAX_WIDTH, MAX_HEIGHT = 40, 24


def random_frames(rng):
    """Two frames of random sizes and thresholds: a natural-looking one and a grid."""
    frames = []
    for kinds in (KINDS[:3], ("grid",)):
        width, height = int(rng.integers(16, 31)), int(rng.integers(12, 19))
        frames.append((pattern(kinds[rng.integers(len(kinds))], width, height, rng),
                       int(rng.integers(5, 30))))
    return frames


def frames_worth_checking(config, seed):
    """The first random_frames from ``seed`` on which the golden model finds many corners,
    NMS suppresses some of them, and the other tie rule would give other corners."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        frames = random_frames(rng)
        models = [cornerpipe.corner_maps(image, t, **config) for image, t in frames]
        params = models[0].params
        other = "suppress" if params.nms_ties == "keep" else "keep"
        if (sum(model.candidate.sum() for model in models) >= 20
                and sum(model.corner.sum() for model in models) >= 3
                and (params.nms == 0 or (
                    any((model.corner != model.candidate).any() for model in models)
                    and any((cornerpipe.corner_maps(image, t, **{**config, "nms_ties": other})
                             .corner != model.corner).any()
                            for (image, t), model in zip(frames, models))))):
            return frames
    raise AssertionError(f"no frames worth checking in 100 draws from seed {seed}")


def run_frames(config, frames, stalls, seed, max_width=MAX_WIDTH, max_height=MAX_HEIGHT):
    """All ``frames`` [(image, threshold)] back to back in one run_amaranth call; each comes
    out exactly once and bit-exact. Returns (models, cycles, processor)."""
    processor = FastProcessor(max_width=max_width, max_height=max_height, **config)
    beats, settings_at = [], {}
    for image, threshold in frames:
        settings_at[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image)
    run = run_amaranth(processor, beats, settings_at, stalls=stalls, seed=seed)
    assert run.errors == 0
    assert len(run.outputs) == len(beats), "one output beat per input pixel, no more"
    models, start = [], 0
    for image, threshold in frames:
        models.append(check_frame(run.outputs[start:start + image.size], image, threshold,
                                  config))
        start += image.size
    return models, run.cycles, processor


def period(processor, width, height):
    """The bound on cycles per frame: the frame, the lag lines and pixels of padding."""
    return width * height + processor.lag * width + processor.lag


@pytest.mark.parametrize("stalls", sorted(STALLS))
@pytest.mark.parametrize("name", MATRIX)
def test_frames_match_the_model(name, stalls):
    config = CONFIGS[name]
    seed = MATRIX.index(name)
    frames = frames_worth_checking(config, seed)
    models, cycles, processor = run_frames(config, frames, STALLS[stalls], seed)
    if stalls == "steady":
        # Each keypoint may hold the stream back a few cycles (see test_cycles_per_frame).
        keypoints = sum(int(model.corner.sum()) for model in models)
        assert cycles <= sum(period(processor, image.shape[1], image.shape[0])
                             for image, _ in frames) + processor.latency + 3 * keypoints


@given(config=st.sampled_from(sorted(CONFIGS)), kind=st.sampled_from(KINDS),
       width=st.integers(16, 32), height=st.integers(12, 18), threshold=st.integers(0, 80),
       seed=st.integers(0, 2**32 - 1))
@settings(max_examples=4, deadline=None)
def test_random_frame_with_stalls(config, kind, width, height, threshold, seed):
    image = pattern(kind, width, height, np.random.default_rng(seed))
    run_frames(CONFIGS[config], [(image, threshold)], 0.35, seed % 1000)


@pytest.mark.parametrize("stalls", sorted(STALLS))
@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
def test_back_to_back_sizes_and_thresholds(preset, stalls):
    """Four frames in one run: the full max_width, narrower ones, the smallest legal frame, and
    a different threshold for each; every one bit-exact."""
    rng = np.random.default_rng(7)
    frames = [(pattern("blocks", 32, 12, rng), 20), (pattern("grid", 19, 16, rng), 45),
              (pattern("noise", 7, 7, rng), 10), (pattern("checker", 13, 9, rng), 30)]
    models, _, _ = run_frames(dict(preset=preset), frames, STALLS[stalls], seed=11,
                              max_width=32, max_height=24)
    assert all(model.candidate.any() for model in models[:2])


@pytest.mark.parametrize("stalls", sorted(STALLS))
@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
def test_simulate(preset, stalls):
    """cornerpipe.simulate on the Amaranth simulator: the maps and the corner list equal the
    model's; with no stalls a frame takes W*H + lag*W + lag + latency cycles, and at most a
    few more per keypoint."""
    image = pattern("blocks", 26, 15, np.random.default_rng(3))
    result = cornerpipe.simulate(image, 25, preset=preset, simulator="amaranth",
                                 stalls=STALLS[stalls], seed=5)
    model = cornerpipe.corner_maps(image, 25, preset=preset, backend="reference")
    assert result.maps.equals(model)
    assert result.corners == cornerpipe.detect(image, 25, preset=preset)
    assert len(result.corners) > 3
    assert result.max_width == 32 and result.simulator == "amaranth"
    lag, latency = attributes(FastProcessor, ["lag", "latency"], max_width=32, max_height=16,
                              preset=preset)
    bound = 26 * 15 + lag * 26 + lag + latency
    if stalls == "steady":
        assert bound <= result.cycles <= bound + 3 * len(result.corners)
    else:
        assert result.cycles > bound


#: test_cycles_per_frame's figures, worked out by hand: the cycles from the first pixel in to
#: the last beat out of its 24 x 14 frame and then its 17 x 11 one, W x H + lag x W + lag +
#: latency at 1 lane (docs/architecture.md, "Cycles per frame"), with lag 5 and latency 19 for
#: 5 x 5 NMS, 4 and 18 for 3 x 3, 3 and 12 without NMS (at one lane without registered_rams:
#: no route registers); the max-threshold score takes 3 cycles more than sad.
FRAME_CYCLES = {"kraft2008": (480, 296), "opencv": (457, 280), "sad-nms0": (423, 253),
                "n12-sad-nms3-keep": (454, 277), "max-threshold-nms5-keep": (483, 299)}


@pytest.mark.parametrize("name", list(FRAME_CYCLES))
def test_cycles_per_frame(name):
    """The processor with the paper's interface (no keypoint list), with no stalls: a pixel per
    clock within a frame, each frame takes W*H + lag*W + lag + latency cycles from its first
    pixel in to its last beat out, the first beat leaves ``latency`` cycles after the pixel
    lag lines and lag pixels later went in, and the next SOF is taken as soon as the frame has
    drained."""
    config = CONFIGS[name]
    processor = FastProcessor(max_width=32, max_height=16, keypoints=False, **config)
    lag = processor.lag
    assert lag == 3 + processor.options.nms // 2
    rng = np.random.default_rng(1)
    frames = [(pattern("blocks", 24, 14, rng), 20), (pattern("checker", 17, 11, rng), 30)]
    beats, starts = [], {}
    for image, threshold in frames:
        starts[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image)
    source = StreamSource(processor.i, beats, before=settings_hook(processor, starts))
    run = run_bench(processor, source, StreamSink(processor.o, after=source),
                    errors=processor.errors)
    assert run.errors == 0
    assert len(run.outputs) == len(beats)
    first_in = first_out = 0
    previous_last = previous_width = None
    for (image, threshold), cycles in zip(frames, FRAME_CYCLES[name]):
        height, width = image.shape
        size = image.size
        accepted = run.accepted[first_in:first_in + size]
        delivered = run.delivered[first_out:first_out + size]
        check_frame(run.outputs[first_out:first_out + size], image, threshold, config)
        assert np.all(np.diff(accepted) == 1), "one pixel per clock"
        assert delivered[-1] - accepted[0] + 1 == cycles \
            == processor.config.cycles_per_frame(width, height)
        assert delivered[0] - accepted[lag * width + lag] == processor.latency
        if previous_last is not None:
            assert accepted[0] - previous_last <= lag * previous_width + lag + 1
        previous_last, previous_width = accepted[-1], width
        first_in += size
        first_out += size


def test_cycles_with_the_keypoint_list():
    """With the keypoint list, a frame whose corners lie apart takes exactly as long as
    without it: beats without corners pass the list while it sends a keypoint. Corners on
    neighbouring beats hold the stream back, a few cycles per keypoint at most."""
    config = dict(preset="kraft2008")
    sparse = np.full((14, 30), 100, dtype=np.uint8)
    for y, x in ((4, 5), (4, 15), (9, 9), (9, 22)):
        sparse[y, x] = 220      # a corner on its own
    dense = pattern("grid", 30, 14, np.random.default_rng(4))
    for image, exact in ((sparse, True), (dense, False)):
        models, cycles, processor = run_frames(config, [(image, 30)], 0.0, seed=1)
        keypoints = int(models[0].corner.sum())
        bound = period(processor, 30, 14) + processor.latency
        assert keypoints >= 4
        if exact:
            assert cycles == bound
        else:
            assert bound < cycles <= bound + 3 * keypoints
