"""Keypoints spread over a grid (docs/spec.md, "Keypoints spread over a grid"): the golden
selection and the numba one against a plain per-cell oracle over the golden model's corner maps,
for cells that do and do not divide the picture, one and several per cell, with and without the
fallback threshold; the parameters' checks; the command line."""

from dataclasses import replace

import numpy as np
import pytest

import cornerpipe
from cornerpipe import grid as spread
from cornerpipe.cpu import cpu_select
from cornerpipe.spec import ParameterError
from pictures import picture
from real_images import gray_image, photo_crop
from support import ERROR, only_error, run, save


def naive_grid(image, threshold, cell, per_cell, fallback=None, fallback_min=1, **options):
    """The rule read plainly: each cell in raster order takes the main detection's corners, or
    the fallback detection's where the main one found fewer than ``fallback_min``, sorts them by
    score (higher first) then raster order, and keeps the first ``per_cell``."""
    main = cornerpipe.corner_maps(image, threshold, backend="reference", **options)
    low = None if fallback is None else cornerpipe.corner_maps(image, fallback,
                                                               backend="reference", **options)
    height, width = image.shape
    cell_width, cell_height = cell

    def corners_in_cell(maps, top, left):
        return [(int(maps.score[y, x]), y, x)
                for y in range(top, min(top + cell_height, height))
                for x in range(left, min(left + cell_width, width)) if maps.corner[y, x]]

    kept = []
    for top in range(0, height, cell_height):
        for left in range(0, width, cell_width):
            pool = corners_in_cell(main, top, left)
            if low is not None and len(pool) < fallback_min:
                pool = corners_in_cell(low, top, left)
            pool.sort(key=lambda corner: (-corner[0], corner[1], corner[2]))
            kept += [[x, y, score] for score, y, x in pool[:per_cell]]
    return kept


# (width, height, seed, kind), threshold, cell, per_cell, fallback threshold, fallback_min
CASES = [
    ((64, 48, 1, "squares"), 40, (16, 16), 1, None, None),
    ((64, 48, 2, "squares"), 40, (13, 7), 2, None, None),     # cells that do not divide it
    ((61, 45, 3, "blocks"), 30, (8, 8), 3, 10, None),
    ((61, 45, 4, "squares"), 60, (13, 7), 1, 15, 1),
    ((64, 48, 5, "squares"), 50, (10, 12), 4, 20, 3),        # fallback where fewer than 3
    ((48, 40, 14, "grid"), 20, (9, 5), 2, 5, 2),              # many equal scores
    ((40, 30, 7, "noise"), 80, (1, 1), 1, 40, None),         # a cell per pixel
    ((40, 30, 8, "squares"), 40, (100, 7), 5, 10, 6),        # cells wider than the picture
]


@pytest.mark.parametrize("preset", ["kraft2008", "opencv"])
@pytest.mark.parametrize("size, threshold, cell, per_cell, fallback, fallback_min", CASES)
def test_model_and_cpu_equal_the_oracle(size, threshold, cell, per_cell, fallback, fallback_min,
                                        preset):
    image = picture(*size)
    expected = naive_grid(image, threshold, cell, per_cell, fallback,
                          1 if fallback_min is None else fallback_min, preset=preset)
    assert expected  # a case with no corner at all would test nothing
    for backend in ("reference", "cpu"):
        corners = cornerpipe.detect(image, threshold, preset=preset, backend=backend, grid=cell,
                                    per_cell=per_cell, fallback_threshold=fallback,
                                    fallback_min=fallback_min)
        assert corners.to_numpy().tolist() == expected, backend
        assert corners.params.threshold == threshold


def test_a_mask_applies_to_both_detections_before_the_grid():
    image = picture(64, 48, 5)
    mask = np.zeros(image.shape, dtype=bool)
    mask[5:40, 9:50] = True
    expected = naive_grid(image, 100, (10, 12), 2, 20, mask=mask)
    assert expected != naive_grid(image, 100, (10, 12), 2, 20)
    for backend in ("reference", "cpu"):
        corners = cornerpipe.detect(image, 100, backend=backend, grid=(10, 12), per_cell=2,
                                    fallback_threshold=20, mask=mask)
        assert corners.to_numpy().tolist() == expected, backend


def test_the_fallback_changes_the_short_cells_only():
    image = picture(64, 48, 5)
    plain = naive_grid(image, 100, (10, 12), 2)
    with_fallback = naive_grid(image, 100, (10, 12), 2, fallback=20)
    assert with_fallback != plain
    assert {tuple(corner[:2]) for corner in plain} < {tuple(corner[:2])
                                                      for corner in with_fallback}


