"""The ORB unit (gateware/stages/orb_features.py, ``orb=True``) in Verilator with stalls,
against the golden model's ORB features (cornerpipe.model.reference_features, itself checked
against OpenCV in tests/test_orb.py): every keypoint's position, score, Harris response,
orientation bin and descriptor, bit for bit, at 1 and 4 lanes, each frame with its own edge.

The unit describes a keypoint in about 170 cycles (docs/spec.md, "ORB features in the
processor"), so the frames where every keypoint must come out hold fewer than it keeps up with:
real crops at a high threshold at 1 lane, and at 4 lanes (four times the pixels per cycle)
real crops at higher thresholds in wide frames. A dense crop shows what happens past that: the
keypoints that come out are still exact, the others are dropped, and the end beat counts
those that came out.
"""

import numpy as np
import pytest
import skimage.data

import cornerpipe
from cornerpipe import model, orb, spec
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi.registers import register_map
from cornerpipe.sim import run_stream, simulate
from cornerpipe.sim.codec import decode_keypoints, frame_beats, split_keypoint_frames
from cornerpipe.sim.ip_core import run_ip
from cornerpipe.tools import ToolError

HEIGHT = 96


def padded(picture, width=1024):
    """``picture`` with a flat grey band on its right to ``width``: a wide frame, whose rows
    give the unit the time its keypoints take at 4 lanes."""
    out = np.full((HEIGHT, width), 128, dtype=np.uint8)
    out[:, :picture.shape[1]] = picture
    return out


def crops(width=256):
    return [np.ascontiguousarray(skimage.data.camera()[100:100 + HEIGHT, 100:100 + width]),
            np.ascontiguousarray(skimage.data.astronaut()[50:50 + HEIGHT, 150:150 + width, 1])]


def described(config, frames, stalls, seed):
    """Each frame (picture, threshold, edge) through the processor: its Corners."""
    beats, settings = [], {}
    for picture, threshold, edge in frames:
        settings[len(beats)] = (threshold, picture.shape[1], HEIGHT, edge)
        beats += frame_beats(picture, config.lanes)
    run = run_stream("verilator", config, beats, settings, stalls=stalls, seed=seed,
                     idle_limit=20_000)
    return [decode_keypoints(listing, picture.shape, config,
                             spec.resolve_params(threshold, "opencv"))
            for listing, (picture, threshold, _) in zip(
                split_keypoint_frames(run.keypoints, config), frames)]


FIELDS = ("x", "y", "score", "harris", "angle", "descriptors")


def one_lane():
    """The 1-lane processor with ORB features that cornerpipe.simulate builds for the crops:
    one Verilator build for every test here at 1 lane."""
    return ProcessorConfig.create(max_width=256, max_height=4096, preset="opencv",
                                  harris=True, orb=True)


def expected(picture, threshold, edge):
    return model.reference_features(picture, spec.resolve_params(threshold, "opencv"), edge)


@pytest.mark.verilator
@pytest.mark.parametrize("lanes", [1, 4])
def test_every_keypoint_described_as_the_model_does(lanes):
    if lanes == 1:
        frames = [(crops()[0], 60, 31), (crops()[1], 60, 21)]
    else:
        frames = [(padded(skimage.data.camera()[300:396]), 80, 31),
                  (padded(skimage.data.coins()[100:196]), 100, 21)]
    config = one_lane() if lanes == 1 else ProcessorConfig.create(
        max_width=frames[0][0].shape[1], max_height=HEIGHT, preset="opencv", lanes=lanes,
        harris=True, orb=True)
    for got, (picture, *settings) in zip(described(config, frames, 0.3, lanes), frames):
        want = expected(picture, *settings)
        assert len(want) >= 4
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field), field)


@pytest.mark.verilator
def test_past_its_rate_the_unit_drops_keypoints_but_describes_the_rest_exactly():
    config = one_lane()
    picture = crops()[0]
    got, = described(config, [(picture, 20, 31)], 0.0, 0)
    want = expected(picture, 20, 31)
    index = {(x, y): k for k, (x, y) in enumerate(zip(want.x, want.y))}
    kept = [index[x, y] for x, y in zip(got.x, got.y)]
    assert 0 < len(kept) < len(want) and kept == sorted(kept)
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field)[kept], field)


@pytest.mark.parametrize("options, message", [
    (dict(), "orb needs harris=True"),
    (dict(harris=True, grid_max_per_cell=2), "orb cannot be combined with a grid yet"),
])
def test_orb_features_need_the_harris_sums_and_no_grid(options, message):
    with pytest.raises(spec.ParameterError, match=message):
        ProcessorConfig.create(max_width=64, orb=True, **options)


@pytest.mark.verilator
def test_simulate_gives_the_features_that_features_gives():
    picture = crops()[1]
    run = simulate(picture, 60, preset="opencv", orb=True, edge=25, stalls=0.2)
    want = cornerpipe.features(picture, 60, edge=25)
    assert len(want) >= 8
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(run.corners, field), getattr(want, field), field)


@pytest.mark.parametrize("edge, message", [
    (20, "edge must be an integer of at least 21 (the processor's ORB unit describes no "
         "keypoint nearer the picture's edge), not 20"),
    (31.0, "edge must be an integer of at least 21"),
])
def test_simulate_refuses_an_edge_the_unit_does_not_take(edge, message):
    with pytest.raises(spec.ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        simulate(crops()[1], 60, preset="opencv", orb=True, edge=edge)


def test_simulate_takes_an_edge_only_with_orb():
    with pytest.raises(spec.ParameterError, match="edge is for the ORB features"):
        simulate(crops()[1], 60, preset="opencv", edge=31)


def ip_config():
    return ProcessorConfig.create(max_width=256, max_height=HEIGHT, preset="opencv",
                                  harris=True, orb=True)


@pytest.mark.verilator
def test_the_ip_core_sends_the_features_and_takes_edge_from_its_register():
    """Through the IP core's registers (EDGE, FEATURES_DROPPED) and keypoint stream (the bin
    and the descriptor after the Harris sums), in Verilator with stalls."""
    frames = [(crops()[0], 60, 0, 31), (crops()[1], 60, 0, 25)]
    for result, (picture, threshold, _, edge) in zip(run_ip(ip_config(), frames, stalls=0.3),
                                                     frames):
        want = expected(picture, threshold, edge)
        assert len(want) >= 8
        np.testing.assert_array_equal(result.keypoints,
                                      np.stack([want.x, want.y, want.score], axis=1))
        np.testing.assert_array_equal(orb.bin_angle(result.bins), want.angle)
        np.testing.assert_array_equal(result.descriptors, want.descriptors)
        assert result.end_count == len(want)
        assert result.registers["LAST_COUNT"] == len(want)


@pytest.mark.verilator
def test_the_ip_core_refuses_an_edge_its_orb_unit_does_not_take():
    registers = {register.name: register for register in register_map(ip_config())}
    assert registers["EDGE"].reset == orb.DEFAULT_EDGE
    with pytest.raises(ToolError, match="answered the write of EDGE with SLVERR"):
        run_ip(ip_config(), [(crops()[0], 60, 0, 20)])
