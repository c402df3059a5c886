"""The Python side of issue 15: the batch engine, Corners as a sequence, max_corners,
read_corners and load_image."""

import threading

import cv2
import numpy as np
import pytest
from PIL import Image

import cornerpipe
from cornerpipe.batch import ordered_map
from pictures import picture
from support import run, save

# --- the batch engine --------------------------------------------------------------------------

def slow_square(value):
    threading.Event().wait(0.001 * (value % 3))   # finish out of order
    return value * value


@pytest.mark.parametrize("jobs", [1, 2, 4])
def test_ordered_map_keeps_the_input_order(jobs):
    assert list(ordered_map(slow_square, range(50), jobs=jobs)) == [v * v for v in range(50)]


def test_ordered_map_reads_only_a_window_ahead():
    read = []

    def arguments():
        for value in range(1000):
            read.append(value)
            yield value

    results = ordered_map(slow_square, arguments(), jobs=2, window=4)
    assert next(results) == 0
    assert len(read) <= 5
    results.close()
    assert len(read) <= 5


def test_ordered_map_passes_an_error_on_and_checks_its_arguments():
    def fail_at_three(value):
        if value == 3:
            raise RuntimeError("three")
        return value

    with pytest.raises(RuntimeError, match="three"):
        list(ordered_map(fail_at_three, range(10), jobs=2))
    with pytest.raises(ValueError, match="jobs must be a positive integer, not 0"):
        list(ordered_map(abs, [1], jobs=0))
    with pytest.raises(ValueError, match="window must be a positive integer, not 0"):
        list(ordered_map(abs, [1], jobs=2, window=0))


# --- Corners as a sequence ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def corners():
    return cornerpipe.detect(picture(80, 60, 3), 20)


def test_corners_iterate_index_and_slice(corners):
    assert len(corners) > 10
    listed = list(corners)
    assert listed[0] == cornerpipe.Corner(int(corners.x[0]), int(corners.y[0]),
                                          int(corners.score[0]))
    assert corners[0] == listed[0] and corners[-1] == listed[-1]
    assert listed[0].x == corners.x[0] and isinstance(listed[0].score, int)
    part = corners[2:5]
    assert isinstance(part, cornerpipe.Corners) and list(part) == listed[2:5]
    assert part.params == corners.params and part.width == corners.width
    assert len(corners[corners.score > np.median(corners.score)]) < len(corners)


def test_corners_to_numpy_and_opencv(corners):
    array = corners.to_numpy()
    assert array.shape == (len(corners), 3) and array.dtype == np.int32
    assert np.array_equal(array[:, 0], corners.x) and np.array_equal(array[:, 2], corners.score)
    assert corners[:0].to_numpy().shape == (0, 3)
    keypoints = corners.to_cv_keypoints()
    assert all(isinstance(k, cv2.KeyPoint) for k in keypoints)
    assert [(k.pt, k.response, k.size) for k in keypoints[:3]] == [
        ((float(c.x), float(c.y)), float(c.score), 7.0) for c in corners[:3]]


def test_max_corners_keeps_the_best_ties_in_raster_order_strongest_first():
    pixels = picture(80, 60, 3)
    every = cornerpipe.detect(pixels, 20, nms=0)
    scores = every.score
    tied = np.unique(scores, return_counts=True)
    value = next(v for v, n in zip(*tied) if n > 1)   # a score shared by several corners
    count = int(np.sum(scores > value)) + 1          # the cut falls inside the tie
    best = cornerpipe.detect(pixels, 20, nms=0, max_corners=count)
    chosen = set(zip(best.x.tolist(), best.y.tolist()))
    expected = {(x, y) for x, y, s in every if s > value}
    expected.add(next((x, y) for x, y, s in every if s == value))   # the first in raster order
    assert chosen == expected
    # Strongest first (issue 29), of equal scores the first in raster order first.
    assert list(best) == sorted(best, key=lambda c: (-c.score, c.y, c.x))
    raster = best.in_raster_order()
    assert list(zip(raster.y, raster.x)) == sorted(zip(best.y, best.x))
    assert cornerpipe.detect(pixels, 20, nms=0, max_corners=10**6).in_raster_order() == every
    for bad in (0, -1, True, 2.5):
        with pytest.raises(ValueError, match="max_corners must be a positive integer or None"):
            cornerpipe.detect(pixels, 20, max_corners=bad)


# --- read_corners and load_image ---------------------------------------------------------------

def test_read_corners_reads_back_json_jsonl_and_csv(tmp_path, capsys):
    paths = []
    for seed in range(3):
        paths.append(save(tmp_path / f"p{seed}.png", picture(50, 40, seed)))
    outputs = [tmp_path / "c.json", tmp_path / "c.jsonl", tmp_path / "c.csv"]
    status, _, _ = run(capsys, "detect", *paths, "-t", "20", "--json", outputs[0], "--jsonl",
                       outputs[1], "--csv", outputs[2], "-q")
    assert status == 0
    expected = {str(path): cornerpipe.detect(cornerpipe.load_image(path), 20) for path in paths}
    for output in outputs[:2]:
        assert cornerpipe.read_corners(output) == expected
    from_csv = cornerpipe.read_corners(outputs[2])
    assert list(from_csv) == list(expected)
    for name, corners in from_csv.items():
        assert corners.params is None and corners.width is None
        assert np.array_equal(corners.to_numpy(), expected[name].to_numpy())
    bad = tmp_path / "bad.json"
    bad.write_text('{"something": 1}')
    with pytest.raises(ValueError, match="not a cornerpipe corners file"):
        cornerpipe.read_corners(bad)


def test_load_image_is_the_command_lines_reader(tmp_path):
    colour = np.random.default_rng(1).integers(0, 256, (30, 40, 3)).astype(np.uint8)
    Image.fromarray(colour).save(tmp_path / "c.png")
    gray = cornerpipe.load_image(tmp_path / "c.png")
    assert gray.dtype == np.uint8 and np.array_equal(
        gray, np.asarray(Image.fromarray(colour).convert("L")))
    with pytest.raises(cornerpipe.ImageError, match="no such file"):
        cornerpipe.load_image(tmp_path / "missing.png")
    frames = [Image.fromarray(picture(20, 20, seed)) for seed in range(3)]
    frames[0].save(tmp_path / "m.tif", save_all=True, append_images=frames[1:])
    assert np.array_equal(cornerpipe.load_image(tmp_path / "m.tif", frame=2),
                          np.asarray(frames[2]))
    with pytest.raises(cornerpipe.ImageError, match="has no frame 5"):
        cornerpipe.load_image(tmp_path / "m.tif", frame=5)
