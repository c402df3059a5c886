"""ORB features at one level (cornerpipe.orb, model.reference_features, the CPU path) against
OpenCV's ORB: keypoints, orientation bins, descriptors and the blur, on real pictures."""

import functools
import json
import math
from dataclasses import replace
from fractions import Fraction

import cv2
import numpy as np
import pytest

import cornerpipe
from cornerpipe import orb, spec
from cornerpipe.cpu import features as cpu_features
from cornerpipe.spec import ParameterError
from real_images import PHOTO_CROPS, gray_image, photo_crop
from support import only_error, run, save

THRESHOLDS = (12, 20, 40)
SIDE = 160
#: The photographs' crops and four more gray pictures (the checkerboard's corners lie on the
#: diagonals, where the bins follow fastAtan2): each cut to its centre SIDE x SIDE.
CROPS = (*PHOTO_CROPS, "cell", "checkerboard", "clock", "microaneurysms")


@functools.cache
def crop(name):
    pixels = photo_crop(name) if name in PHOTO_CROPS else gray_image(name)
    height, width = pixels.shape
    top, left = max(0, (height - SIDE) // 2), max(0, (width - SIDE) // 2)
    return np.ascontiguousarray(pixels[top:top + SIDE, left:left + SIDE])


def opencv_orb(threshold, edge=orb.DEFAULT_EDGE):
    return cv2.ORB_create(nfeatures=1 << 20, nlevels=1, fastThreshold=threshold,
                          edgeThreshold=edge)


@functools.cache
def features(name, threshold, edge=orb.DEFAULT_EDGE):
    """The golden model's and the CPU path's features of a crop, checked equal."""
    image = crop(name)
    model = cornerpipe.features(image, threshold, edge=edge, backend="reference")
    assert cornerpipe.features(image, threshold, edge=edge) == model
    return model


def opencv_bins(image, threshold, edge, found):
    """OpenCV's angle of each of ``found``'s keypoints, and its bin (checking that OpenCV finds
    the same keypoints, with the same Harris responses)."""
    keypoints = opencv_orb(threshold, edge).detect(image, None)
    assert sorted((int(k.pt[1]), int(k.pt[0])) for k in keypoints) == sorted(
        zip(found.y.tolist(), found.x.tolist()))
    by_point = {(int(k.pt[0]), int(k.pt[1])): k for k in keypoints}
    theirs = [by_point[point] for point in zip(found.x.tolist(), found.y.tolist())]
    # ORB's response is the Harris response, as the features carry it.
    np.testing.assert_array_equal(np.array([k.response for k in theirs], dtype=np.float32),
                                  found.harris)
    angles = np.array([k.angle for k in theirs])
    return angles, (angles // orb.BIN_DEGREES).astype(int) % orb.BINS


def _check_against_opencv(image, threshold, edge, found):
    """Keypoints equal to OpenCV's; bins mostly equal, the others within 0.5 degree of an
    edge; descriptors equal to OpenCV's for the bins' angles. Returns (keypoints, bins equal)."""
    angles, bins = opencv_bins(image, threshold, edge, found)
    ours = (found.angle // np.float32(orb.BIN_DEGREES)).astype(int)
    off = ours != bins
    to_edge = np.abs(angles - orb.BIN_DEGREES * np.round(angles / orb.BIN_DEGREES))
    assert (to_edge[off] < 0.5).all(), angles[off]
    keypoints, descriptors = opencv_orb(threshold, edge).compute(image, found.to_cv_keypoints())
    assert [k.pt for k in keypoints] == [(float(x), float(y)) for x, y in zip(found.x, found.y)]
    if len(found):
        np.testing.assert_array_equal(descriptors, found.descriptors)
    return len(found), int((~off).sum())


def test_keypoints_bins_and_descriptors_are_opencv_s():
    """On 24 real pictures at 3 thresholds: the keypoints and their Harris responses are
    OpenCV's, the bins OpenCV's for at least 99.5 % of them, every descriptor bit OpenCV's; the
    model and the CPU path agree."""
    assert len(CROPS) >= 20
    counted = np.zeros(2, dtype=int)
    for name in CROPS:
        for threshold in THRESHOLDS:
            counted += _check_against_opencv(crop(name), threshold, orb.DEFAULT_EDGE,
                                             features(name, threshold))
    keypoints, equal = counted
    assert keypoints > 5000 and equal >= 0.995 * keypoints, counted


def test_nfeatures_keeps_what_opencv_s_orb_keeps_and_describes_it_alike():
    """ORB's own cut: the 2N of highest FAST score, then the N of highest Harris response, ties
    kept; detectAndCompute's keypoints, responses and (for the bins' angles) descriptors."""
    cut = 0
    for name in CROPS[::2]:
        image = crop(name)
        for nfeatures in (5, 40):
            found = cornerpipe.features(image, 12, nfeatures=nfeatures)
            assert found == cornerpipe.features(image, 12, nfeatures=nfeatures,
                                                backend="reference")
            detector = cv2.ORB_create(nfeatures=nfeatures, nlevels=1, fastThreshold=12)
            keypoints = detector.detect(image, None)
            assert sorted((int(k.pt[1]), int(k.pt[0]), k.response) for k in keypoints) == sorted(
                zip(found.y.tolist(), found.x.tolist(), found.harris.tolist()))
            _, descriptors = detector.compute(image, found.to_cv_keypoints())
            if len(found):
                np.testing.assert_array_equal(descriptors, found.descriptors)
            cut += len(found) < len(features(name, 12))
    assert cut > 10


@pytest.mark.parametrize("edge", [0, 4, 16])
def test_a_small_edge_reads_the_mirrored_frame_as_opencv_does(edge):
    """Patches and samples past the picture read its mirror image, unsmoothed, as in OpenCV's
    framed copy; the edge keeps edge <= x < W - edge."""
    near = 0
    for name in CROPS[::3]:
        found = features(name, 20, edge)
        _check_against_opencv(crop(name), 20, edge, found)
        height, width = crop(name).shape
        inner = max(edge, spec.BORDER)
        assert ((found.x >= inner) & (found.x < width - inner)).all()
        to_edge = np.minimum.reduce([found.x, found.y, width - 1 - found.x,
                                     height - 1 - found.y])
        near += int((to_edge < orb.REACH).sum())
    assert near > 20


def test_a_picture_at_most_twice_the_edge_across_has_no_keypoints():
    image = crop("grass")[:62]
    assert len(cornerpipe.features(image, 20, edge=31)) == 0
    assert len(opencv_orb(20).detect(image, None)) == 0
    assert len(cornerpipe.features(image[:63], 20, edge=31)) == 0
    assert len(cornerpipe.features(crop("grass")[:64], 20, edge=31)) > 0


def _opencv_blur(image):
    kernel = cv2.getGaussianKernel(7, 2, cv2.CV_32F)
    return cv2.sepFilter2D(image, -1, kernel, kernel, borderType=cv2.BORDER_REFLECT_101)


def test_the_blur_is_opencv_s_on_random_and_real_pictures():
    """orb.blur and the CPU kernel equal OpenCV's float path, borders included, on pictures of
    many widths (OpenCV's vector loop and its scalar tail) and on real ones."""
    np.testing.assert_array_equal(
        orb.BLUR_KERNEL, cv2.getGaussianKernel(7, 2, cv2.CV_32F).ravel()[3:])
    generator = np.random.default_rng(7)
    pictures = [generator.integers(0, 256, size, dtype=np.uint8)
                for size in generator.integers(7, 90, (60, 2))]
    pictures += [crop(name) for name in CROPS[:8]]
    for image in pictures:
        expected = _opencv_blur(image)
        np.testing.assert_array_equal(orb.blur(image), expected)
        out = np.empty_like(image)
        cpu_features._blur(image, out)
        np.testing.assert_array_equal(out, expected)


def test_orb_smooths_with_the_float_path_not_gaussian_blur_s_fixed_point():
    """Why the blur is sepFilter2D's: ORB blurs a submatrix of its framed copy, for which
    GaussianBlur leaves its 8-bit fixed-point path, which cv2.GaussianBlur of a whole picture
    takes. The two differ on a real picture, and the descriptors follow the float path."""
    image = crop("coins")
    fixed = cv2.GaussianBlur(image, (7, 7), 2, 2, borderType=cv2.BORDER_REFLECT_101)
    assert (fixed != _opencv_blur(image)).sum() > 100


def test_the_patch_rows_are_opencv_s_umax():
    # ORB_Impl's umax for patchSize 31 (computed there, not exposed by cv2).
    assert orb.PATCH_ROWS == (15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3)
    assert orb.MAX_MOMENT == 255 * 2448


def _tangent(degrees):
    return math.tan(math.radians(degrees))


def test_the_edge_fractions_separate_every_pair_of_moments_from_the_tangent():
    """Each fraction p/q is a convergent of its tangent with q > MAX_MOMENT, which is what makes
    the comparisons exact: |t - p/q| < 1 / q**2, and the convergent before it is coarser."""
    for k, fraction in enumerate(orb.EDGE_FRACTIONS, start=1):
        tangent = _tangent(k * orb.BIN_DEGREES)
        assert fraction.denominator > orb.MAX_MOMENT
        assert abs(tangent - fraction) < 1 / fraction.denominator ** 2
        coarser = Fraction(tangent).limit_denominator(orb.MAX_MOMENT)
        assert coarser != fraction and abs(tangent - coarser) > abs(tangent - fraction)


def test_angle_bin_is_the_floor_of_the_exact_angle():
    generator = np.random.default_rng(3)
    m01, m10 = generator.integers(-orb.MAX_MOMENT, orb.MAX_MOMENT + 1, (2, 200000))
    angle = np.degrees(np.arctan2(m01, m10)) % 360
    clear = np.abs(angle / orb.BIN_DEGREES - np.round(angle / orb.BIN_DEGREES)) > 1e-9
    expected = (angle // orb.BIN_DEGREES).astype(int) % orb.BINS
    np.testing.assert_array_equal(orb.angle_bin(m01, m10)[clear], expected[clear])
    np.testing.assert_array_equal(cpu_features._bins(m01, m10), orb.angle_bin(m01, m10))
    # The axes and diagonals, and tiny angles both sides of 0: fastAtan2 puts 45 and 225
    # degrees just below.
    eighth = orb.BINS // 8
    cases = {(0, 0): 0, (0, 5): 0, (5, 0): 2 * eighth, (0, -5): 4 * eighth, (-5, 0): 6 * eighth,
             (7, 7): eighth - 1, (7, -7): 3 * eighth, (-7, -7): 5 * eighth - 1,
             (-7, 7): 7 * eighth, (1, orb.MAX_MOMENT): 0, (-1, orb.MAX_MOMENT): orb.BINS - 1}
    for (m01_, m10_), expected_bin in cases.items():
        assert orb.angle_bin(m01_, m10_) == expected_bin, (m01_, m10_)
    m01, m10 = np.array(list(cases), dtype=np.int64).T
    np.testing.assert_array_equal(cpu_features._bins(m01, m10), list(cases.values()))


def test_every_bin_s_pattern_is_opencv_s():
    """For each of the bins, OpenCV's descriptor of a noise picture's centre with the bin's
    angle: every sample offset rounded as OpenCV rounds it."""
    assert orb.ROTATED_PATTERN.shape == (orb.BINS, 256, 2, 2) and orb.REACH == 18
    generator = np.random.default_rng(5)
    detector = opencv_orb(20, 0)
    for k in range(orb.BINS):
        image = generator.integers(0, 256, (48, 48), dtype=np.uint8)
        keypoint = cv2.KeyPoint(24.0, 24.0, 31.0, float(orb.bin_angle(k)), 0.0, 0)
        _, descriptors = detector.compute(image, [keypoint])
        mine = orb.describe(orb.extend(orb.blur(image)), np.array([24]), np.array([24]),
                            np.array([k]))
        np.testing.assert_array_equal(mine, descriptors, f"bin {k}")


def test_corners_carry_features_through_slicing_records_and_keypoints(tmp_path):
    found = features(CROPS[0], 20)
    assert found.angle.dtype == np.float32 and found.descriptors.shape == (len(found), 32)
    part = found[3:7]
    np.testing.assert_array_equal(part.descriptors, found.descriptors[3:7])
    assert part != found[2:6] and part == found[3:7]
    [keypoint] = found[:1].to_cv_keypoints()
    assert (keypoint.size, keypoint.octave, keypoint.angle) == (31.0, 0, float(found.angle[0]))
    assert keypoint.response == float(found.harris[0])
    record = found.to_dict("camera")
    first = record["corners"][0]
    assert first["angle"] == float(found.angle[0])
    assert bytes.fromhex(first["descriptor"]) == found.descriptors[0].tobytes()
    path = tmp_path / "features.jsonl"
    path.write_text(json.dumps(record) + "\n")
    # A record holds OpenCV's float Harris response, not the exact integer form.
    assert cornerpipe.read_corners(path)["camera"] == replace(found, harris_exact=None)
    assert cornerpipe.detect(crop(CROPS[0]), 20).angle is None


def test_the_parameters_are_checked():
    image = crop(CROPS[0])
    with pytest.raises(ParameterError, match=r"^preset must be opencv for ORB features .*, not "
                                             r"preset kraft2008, n=9"):
        cornerpipe.features(image, spec.resolve_params(20))
    with pytest.raises(ParameterError, match=r"^edge must be an integer of at least 0, not -1$"):
        cornerpipe.features(image, edge=-1)
    with pytest.raises(ParameterError, match=r"^edge must be an integer of at least 0, not 3.0$"):
        cornerpipe.features(image, edge=3.0)
    with pytest.raises(ParameterError, match=r"^nfeatures must be a positive integer or None, "
                                             r"not 0$"):
        cornerpipe.features(image, nfeatures=0)
    with pytest.raises(ParameterError, match=r"^backend must be one of cpu, reference"):
        cornerpipe.features(image, backend="gpu")
    assert cornerpipe.features(image, spec.resolve_params(20, "opencv")) == features(CROPS[0], 20)


def test_the_command_line_writes_features_as_records_and_arrays(tmp_path, capsys):
    image = crop(CROPS[0])
    picture = save(tmp_path / "crop.png", image)
    records, arrays = tmp_path / "features.jsonl", tmp_path / "features.data"
    status, _, _ = run(capsys, "detect", picture, "--features", "orb", "--preset", "opencv",
                       "-t", 20, "--edge", 20, "--jsonl", records, "--npz", arrays)
    assert status == 0
    expected = cornerpipe.features(image, 20, edge=20)
    assert cornerpipe.read_corners(records)[str(picture)] == replace(expected, harris_exact=None)
    stored = np.load(arrays)
    assert stored["images"].tolist() == [str(picture)] and (stored["image"] == 0).all()
    for name in ("x", "y", "score", "harris", "angle", "descriptors"):
        np.testing.assert_array_equal(stored[name], getattr(expected, name))


def test_the_command_line_takes_orb_s_defaults_and_refuses_another_preset(tmp_path, capsys):
    """--features orb alone is cornerpipe.features with its defaults (ORB's: the opencv
    preset, t = 20); another preset given is refused."""
    image = crop(CROPS[1])
    picture, records = save(tmp_path / "crop.png", image), tmp_path / "features.jsonl"
    status, _, err = run(capsys, "detect", picture, "--features", "orb", "--jsonl", records)
    assert status == 0, err
    assert cornerpipe.read_corners(records)[str(picture)] == replace(
        cornerpipe.features(image), harris_exact=None)
    status, _, err = run(capsys, "detect", "--features", "orb", "--preset", "kraft2008")
    assert status == 2
    assert only_error(err).startswith("--preset must be opencv for ORB features (OpenCV's "
                                      "FAST), not preset kraft2008")
    status, _, err = run(capsys, "detect", "--features", "orb", "--preset", "opencv",
                         "--edge", -1)
    assert only_error(err) == "--edge must be an integer of at least 0, not -1"
