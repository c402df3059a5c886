"""Keypoints spread over the picture: the best K corners of each cell of a grid, with ORB-SLAM's
fallback threshold for cells the main threshold leaves short. docs/spec.md ("Keypoints spread
over a grid") states the rule; this module is it, once: the parameters and their checks
(:class:`GridParams`, :func:`resolve_grid`), the cell of a corner, and the golden selection in
numpy (:func:`select`), which the numba path (:mod:`cornerpipe.cpu.grid`) is tested against.

The selection works on corner lists, after each detection's own NMS: the main detection's
corners, and the fallback detection's (the same segment test at the lower threshold on the same
window, with its own scores and its own NMS over the whole picture), never a mix within one cell.
"""

from dataclasses import dataclass, fields, replace

import numpy as np

from .results import Corners
from .spec import ParameterError, check_integer

__all__ = ["GridParams", "RANKS", "resolve_grid", "cell_index", "needs_fallback", "select",
           "gather", "strongest"]

#: The responses a grid ranks by: the name of a :class:`~cornerpipe.Corners` array of one
#: value per corner, higher is better: the score, or the Harris response (the float32 one,
#: OpenCV's, exact as the float64 the selection compares).
RANKS = ("score", "harris")


@dataclass(frozen=True)
class GridParams:
    """A checked grid: cells of ``cell_width`` x ``cell_height`` pixels from the top-left corner
    (the last of a row or column smaller where the size does not divide the picture), at most
    ``per_cell`` corners kept in each, ranked by the Corners array ``rank``; and, when
    ``fallback_threshold`` is set, the fallback detection's corners in each cell where the main
    detection found fewer than ``fallback_min``."""
    cell_width: int
    cell_height: int
    per_cell: int = 1
    fallback_threshold: int | None = None
    fallback_min: int | None = None
    rank: str = "score"

    @property
    def least(self):
        """The fewest main corners with which a cell keeps them: ``fallback_min`` with a
        fallback, else 0 (every cell keeps them)."""
        return 0 if self.fallback_threshold is None else self.fallback_min

    def shape(self, width, height):
        """(columns, rows) of cells on a ``width`` x ``height`` picture."""
        return -(-width // self.cell_width), -(-height // self.cell_height)

    def describe(self):
        """In words, as the command line's summaries give it: "grid 32x32, 2 per cell by score,
        fallback t=7 in cells with fewer than 1"."""
        words = (f"grid {self.cell_width}x{self.cell_height}, {self.per_cell} per cell by "
                 f"{self.rank}")
        if self.fallback_threshold is not None:
            words += (f", fallback t={self.fallback_threshold} in cells with fewer than "
                      f"{self.fallback_min}")
        return words


def resolve_grid(grid, *, threshold, per_cell=None, fallback_threshold=None, fallback_min=None,
                 rank=None):
    """The :class:`GridParams` of the arguments, checked, or None for no grid (``grid`` None and
    nothing else given).

    ``grid`` is a (cell width, cell height) pair of positive integers, or a GridParams (then
    nothing else comes with it); ``threshold`` is the main detection's, which
    ``fallback_threshold`` must be below. ``per_cell`` defaults to 1, ``fallback_min`` to 1
    (ORB-SLAM's rule: the fallback where the main threshold found nothing), ``rank`` to
    ``"score"``.
    """
    others = {"per_cell": per_cell, "fallback_threshold": fallback_threshold,
              "fallback_min": fallback_min, "rank": rank}
    given = [name for name, value in others.items() if value is not None]
    if isinstance(grid, GridParams):
        if given:
            raise TypeError(f"a GridParams comes with every grid parameter set: give it alone, "
                            f"not with {given[0]}")
        _check_fallback_threshold(grid.fallback_threshold, threshold)
        return grid
    if grid is None:
        if given:
            raise ParameterError(given[0], "needs a {grid}", mentions=("grid",))
        return None
    if (not isinstance(grid, (tuple, list)) or len(grid) != 2
            or not all(_positive(size) for size in grid)):
        raise ParameterError("grid", f"must be a (cell width, cell height) pair of positive "
                                     f"integers, not {grid!r}")
    per_cell = check_integer("per_cell", 1 if per_cell is None else per_cell, least=1)
    if fallback_threshold is None:
        if fallback_min is not None:
            raise ParameterError("fallback_min", "needs a {fallback_threshold}",
                                 mentions=("fallback_threshold",))
    else:
        _check_fallback_threshold(fallback_threshold, threshold)
        fallback_min = check_integer("fallback_min",
                                     1 if fallback_min is None else fallback_min, least=1)
    rank = "score" if rank is None else rank
    if rank not in RANKS:
        raise ParameterError("rank", f"must be one of {', '.join(RANKS)}, not {rank!r}")
    return GridParams(int(grid[0]), int(grid[1]), per_cell, fallback_threshold, fallback_min,
                      rank)


def _positive(value):
    """Whether ``value`` is a positive integer by check_integer's rule (no bools, no floats)."""
    try:
        check_integer("grid", value, least=1)
    except ParameterError:
        return False
    return True


def _check_fallback_threshold(value, threshold):
    if value is None:
        return
    check_integer("fallback_threshold", value, least=0, most=255)
    if value >= threshold:
        raise ParameterError("fallback_threshold", f"must be below {{threshold}} ({threshold}), "
                                                   f"not {value!r}", mentions=("threshold",))


def cell_index(corners, grid):
    """The cell of each corner, numbered in raster order of cells."""
    columns, _ = grid.shape(corners.width, corners.height)
    return ((corners.y // grid.cell_height).astype(np.int64) * columns
            + corners.x // grid.cell_width)


def _found(main, grid):
    """How many corners of ``main`` each cell holds."""
    columns, rows = grid.shape(main.width, main.height)
    return np.bincount(cell_index(main, grid), minlength=columns * rows)


def needs_fallback(main, grid):
    """Whether some cell takes the fallback detection's corners: a grid with a fallback, and a
    cell where ``main`` found fewer than ``fallback_min``."""
    return grid.fallback_threshold is not None and bool(
        (_found(main, grid) < grid.least).any())


def select(main, fallback, grid):
    """The golden selection: indices into ``main`` followed by ``fallback`` (its index i is
    ``len(main) + i``) of the corners the grid keeps, in raster order of cells and by rank within
    each (higher response first; of equal responses, the first in raster order).

    ``main`` and ``fallback`` are the two detections' corners in raster order (``fallback`` None
    when :func:`needs_fallback` is False). A cell takes ``main``'s corners when it holds at least
    ``fallback_min`` of them, else ``fallback``'s."""
    found = _found(main, grid)
    main_cell = cell_index(main, grid)
    main_kept = np.flatnonzero(found[main_cell] >= grid.least)
    index, cell, response = [main_kept], [main_cell[main_kept]], [getattr(main, grid.rank)]
    if fallback is not None:
        fallback_cell = cell_index(fallback, grid)
        fallback_kept = np.flatnonzero(found[fallback_cell] < grid.least)
        index.append(len(main) + fallback_kept)
        cell.append(fallback_cell[fallback_kept])
        response.append(getattr(fallback, grid.rank))
    index, cell = np.concatenate(index), np.concatenate(cell)
    response = np.concatenate(response)[index]
    # A cell's corners all come from one detection, in raster order: the index breaks ties.
    order = np.lexsort((index, -response.astype(np.float64), cell))
    sorted_cell = cell[order]
    rank = np.arange(len(order)) - np.searchsorted(sorted_cell, sorted_cell)
    return index[order][rank < grid.per_cell]


def gather(main, fallback, order):
    """The :class:`Corners` that ``order`` (from :func:`select`) picks out of ``main`` followed
    by ``fallback``, with ``main``'s size and parameters: every per-corner array is taken, so a
    response added to Corners comes along."""
    if fallback is None:
        return main[order]
    arrays = {field.name: np.concatenate([getattr(main, field.name),
                                          getattr(fallback, field.name)])[order]
              for field in fields(Corners) if isinstance(getattr(main, field.name), np.ndarray)}
    return replace(main, **arrays)


def strongest(corners, grid, count):
    """The per-frame cap after the grid: the ``count`` best of the grid's ``corners`` (as
    :func:`gather` gives them), best first, as :meth:`Corners.strongest` gives a detection's:
    every cell's best before the others, and within each part the highest response first,
    then the first in the grid's order. (The others by response rather than by their rank in
    their cell: a cell's second is not worth more than another cell's stronger third, and the
    strongest corners are the ones found again in the next picture, docs/quality.md.)"""
    check_integer("max_corners", count, least=1, expected="a positive integer or None")
    cell = cell_index(corners, grid)
    position = np.arange(len(cell))
    first = np.maximum.accumulate(np.where(np.r_[True, cell[1:] != cell[:-1]], position, 0))
    response = getattr(corners, grid.rank).astype(np.float64)
    return corners[np.lexsort((position, -response, position > first))[:count]]