def _corner_list(rng, count, width, height, scores):
    """``count`` distinct corners in raster order with scores drawn from ``scores``."""
    flat = np.sort(rng.choice(width * height, size=count, replace=False))
    return cornerpipe.Corners(x=(flat % width).astype(np.int32),
                              y=(flat // width).astype(np.int32),
                              score=rng.choice(scores, size=count).astype(np.int32),
                              width=width, height=height, params=None)


@pytest.mark.parametrize("seed", range(6))
def test_the_numba_selection_equals_the_golden_one(seed):
    rng = np.random.default_rng(seed)
    width, height = rng.integers(7, 90, 2)
    main = _corner_list(rng, int(rng.integers(0, width * height // 3)), width, height, [3, 5, 7])
    low = _corner_list(rng, int(rng.integers(0, width * height // 2)), width, height, range(40))
    grid = spread.resolve_grid(tuple(rng.integers(1, 30, 2)), threshold=20,
                               per_cell=int(rng.integers(1, 6)), fallback_threshold=7,
                               fallback_min=int(rng.integers(1, 5)))
    for fallback in (None, low):
        expected = spread.select(main, fallback, grid)
        assert cpu_select(main, fallback, grid).tolist() == expected.tolist()
    # A response of floats (Harris's, to come) ranks the same way.
    main, low = (replace(part, score=part.score * np.float32(0.25)) for part in (main, low))
    assert cpu_select(main, low, grid).tolist() == spread.select(main, low, grid).tolist()


@pytest.mark.parametrize("count", [1, 9, 20, 1000])
def test_max_corners_keeps_every_cells_best_first(count):
    """Every cell's best, then the strongest of the rest, whatever their rank in their cell."""
    image = picture(64, 48, 2)
    options = dict(grid=(13, 7), per_cell=3, fallback_threshold=10)
    spread_out = naive_grid(image, 40, (13, 7), 3, 10)
    assert len(spread_out) > 20
    ranked, previous_cell, rank = [], None, 0
    for position, (x, y, score) in enumerate(spread_out):
        cell = (y // 7, x // 13)
        rank = rank + 1 if cell == previous_cell else 0
        previous_cell = cell
        ranked.append((rank > 0, -score, position))
    kept = [position for _, _, position in sorted(ranked)[:count]]
    for backend in ("reference", "cpu"):
        capped = cornerpipe.detect(image, 40, backend=backend, max_corners=count, **options)
        assert capped.to_numpy().tolist() == [spread_out[position] for position in kept]


def test_grid_params_come_alone():
    image = picture(64, 48, 2)
    grid = spread.resolve_grid((13, 7), threshold=40, per_cell=2, fallback_threshold=10)
    assert grid.describe() == "grid 13x7, 2 per cell by score, fallback t=10 in cells with " \
                              "fewer than 1"
    assert cornerpipe.detect(image, 40, grid=grid) == cornerpipe.detect(
        image, 40, grid=(13, 7), per_cell=2, fallback_threshold=10)
    with pytest.raises(TypeError, match="give it alone, not with per_cell"):
        cornerpipe.detect(image, 40, grid=grid, per_cell=2)
    with pytest.raises(ParameterError,
                       match=r"^fallback_threshold must be below threshold \(5\), not 10$"):
        cornerpipe.detect(image, 5, grid=grid)


BAD = [
    (dict(grid=32), "grid must be a (cell width, cell height) pair of positive integers, not 32"),
    (dict(grid=(0, 32)),
     "grid must be a (cell width, cell height) pair of positive integers, not (0, 32)"),
    (dict(grid=(8, 8, 8)),
     "grid must be a (cell width, cell height) pair of positive integers, not (8, 8, 8)"),
    (dict(grid=(8.0, 8)),
     "grid must be a (cell width, cell height) pair of positive integers, not (8.0, 8)"),
    (dict(grid=(8, 8), per_cell=0), "per_cell must be a positive integer, not 0"),
    (dict(grid=(8, 8), per_cell=True), "per_cell must be a positive integer, not True"),
    (dict(per_cell=2), "per_cell needs a grid"),
    (dict(fallback_threshold=7), "fallback_threshold needs a grid"),
    (dict(grid=(8, 8), fallback_min=2), "fallback_min needs a fallback_threshold"),
    (dict(grid=(8, 8), fallback_threshold=35),
     "fallback_threshold must be below threshold (35), not 35"),
    (dict(grid=(8, 8), fallback_threshold=-1),
     "fallback_threshold must be an integer in 0..255, not -1"),
    (dict(grid=(8, 8), fallback_threshold="7"),
     "fallback_threshold must be an integer in 0..255, not '7'"),
    (dict(grid=(8, 8), fallback_threshold=7, fallback_min=0),
     "fallback_min must be a positive integer, not 0"),
]


@pytest.mark.parametrize("options, message", BAD)
def test_bad_grid_parameters(options, message):
    with pytest.raises(ParameterError) as caught:
        cornerpipe.detect(np.zeros((8, 8), dtype=np.uint8), 35, **options)
    assert str(caught.value) == message
    assert message.startswith(f"{caught.value.parameter} ")


def test_rank_names_a_response():
    with pytest.raises(ParameterError, match=r"^rank must be one of score, harris, not 'sobel'$"):
        spread.resolve_grid((8, 8), threshold=35, rank="sobel")


@pytest.mark.parametrize("backend", ["cpu", "reference"])
def test_a_grid_ranked_by_harris_keeps_each_cells_highest_response(backend):
    image = photo_crop("camera")
    every = cornerpipe.detect(image, 20, preset="opencv", harris=True, backend=backend)
    kept = cornerpipe.detect(image, 20, preset="opencv", grid=(16, 16), rank="harris",
                             backend=backend)
    best = {}
    for x, y, harris in zip(every.x.tolist(), every.y.tolist(), every.harris.tolist()):
        cell = (y // 16, x // 16)
        if cell not in best or harris > best[cell][0]:   # raster order: the first of ties
            best[cell] = (harris, x, y)
    assert [(x, y) for _, x, y in (best[cell] for cell in sorted(best))] == \
        list(zip(kept.x.tolist(), kept.y.tolist()))
    assert len(kept) > 20


def test_the_command_line_writes_the_grid(capsys, tmp_path):
    image = picture(64, 48, 3, "blocks")
    path = save(tmp_path / "blocks.png", image)
    status, out, err = run(capsys, "detect", path, "-t", 30, "--grid", "8x8", "--per-cell", 3,
                           "--fallback-threshold", 10, "--fallback-min", 2, "--csv", "-",
                           "--quiet")
    assert (status, err) == (0, [])
    expected = cornerpipe.detect(image, 30, grid=(8, 8), per_cell=3, fallback_threshold=10,
                                 fallback_min=2)
    rows = [line.split(",") for line in out.splitlines()[1:]]
    assert [[int(value) for value in row[1:]] for row in rows] == expected.to_numpy().tolist()
    status, out, _ = run(capsys, "detect", path, "-t", 30, "--grid", "8x8")
    assert status == 0 and "t=30, n=9, score sad, nms 5x5 keep ties, grid 8x8, 1 per cell by " \
                           "score: " in out


@pytest.mark.parametrize("argv, message", [
    (["--grid", "32"], "argument --grid: expected WIDTHxHEIGHT in pixels such as 32x32, not "
                       "'32'"),
    (["--grid", "0x32"],
     "--grid must be a (cell width, cell height) pair of positive integers, not (0, 32)"),
    (["--per-cell", "2"], "--per-cell needs a --grid"),
    (["--grid", "32x32", "-t", "20", "--fallback-threshold", "20"],
     "--fallback-threshold must be below -t (20), not 20"),
    (["--grid", "32x32", "--fallback-min", "2"], "--fallback-min needs a --fallback-threshold"),
])
def test_command_line_errors(capsys, argv, message):
    status, _, err = run(capsys, "detect", *argv)
    assert status == 2 and only_error(err) == message and err[0].startswith(ERROR)


def test_the_grid_covers_more_cells_than_the_strongest():
    """The issue's case on a real photo: at N = 500 and 32 x 32 cells, the grid's corners hold
    at least 1.8 times as many cells as the 500 strongest."""
    image = gray_image("astronaut")
    grid = spread.resolve_grid((32, 32), threshold=20, per_cell=4, fallback_threshold=7)

    def covered(corners):
        return len(np.unique(spread.cell_index(corners, grid)))

    strongest = cornerpipe.detect(image, 20, preset="opencv", max_corners=500)
    spread_out = cornerpipe.detect(image, 20, preset="opencv", grid=grid, max_corners=500)
    assert len(strongest) == len(spread_out) == 500
    assert covered(spread_out) >= 1.8 * covered(strongest)
