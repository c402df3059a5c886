"""The ORB unit (gateware/stages/orb_features.py, ``orb=True``) in Verilator with stalls,
against the golden model's ORB features (cornerpipe.model.reference_features, itself checked
against OpenCV in tests/test_orb.py): every keypoint's position, score, Harris response,
orientation bin and descriptor, bit for bit, at 1 lane in the processor and at 4 lanes
through the IP core's registers and keypoint stream, each frame with its own edge.

The unit describes a keypoint in about 170 cycles (docs/spec.md, "ORB features in the
processor"), so the frames where every keypoint must come out hold fewer than it keeps up with:
real crops at a high threshold at 1 lane, and at 4 lanes (four times the pixels per cycle)
real crops at higher thresholds in wide frames. A dense crop shows what happens past that: the
keypoints that come out are still exact, the others are dropped, counted, and the end beat
counts those that came out. Two Verilator builds: the processor that cornerpipe.simulate
generates for the crops, and the IP core at 4 lanes.
"""

import numpy as np
import pytest
import skimage.data

import cornerpipe
from cornerpipe import model, orb, spec
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi.registers import register_map
from cornerpipe.sim import simulate
from cornerpipe.sim.ip_core import run_ip
from cornerpipe.tools import ToolError

#: On one xdist worker: the tests share two Verilator builds, and a second worker that asked
#: for a build already being made would stand idle until it is done.
pytestmark = pytest.mark.xdist_group("orb_features")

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


FIELDS = ("x", "y", "score", "harris", "angle", "descriptors")


def expected(picture, threshold, edge):
    return model.reference_features(picture, spec.resolve_params(threshold, "opencv"), edge)


def check(got, want, kept=None):
    """``got`` (Corners) are the keypoints ``kept`` (indices, default all) of ``want``."""
    kept = np.arange(len(want)) if kept is None else kept
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field)[kept], field)


@pytest.mark.verilator
@pytest.mark.parametrize("picture, edge", [(0, 31), (1, 21)])
def test_every_keypoint_described_as_the_model_does(picture, edge):
    """Through cornerpipe.simulate, whose Corners are those cornerpipe.features gives."""
    picture = crops()[picture]
    run = simulate(picture, 60, preset="opencv", orb=True, edge=edge, stalls=0.3, seed=edge)
    want = expected(picture, 60, edge)
    assert len(want) >= 8 and want == cornerpipe.features(picture, 60, edge=edge)
    check(run.corners, want)


@pytest.mark.verilator
def test_past_its_rate_the_unit_drops_keypoints_but_describes_the_rest_exactly():
    picture = crops()[0]
    got = simulate(picture, 20, preset="opencv", orb=True).corners
    want = expected(picture, 20, orb.DEFAULT_EDGE)
    index = {(x, y): k for k, (x, y) in enumerate(zip(want.x, want.y))}
    kept = [index[x, y] for x, y in zip(got.x, got.y)]
    assert 0 < len(kept) < len(want) and kept == sorted(kept)
    check(got, want, kept)


@pytest.mark.parametrize("options, message", [
    (dict(), "orb needs harris=True"),
    (dict(harris=True, grid_max_per_cell=2), "orb cannot be combined with a grid yet"),
])
def test_orb_features_need_the_harris_sums_and_no_grid(options, message):
    with pytest.raises(spec.ParameterError, match=message):
        ProcessorConfig.create(max_width=64, orb=True, **options)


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
    return ProcessorConfig.create(max_width=1024, max_height=HEIGHT, preset="opencv", lanes=4,
                                  harris=True, orb=True)


@pytest.mark.verilator
def test_the_ip_core_at_4_lanes_sends_every_keypoint_and_takes_edge_from_its_register():
    """Through the IP core's registers (EDGE, FEATURES_DROPPED) and keypoint stream (the bin
    and the descriptor after the Harris sums), in Verilator with stalls; the last frame,
    narrower, is dense for 4 lanes, and the unit drops keypoints and counts them."""
    frames = [(padded(skimage.data.camera()[300:396]), 80, 0, 31),
              (padded(skimage.data.coins()[100:196]), 100, 0, 21),
              (crops()[0], 30, 0, 25)]
    results = run_ip(ip_config(), frames, stalls=0.3)
    dropped = 0
    for number, (result, (picture, threshold, _, edge)) in enumerate(zip(results, frames)):
        want = expected(picture, threshold, edge)
        index = {(x, y): k for k, (x, y) in enumerate(zip(want.x, want.y))}
        kept = [index[x, y] for x, y, _ in result.keypoints]
        if number < 2:
            assert len(want) >= 4 and kept == list(range(len(want)))
        else:
            assert 0 < len(kept) < len(want) and kept == sorted(kept)
        np.testing.assert_array_equal(result.keypoints,
                                      np.stack([want.x, want.y, want.score], axis=1)[kept])
        np.testing.assert_array_equal(orb.bin_angle(result.bins), want.angle[kept])
        np.testing.assert_array_equal(result.descriptors, want.descriptors[kept])
        assert result.end_count == result.registers["LAST_COUNT"] == len(kept)
        dropped += len(want) - len(kept)
        assert result.registers["FEATURES_DROPPED"] == dropped


@pytest.mark.verilator
def test_the_ip_core_refuses_an_edge_its_orb_unit_does_not_take():
    registers = {register.name: register for register in register_map(ip_config())}
    assert registers["EDGE"].reset == orb.DEFAULT_EDGE
    with pytest.raises(ToolError, match="answered the write of EDGE with SLVERR"):
        run_ip(ip_config(), [(padded(crops()[0]), 60, 0, 20)])
