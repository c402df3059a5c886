"""The Harris response (cornerpipe.harris): bit-identical to OpenCV's ORB on real photographs,
the same in every backend and output, and the exact integer form that ranks, with its tie
rule."""

import json

import cv2
import numpy as np
import pytest

import cornerpipe
from cornerpipe import harris
from cornerpipe.spec import ParameterError
from pictures import picture
from real_images import PHOTO_CROPS, photo_crop
from support import run

THRESHOLDS = (10, 20, 40)
#: ORB's edgeThreshold: its default, and the FAST border itself, where the 9 x 9 neighbourhood
#: of a corner reaches a mirrored pixel.
EDGES = (31, 3)


def orb_keypoints(image, threshold, edge):
    orb = cv2.ORB_create(nfeatures=1 << 20, nlevels=1, scoreType=cv2.ORB_HARRIS_SCORE,
                         fastThreshold=threshold, edgeThreshold=edge)
    return orb.detect(image, None)


def inside(corners, edge):
    """The corners ORB keeps: those at least ``edge`` pixels inside the picture."""
    keep = ((corners.x >= edge) & (corners.x < corners.width - edge)
            & (corners.y >= edge) & (corners.y < corners.height - edge))
    return corners[keep]


@pytest.mark.parametrize("name", PHOTO_CROPS)
def test_responses_are_opencv_orbs(name):
    image = photo_crop(name)
    for threshold in THRESHOLDS:
        corners = cornerpipe.detect(image, threshold, preset="opencv", harris=True)
        for edge in EDGES:
            expected = orb_keypoints(image, threshold, edge)
            ours = inside(corners, edge)
            assert len(expected) > 0, (name, threshold, edge)
            assert [keypoint.pt for keypoint in expected] == list(zip(ours.x.tolist(),
                                                                      ours.y.tolist()))
            responses = np.array([keypoint.response for keypoint in expected], dtype=np.float32)
            assert ours.harris.dtype == np.float32
            assert np.array_equal(ours.harris.view(np.int32), responses.view(np.int32)), \
                (name, threshold, edge)


def test_the_photographs_are_twenty_distinct_pictures():
    crops = [photo_crop(name) for name in PHOTO_CROPS]
    assert len(crops) >= 20
    assert all(crop.shape[0] <= 256 and crop.shape[1] <= 256 for crop in crops)
    assert len({crop.tobytes() for crop in crops}) == len(crops)


@pytest.mark.parametrize("kind", ["noise", "squares", "blocks"])
def test_backends_agree_up_to_the_edges(kind):
    # Dense corners on the picture's 3-pixel border too, where the block reads mirrored pixels.
    image = picture(61, 37, seed=4, kind=kind)
    cpu = cornerpipe.detect(image, 5, preset="opencv", harris=True)
    reference = cornerpipe.detect(image, 5, preset="opencv", harris=True, backend="reference")
    assert cpu == reference
    assert min(cpu.x) == 3 and min(cpu.y) == 3 and max(cpu.x) == 57 and max(cpu.y) == 33
    assert np.array_equal(cpu.harris_exact, harris.exact_response(*naive_sums(image, cpu)))


def naive_sums(image, corners):
    """a, b, c read off the spec's words: Python integers, the edge mirrored by hand."""
    height, width = image.shape

    def pixel(x, y):
        x = -x if x < 0 else 2 * width - 2 - x if x >= width else x
        y = -y if y < 0 else 2 * height - 2 - y if y >= height else y
        return int(image[y, x])

    sums = []
    for cx, cy in zip(corners.x.tolist(), corners.y.tolist()):
        a = b = c = 0
        for y in range(cy - 3, cy + 4):
            for x in range(cx - 3, cx + 4):
                ix = sum(w * (pixel(x + 1, y + dy) - pixel(x - 1, y + dy))
                         for dy, w in ((-1, 1), (0, 2), (1, 1)))
                iy = sum(w * (pixel(x + dx, y + 1) - pixel(x + dx, y - 1))
                         for dx, w in ((-1, 1), (0, 2), (1, 1)))
                a, b, c = a + ix * ix, b + iy * iy, c + ix * iy
        sums.append((a, b, c))
    return tuple(np.array(column, dtype=np.int64) for column in zip(*sums))


