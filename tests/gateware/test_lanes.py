"""Several pixels per clock, and the keypoint list, in Amaranth's simulator.

For 2, 4 and 8 lanes (and 16 where a frame is at least 48 pixels wide, its least), frames of
different sizes back to back, with steady traffic and with gaps on the input and stalls on
both outputs: the dense output equals the golden model on every pixel, and the keypoint list
holds exactly the model's corners after NMS, in raster order, with one end beat per frame
that counts them. Real pictures, whole and cropped, go through every lane count in Verilator
(tests/sim/test_verilator.py).
"""

import numpy as np
import pytest

import cornerpipe
from cornerpipe.gateware import FastProcessor, ProcessorConfig
from cornerpipe.sim.amaranth import run_amaranth
from cornerpipe.sim.codec import (
    decode_frame,
    decode_keypoints,
    frame_beats,
    split_keypoint_frames,
)
from pictures import pattern
from unused_elaboratables import construction_error

pytestmark = pytest.mark.amaranth_sim

STALLS = {"steady": 0.0, "stalls": 0.35}
CASES = [(2, "kraft2008"), (2, "opencv"), (4, "kraft2008"), (4, "opencv"), (8, "kraft2008"),
         (8, "opencv")]


def run_lanes(config, frames, stalls, seed):
    processor = FastProcessor(config)
    beats, settings = [], {}
    for image, threshold in frames:
        settings[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image, config.lanes)
    run = run_amaranth(processor, beats, settings, stalls=stalls, seed=seed)
    return run.outputs, split_keypoint_frames(run.keypoints, config), run.cycles, run.errors


@pytest.mark.parametrize("stalls", sorted(STALLS))
@pytest.mark.parametrize("lanes, preset, registered_rams",
                         [(lanes, preset, False) for lanes, preset in CASES]
                         + [(1, "kraft2008", True), (8, "opencv", True)],
                         ids=[f"{n}-{p}" for n, p in CASES] + ["1-kraft2008-registered",
                                                               "8-opencv-registered"])
def test_lanes_match_the_model(lanes, preset, registered_rams, stalls):
    rng = np.random.default_rng(lanes)
    config = ProcessorConfig.create(max_width=48, max_height=24, preset=preset, lanes=lanes,
                                    registered_rams=registered_rams)
    frames = [(pattern("blocks", 48, 14, rng), 20), (pattern("grid", 24, 11, rng), 15),
              (pattern("noise", 24, 9, rng), 40)]
    outputs, listed, _, errors = run_lanes(config, frames, STALLS[stalls], seed=lanes)
    assert errors == 0
    assert len(listed) == len(frames)
    start = corners = 0
    for (image, threshold), keypoints in zip(frames, listed):
        beats = image.size // lanes
        model = cornerpipe.corner_maps(image, threshold, preset=preset, backend="reference")
        corners += model.corner.sum()
        maps = decode_frame(outputs[start:start + beats], image.shape, model.params, lanes)
        start += beats
        np.testing.assert_array_equal(maps.candidate, model.candidate)
        np.testing.assert_array_equal(maps.score, model.score)
        np.testing.assert_array_equal(maps.corner, model.corner)
        assert decode_keypoints(keypoints, image.shape, config, model.params) == model.corners()
    assert start == len(outputs)
    assert corners >= 5


@pytest.mark.parametrize("lanes", [1, 8, 16])
def test_keypoints_with_nms_off(lanes):
    """With NMS off neighbouring corners survive together: a beat may carry a corner in every
    lane, and all of them reach the keypoint list under stalls."""
    image = pattern("checker", 48, 12, np.random.default_rng(7))
    config = ProcessorConfig.create(max_width=48, max_height=16, nms=0, lanes=lanes)
    outputs, [keypoints], _, _ = run_lanes(config, [(image, 10)], 0.35, seed=3)
    model = cornerpipe.corner_maps(image, 10, nms=0, backend="reference")
    per_beat = model.corner.reshape(-1, lanes).sum(axis=1)
    assert lanes == 1 or per_beat.max() >= 3
    assert decode_keypoints(keypoints, image.shape, config, model.params) == model.corners()


