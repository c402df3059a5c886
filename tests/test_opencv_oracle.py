"""The `opencv` preset against OpenCV itself (SPEC.md, "Presets"): same points, same response."""

import pytest

import cornerpipe
from oracles import opencv_keypoints, points

THRESHOLDS = (5, 20, 35, 80)


def test_all_real_images_are_present_and_not_vacuous(real_images):
    assert [name for name, _ in real_images] == ["camera", "brick", "grass", "gravel", "moon",
                                                  "astronaut"]
    for name, pixels in real_images:
        assert pixels.shape == (512, 512)
        # The comparisons below are not empty ones: every image has plenty of corners at t=20.
        assert len(opencv_keypoints(pixels, 20, nonmax=True)) > 100, name


@pytest.mark.parametrize("threshold", THRESHOLDS)
def test_opencv_preset_equals_opencv(real_image, threshold):
    name, pixels = real_image
    expected = opencv_keypoints(pixels, threshold, nonmax=True)
    got = points(cornerpipe.detect(pixels, threshold, preset="opencv"))
    # (brick, whose contrast is low, has no corner at all at t=80: both must then be empty.)
    assert got == expected, name


@pytest.mark.parametrize("preset", ["opencv", "kraft2008"])
@pytest.mark.parametrize("threshold", THRESHOLDS)
def test_corner_set_without_nms_equals_opencv(real_image, threshold, preset):
    # The corner set does not depend on the score or on NMS ties, so with nms=0 both presets
    # (n = 9) give OpenCV's nonmaxSuppression=False points.
    name, pixels = real_image
    expected = [(y, x) for y, x, _ in opencv_keypoints(pixels, threshold, nonmax=False)]
    corners = cornerpipe.detect(pixels, threshold, preset=preset, nms=0)
    got = sorted(zip(corners.y.tolist(), corners.x.tolist()))
    assert got == expected, name
    # ... and that set is exactly the pre-NMS corner map.
    maps = cornerpipe.corner_maps(pixels, threshold, preset=preset)
    assert int(maps.candidate.sum()) == len(expected)