def test_the_exact_form_orders_as_the_float_but_for_rounding():
    image = photo_crop("camera")
    corners = cornerpipe.detect(image, 10, preset="opencv", harris=True)
    a, b, c = harris.sums(image, corners.x, corners.y)
    assert np.array_equal(corners.harris_exact, 25 * (a * b - c * c) - (a + b) ** 2)
    order = np.argsort(corners.harris_exact, kind="stable")
    steps = np.diff(corners.harris[order].astype(np.float64))
    assert len(steps) > 1000 and (steps < 0).sum() <= len(steps) // 1000


def test_the_exact_form_fits_its_bits():
    # Columns 0, 0, 255, 255, ...: |Ix| = 4 * 255 at every pixel, the largest a (and, turned,
    # b) there is; the extremes of H are at a = b with c = 0 and at b = c = 0.
    stripes = np.tile(np.array([0, 0, 255, 255], dtype=np.uint8), (12, 3))
    a, b, c = harris.sums(stripes, [6], [6])
    assert (a.item(), b.item(), c.item()) == (49 * 1020 ** 2, 0, 0)
    limit = 1 << (harris.EXACT_BITS - 1)
    assert -limit <= harris.exact_response(a, 0, 0) < harris.exact_response(a, a, 0) < limit
    assert harris.exact_response(a, a, 0) >= limit // 2   # no bit to spare


def test_harris_ranks_max_corners_and_ties_go_to_raster_order():
    image = photo_crop("coins")
    every = cornerpipe.detect(image, 20, preset="opencv", harris=True)
    best = cornerpipe.detect(image, 20, preset="opencv", max_corners=25, rank="harris")
    threshold = np.sort(every.harris_exact)[-25]
    assert best.in_raster_order() == every[every.harris_exact >= threshold]
    assert best != cornerpipe.detect(image, 20, preset="opencv", max_corners=25, harris=True)
    # Three bright dots: the first and the last of equal exact response, the one between them
    # weaker (a dimmer dot); of the two best, the first in raster order wins.
    dots = np.full((24, 48), 40, dtype=np.uint8)
    dots[12, 30], dots[12, 10], dots[15, 20] = 200, 200, 120
    corners = cornerpipe.detect(dots, 20, preset="opencv", harris=True)
    assert (corners.x.tolist(), corners.y.tolist()) == ([10, 30, 20], [12, 12, 15])
    assert corners.harris_exact[0] == corners.harris_exact[1] > corners.harris_exact[2]
    first = cornerpipe.detect(dots, 20, preset="opencv", max_corners=1, rank="harris")
    assert (first.x.tolist(), first.y.tolist()) == ([10], [12])
    two = cornerpipe.detect(dots, 20, preset="opencv", max_corners=2, rank="harris")
    assert (two.x.tolist(), two.y.tolist()) == ([10, 30], [12, 12])


def test_outputs_carry_opencvs_float(tmp_path, capsys):
    image = photo_crop("astronaut")
    path = tmp_path / "astronaut.png"
    cv2.imwrite(str(path), image)
    best = cornerpipe.detect(image, 20, preset="opencv", max_corners=40, rank="harris")
    status, out, _ = run(capsys, "detect", path, "--preset", "opencv", "-t", 20, "--quiet",
                         "--rank", "harris", "--max-corners", 40, "--csv", tmp_path / "c.csv",
                         "--json", tmp_path / "c.json")
    assert status == 0
    for written in ("c.csv", "c.json"):
        [corners] = cornerpipe.read_corners(tmp_path / written).values()
        assert corners.harris.tobytes() == best.harris.tobytes()
        assert (corners.x.tolist(), corners.y.tolist()) == (best.x.tolist(), best.y.tolist())
    record = json.loads((tmp_path / "c.json").read_text())["images"][0]
    assert [point["harris"] for point in record["corners"]] == best.harris.tolist()
    assert (tmp_path / "c.csv").read_text().startswith("image,x,y,score,harris\n")
    keypoints = best.to_cv_keypoints()
    assert [keypoint.response for keypoint in keypoints] == best.harris.tolist()
    # Without --harris or --rank harris, the outputs stay as they were.
    run(capsys, "detect", path, "--quiet", "--csv", tmp_path / "plain.csv")
    assert (tmp_path / "plain.csv").read_text().startswith("image,x,y,score\n")
    assert cornerpipe.detect(image, 20).harris is None


def test_a_rank_it_does_not_know_is_named():
    image = photo_crop("moon")
    with pytest.raises(ParameterError, match=r"^rank must be one of score, harris, not 'sad'$"):
        cornerpipe.detect(image, 20, rank="sad")
    with pytest.raises(ParameterError, match=r"^rank 'harris' needs corners with their Harris"):
        cornerpipe.detect(image, 20).strongest(5, rank="harris")