#: test_cycles_per_frame's figures, worked out by hand: the cycles of a 32 x 12 frame, B = 32 /
#: lanes beats a line, B x 12 + lag x B + lag_beats + latency (docs/architecture.md, "Cycles
#: per frame"), with lag 5, lag_beats 5, 3, 2, 2 at 1, 2, 4, 8 lanes and latency 21 (22 with
#: registered_rams; at one lane 19 without it, where the route registers are off).
FLAT_FRAME_CYCLES = {(1, False): 568, (2, False): 296, (4, False): 159, (8, False): 91,
                     (1, True): 571, (8, True): 92}


@pytest.mark.parametrize("lanes, registered_rams", list(FLAT_FRAME_CYCLES))
def test_cycles_per_frame(lanes, registered_rams):
    """Without stalls, and with no corners to list (see test_processor for those), a frame takes
    config.cycles_per_frame cycles: W/lanes beats per line (and a cycle more of latency with
    registered block RAM outputs, in the window; the NMS's are registered always; at one lane
    registered_rams also turns the route registers on, a cycle more in the thresholder and
    one in the NMS)."""
    config = ProcessorConfig.create(max_width=32, max_height=16, lanes=lanes,
                                    registered_rams=registered_rams)
    plain = ProcessorConfig.create(max_width=32, max_height=16, lanes=lanes)
    assert config.latency - plain.latency == registered_rams * (3 if lanes == 1 else 1)
    image = np.full((12, 32), 100, dtype=np.uint8)
    _, _, cycles, _ = run_lanes(config, [(image, 20)], 0.0, seed=0)
    assert cycles == FLAT_FRAME_CYCLES[lanes, registered_rams] == config.cycles_per_frame(32, 12)


def test_width_not_a_multiple_of_lanes_is_counted():
    """A frame whose runtime width is not a multiple of lanes is counted and dropped; the next
    good frame is bit-exact."""
    rng = np.random.default_rng(5)
    config = ProcessorConfig.create(max_width=32, max_height=16, lanes=4)
    processor = FastProcessor(config)
    good = pattern("blocks", 24, 10, rng)
    bad_beats = frame_beats(pattern("noise", 24, 10, rng), 4)
    beats = bad_beats + frame_beats(good, 4)
    settings = {0: (20, 22, 10), len(bad_beats): (20, 24, 10)}
    run = run_amaranth(processor, beats, settings)
    assert run.errors >= 1
    model = cornerpipe.corner_maps(good, 20, backend="reference")
    assert decode_frame(run.outputs, good.shape, model.params, 4).equals(model)


@pytest.mark.parametrize("options, message", [
    (dict(lanes=3), "lanes must be one of 1, 2, 4, 8, 16, not 3"),
    (dict(lanes=True), "lanes must be one of 1, 2, 4, 8, 16, not True"),
    (dict(lanes=8, max_width=16),
     "max_width must be an integer of at least 24 (three beats at lanes 8), not 16"),
    (dict(lanes=4, max_width=30), "max_width must be a multiple of lanes (4), not 30"),
    (dict(registered_rams=1), "registered_rams must be True or False, not 1"),
    (dict(keypoints="yes"), "keypoints must be True or False, not 'yes'"),
    (dict(sizes_checked=0), "sizes_checked must be True or False, not 0"),
])
def test_lanes_parameters(options, message):
    assert construction_error(ProcessorConfig.create, **options) == (ValueError, message)


def test_simulate_lanes_errors():
    image = np.zeros((10, 30), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"the image width 30 must be a multiple of lanes \(4\)"):
        cornerpipe.simulate(image, 20, lanes=4, simulator="amaranth")
    with pytest.raises(ValueError, match="lanes must be one of 1, 2, 4, 8, 16, not 5"):
        cornerpipe.simulate(image, 20, lanes=5, simulator="amaranth")


@pytest.mark.parametrize("lanes", [1, 4])
def test_without_keypoint_list(lanes):
    """Generated without the keypoint list the processor has the dense stream only, and it is
    still bit-exact under stalls."""
    rng = np.random.default_rng(9)
    config = ProcessorConfig.create(max_width=32, max_height=16, lanes=lanes, keypoints=False)
    processor = FastProcessor(config)
    assert not hasattr(processor, "keypoints")
    image = pattern("blocks", 32, 12, rng)
    run = run_amaranth(processor, frame_beats(image, lanes), {0: (20, 32, 12)}, stalls=0.35,
                       seed=2, expected=image.size // lanes)
    model = cornerpipe.corner_maps(image, 20, backend="reference")
    assert run.errors == 0 and model.corner.sum() > 0
    assert decode_frame(run.outputs, image.shape, model.params, lanes).equals(model)
