"""The Harris sums on the keypoint list (``harris=True``), in Amaranth's simulator and in
Verilator, against cornerpipe.harris.sums of the golden model's corners, bit for bit.

Frames are crops of real pictures, where corners are busiest, and a frame of noise of another
size, whose corners lie on every edge of the interior: the mirror at the picture's edge (the
9 x 9 neighbourhood reaches one pixel past it there) and the frame's own height are exercised
in one run, with gaps and stalls.
"""

import functools

import numpy as np
import pytest

import cornerpipe
from cornerpipe import harris, spec
from cornerpipe.gateware import FastProcessor, ProcessorConfig
from cornerpipe.gateware.layouts import keypoint_layout
from cornerpipe.sim import run_stream
from cornerpipe.sim.amaranth import run_amaranth
from cornerpipe.sim.codec import decode, decode_keypoints, frame_beats, split_keypoint_frames
from pictures import pattern
from real_images import photo_crop
from support import only_error, run

THRESHOLD = 20
WIDTH, HEIGHT = 32, 24


@functools.cache
def busiest_crop(name, preset, prefilter=None):
    """The WIDTH x HEIGHT part of a real picture's crop with the most corners."""
    pixels = photo_crop(name)
    counts = {(y, x): len(cornerpipe.detect(pixels[y:y + HEIGHT, x:x + WIDTH], THRESHOLD,
                                            preset=preset, prefilter=prefilter,
                                            backend="reference"))
              for y in range(0, pixels.shape[0] - HEIGHT, 32)
              for x in range(0, pixels.shape[1] - WIDTH, 32)}
    y, x = max(counts, key=counts.get)
    return np.ascontiguousarray(pixels[y:y + HEIGHT, x:x + WIDTH])


def frames(preset, lanes, prefilter=None):
    """Two real crops and a frame of noise (narrower and lower, at a low threshold)."""
    noise = pattern("noise", 24 if lanes < 8 else 32, 17, np.random.default_rng(lanes))
    return [(busiest_crop(name, preset, prefilter), THRESHOLD)
            for name in ("camera", "astronaut")] + [(noise.astype(np.uint8), 5)]


def listed(config, keypoints):
    """(x, y, a, b, c) of each keypoint of a frame's keypoint-list beats."""
    layout = keypoint_layout(config.options.score, max_width=config.max_width,
                             max_height=config.max_height, harris=True)
    beats = [decode(layout, word) for word in keypoints[:-1]]
    return [(beat["x"], beat["y"], *(beat["harris"][name] for name in "abc")) for beat in beats]


def expected(image, threshold, preset, prefilter=None):
    """The model's corners, with the sums on the picture as it comes (not prefiltered)."""
    corners = cornerpipe.detect(image, threshold, preset=preset, prefilter=prefilter,
                                backend="reference")
    a, b, c = harris.sums(image, corners.x, corners.y)
    return list(zip(*(values.tolist() for values in (corners.x, corners.y, a, b, c))))


def run_frames(simulator, config, pictures, stalls, seed):
    beats, settings = [], {}
    for image, threshold in pictures:
        settings[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image, config.lanes)
    if simulator == "amaranth":
        run = run_amaranth(FastProcessor(config), beats, settings, stalls=stalls, seed=seed)
    else:
        run = run_stream(simulator, config, beats, settings, stalls=stalls, seed=seed)
    return split_keypoint_frames(run.keypoints, config)


def check(config, preset, pictures, listings):
    prefilter = config.options.prefilter
    assert len(listings) == len(pictures)
    edges = set()
    for (image, threshold), keypoints in zip(pictures, listings):
        want = expected(image, threshold, preset, prefilter)
        assert listed(config, keypoints) == want
        height, width = image.shape
        for x, y, *_ in want:
            edges |= {side for side, on in (("left", x == 3), ("right", x == width - 4),
                                            ("top", y == 3), ("bottom", y == height - 4)) if on}
    # The mirror was needed on every side (a prefilter keeps corners further in), and the
    # real crops have corners.
    assert edges == (set() if prefilter else {"left", "right", "top", "bottom"})
    assert all(len(keypoints) > 5 for keypoints in listings[:2])


@pytest.mark.amaranth_sim
@pytest.mark.parametrize("lanes, preset, prefilter",
                         [(1, "opencv", None), (4, "kraft2008", None), (2, "opencv", "gauss5")])
def test_keypoints_carry_the_harris_sums(lanes, preset, prefilter):
    config = ProcessorConfig.create(max_width=WIDTH, max_height=HEIGHT, preset=preset,
                                    lanes=lanes, harris=True, prefilter=prefilter)
    pictures = frames(preset, lanes, prefilter)
    check(config, preset, pictures,
          run_frames("amaranth", config, pictures, 0.35, seed=lanes))


@pytest.mark.verilator
@pytest.mark.parametrize("lanes", [1, 4])
def test_verilator_keypoints_carry_the_harris_sums(lanes):
    """In Verilator with stalls, and through the codec into Corners: the float responses and
    the exact form, as detect(..., harris=True) gives them."""
    config = ProcessorConfig.create(max_width=64, max_height=HEIGHT, preset="opencv",
                                    lanes=lanes, harris=True)
    pictures = frames("opencv", lanes)
    listings = run_frames("verilator", config, pictures, 0.3, seed=5)
    check(config, "opencv", pictures, listings)
    for (image, threshold), keypoints in zip(pictures, listings):
        params = spec.resolve_params(threshold, "opencv")
        corners = decode_keypoints(keypoints, image.shape, config, params)
        assert corners == cornerpipe.detect(image, params, harris=True, backend="reference")


@pytest.mark.parametrize("options", [dict(nms=0), dict(keypoints=False)])
def test_harris_needs_the_keypoint_list_and_an_nms(options):
    with pytest.raises(spec.ParameterError, match="harris needs the keypoint list and an NMS"):
        ProcessorConfig.create(max_width=WIDTH, harris=True, **options)


def test_harris_is_a_flag():
    with pytest.raises(ValueError, match="harris must be True or False, not 1"):
        ProcessorConfig.create(max_width=WIDTH, harris=1)


@pytest.mark.parametrize("command", ["verilog", "ip"])
def test_cli_harris_needs_an_nms(capsys, tmp_path, command):
    status, _, err = run(capsys, command, "--harris", "--nms", "0", "--max-width", "32",
                         "-o", tmp_path / "out")
    assert status == 2
    assert only_error(err).startswith("--harris needs the keypoint list and an NMS of 3 or 5")

