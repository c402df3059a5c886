"""The prefilter (docs/spec.md, "Prefilter"): the filter bit-exact with OpenCV's 8-bit
GaussianBlur where it is defined, and cornerpipe through it equal to OpenCV's FAST on the
blurred picture inside the margin, in both backends, on crops of real pictures."""

import json

import cv2
import numpy as np
import pytest

import cornerpipe
from cornerpipe import spec
from cornerpipe.cpu.prefilter import filtered
from cornerpipe.results import read_corners
from oracles import opencv_keypoints, points
from real_images import gray_image
from support import only_error, run, save

KERNELS = {"gauss3": 3, "gauss5": 5}
BACKENDS = ("reference", "cpu")
#: Small crops (x, y) of real pictures, 64 x 48, where each has corners at t = 20.
CROPS = {"camera": (200, 100), "astronaut": (180, 60), "coins": (40, 60)}
THRESHOLD = 12


def crop(name):
    x, y = CROPS[name]
    return np.ascontiguousarray(gray_image(name)[y:y + 48, x:x + 64])


def blurred(image, name):
    size = KERNELS[name]
    return cv2.GaussianBlur(image, (size, size), 0)


def inside(triples, shape, margin):
    """The (y, x, ...) triples at least ``margin`` from every edge."""
    height, width = shape
    return [each for each in triples
            if margin <= each[0] < height - margin and margin <= each[1] < width - margin]


def ties(seed, shape=(40, 52)):
    """Pixels of 0 and 255: the 2-D sums hit every rounding tie (sum / 2 ** shift = k + 0.5)."""
    return np.where(np.random.default_rng(seed).random(shape) < 0.5, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("picture", [*CROPS, "ties", "random"])
def test_the_filter_is_opencvs_gaussian_blur(name, picture):
    image = {"ties": ties(1), "random": np.random.default_rng(2).integers(
        0, 256, (37, 61), dtype=np.uint8)}.get(picture)
    image = crop(picture) if image is None else image
    r = spec.prefilter_radius(name)
    expected = blurred(image, name)[r:-r, r:-r]
    np.testing.assert_array_equal(spec.prefilter(image, name), expected)
    np.testing.assert_array_equal(filtered(image, name), expected)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("picture", CROPS)
def test_opencv_preset_equals_opencv_fast_on_the_blurred_picture(picture, name, backend):
    image = crop(picture)
    border = 3 + spec.prefilter_radius(name)
    got = points(cornerpipe.detect(image, THRESHOLD, preset="opencv", prefilter=name,
                                   backend=backend))
    # No corner within the grown border; beyond it, OpenCV's NMS may still have suppressed a
    # corner by a neighbour in the border, so the equality holds one pixel (3 x 3 NMS) in.
    assert got == inside(got, image.shape, border) and len(got) > 5
    expected = opencv_keypoints(blurred(image, name), THRESHOLD)
    assert inside(got, image.shape, border + 1) == inside(expected, image.shape, border + 1)
    # Without NMS the corner sets are equal right up to the border (OpenCV leaves the
    # responses 0 then).
    corners = cornerpipe.detect(image, THRESHOLD, preset="opencv", prefilter=name, nms=0,
                                backend=backend)
    expected = opencv_keypoints(blurred(image, name), THRESHOLD, nonmax=False)
    assert ([(y, x) for y, x, _ in points(corners)]
            == [(y, x) for y, x, _ in inside(expected, image.shape, border)])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", KERNELS)
def test_kraft2008_sees_the_blurred_picture(name, backend):
    # The paper's preset through the prefilter is the paper's preset on OpenCV's blurred
    # picture, inside the border and the 5 x 5 NMS's reach.
    image = crop("camera")
    margin = 3 + spec.prefilter_radius(name) + 2
    got = cornerpipe.corner_maps(image, THRESHOLD, prefilter=name, backend=backend)
    plain = cornerpipe.corner_maps(blurred(image, name), THRESHOLD, backend="reference")
    window = np.s_[margin:-margin, margin:-margin]
    for each in ("candidate", "score", "corner"):
        np.testing.assert_array_equal(getattr(got, each)[window], getattr(plain, each)[window],
                                      each)
    assert got.corner.sum() > 5


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("preset", spec.PRESETS)
@pytest.mark.parametrize("shape", [(7, 7), (11, 11), (12, 40), (48, 64)])
def test_the_backends_agree(name, preset, shape):
    # The small sizes leave a filtered picture under 7 x 7 (no corners) or just 7 x 7.
    image = crop("astronaut")[:shape[0], :shape[1]]
    image = np.ascontiguousarray(np.where(np.arange(image.size).reshape(shape) % 3 == 0, 255,
                                          image).astype(np.uint8))
    reference = cornerpipe.corner_maps(image, 5, preset=preset, prefilter=name,
                                       backend="reference")
    cpu = cornerpipe.corner_maps(image, 5, preset=preset, prefilter=name, backend="cpu")
    for each in ("candidate", "score", "corner"):
        np.testing.assert_array_equal(getattr(cpu, each), getattr(reference, each), each)
    assert cornerpipe.detect(image, 5, preset=preset, prefilter=name) == reference.corners()


def test_the_parameters_say_the_prefilter():
    params = spec.resolve_params(35, prefilter="gauss5")
    assert params.prefilter == "gauss5" and params.options.border == 5
    assert params.describe().endswith(", prefilter gauss5")
    assert params.to_dict()["prefilter"] == "gauss5"
    # Without one, the records are what they were before there were prefilters.
    assert "prefilter" not in spec.resolve_params(35).to_dict()
    assert spec.resolve_params(35).options.border == 3


@pytest.mark.parametrize("value", ["gauss7", "", 3, True])
def test_a_prefilter_it_does_not_have_is_one_line_naming_it(value):
    with pytest.raises(spec.ParameterError) as caught:
        cornerpipe.detect(crop("camera"), 35, prefilter=value)
    assert str(caught.value) == f"prefilter must be one of None, gauss3, gauss5, not {value!r}"
    assert caught.value.parameter == "prefilter"


def test_detect_on_the_command_line(capsys, tmp_path):
    path = save(tmp_path / "crop.png", crop("camera"))
    out_file = tmp_path / "c.json"
    status, _, _ = run(capsys, "detect", path, "--prefilter", "gauss3", "-t", THRESHOLD,
                       "--json", out_file)
    assert status == 0
    expected = cornerpipe.detect(crop("camera"), THRESHOLD, prefilter="gauss3")
    [record] = json.loads(out_file.read_text())["images"]
    assert record["params"]["prefilter"] == "gauss3"
    assert read_corners(out_file) == {str(path): expected} and len(expected) > 5

    status, _, err = run(capsys, "detect", path, "--prefilter", "gauss7")
    assert status == 2
    assert only_error(err) == "--prefilter must be one of None, gauss3, gauss5, not 'gauss7'"
