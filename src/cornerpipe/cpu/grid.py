"""The grid's selection on the CPU (:func:`cornerpipe.grid.select`, the golden form, states the
rule): one pass over the corners in raster order, as the gateware's selector makes it.

The corners of a row of cells come one after the other in raster order, so the pass needs a
table of the best ``per_cell`` of each cell of the current cell row only, kept sorted by
insertion (a newcomer goes behind every held corner of at least its response, so that of equal
responses the first in raster order stays ahead), and emits it when the cell row ends.
"""

import numpy as np
from numba import njit

__all__ = ["cpu_select"]


@njit(cache=True, nogil=True)
def _offer(best, held, cell, corner, response, per_cell):
    """Put ``corner`` into ``cell``'s sorted list if it ranks within the best ``per_cell``."""
    value = response[corner]
    slot = held[cell]
    if slot == per_cell:
        if value <= response[best[cell, slot - 1]]:
            return
        slot -= 1  # the last one leaves
    else:
        held[cell] += 1
    while slot > 0 and response[best[cell, slot - 1]] < value:
        best[cell, slot] = best[cell, slot - 1]
        slot -= 1
    best[cell, slot] = corner


@njit(cache=True, nogil=True)
def _row_end(ys, start, end_y):
    """The first index from ``start`` of a corner at or below row ``end_y``."""
    stop = start
    while stop < len(ys) and ys[stop] < end_y:
        stop += 1
    return stop


@njit(cache=True, nogil=True)
def _select(xs, ys, response, split, columns, rows, cell_width, cell_height, per_cell, least):
    """Indices into the joined corners (main ones below ``split``, fallback ones from it), each
    part in raster order; see :func:`cpu_select`."""
    order = np.empty(min(len(xs), columns * rows * per_cell), dtype=np.int64)
    emitted = 0
    best = np.empty((columns, per_cell), dtype=np.int64)
    held = np.zeros(columns, dtype=np.int64)
    found = np.zeros(columns, dtype=np.int64)
    main, fallback = 0, split
    for row in range(rows):
        end_y = (row + 1) * cell_height
        main_end = _row_end(ys[:split], main, end_y)
        fallback_end = split + _row_end(ys[split:], fallback - split, end_y)
        held[:] = 0
        found[:] = 0
        for corner in range(main, main_end):
            found[xs[corner] // cell_width] += 1
        for corner in range(main, main_end):
            cell = xs[corner] // cell_width
            if found[cell] >= least:
                _offer(best, held, cell, corner, response, per_cell)
        for corner in range(fallback, fallback_end):
            cell = xs[corner] // cell_width
            if found[cell] < least:
                _offer(best, held, cell, corner, response, per_cell)
        for cell in range(columns):
            for slot in range(held[cell]):
                order[emitted] = best[cell, slot]
                emitted += 1
        main, fallback = main_end, fallback_end
    return order[:emitted]


def cpu_select(main, fallback, grid):
    """What :func:`cornerpipe.grid.select` gives, from the numba pass."""
    parts = [main] if fallback is None else [main, fallback]
    xs = np.concatenate([part.x for part in parts]).astype(np.int64)
    ys = np.concatenate([part.y for part in parts]).astype(np.int64)
    # Scores and float32 responses are exact as float64: one compiled signature for every rank.
    response = np.concatenate([getattr(part, grid.rank) for part in parts]).astype(np.float64)
    columns, rows = grid.shape(main.width, main.height)
    return _select(xs, ys, response, len(main), columns, rows, grid.cell_width,
                   grid.cell_height, grid.per_cell, grid.least)
