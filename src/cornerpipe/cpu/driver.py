"""The CPU path's Python side: how many threads and bands an image gets, the room for its
corners, and the public functions around the kernel (:mod:`cornerpipe.cpu.kernel`).

The tunables below are read at every call, from this module: set them here
(``cornerpipe.cpu.driver.THREADS = 1``), not on :mod:`cornerpipe.cpu`, which only re-exports
their values.
"""

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np

from .. import spec
from ..results import CornerMaps, Corners
from .harris import harris_sums, sums_kernel
from .kernel import BLOCK, RADIUS, SCORE_KINDS, WINDOW, detect_bands, overflowed, unpack
from .prefilter import filtered, prefilter_kernel

__all__ = ["cpu_corners", "cpu_maps", "warm_up", "compiled_before", "cache_state", "THREADS",
           "PARALLEL_MIN_PIXELS", "BANDS_PER_THREAD", "MIN_BAND_ROWS", "OUTPUT_SHARE"]

#: Threads a large image runs on: numba's NUMBA_NUM_THREADS (by default, the CPUs).
THREADS = numba.config.NUMBA_NUM_THREADS
#: Images with fewer pixels than this run on the calling thread alone: a helper thread takes
#: tens of microseconds to start (milliseconds on a busy machine), about what a whole
#: 512 x 512 frame needs.
PARALLEL_MIN_PIXELS = 1 << 20
#: On more threads, an image is cut into this many bands per thread (of at least
#: MIN_BAND_ROWS rows), which each thread claims one by one: a thread that starts late, or
#: is slowed down by other work on the machine, just takes fewer.
BANDS_PER_THREAD = 4
MIN_BAND_ROWS = 32
#: The output array first has room for a corner at every OUTPUT_SHARE-th pixel.
OUTPUT_SHARE = 4

#: The compiled functions, which warm_up loads or compiles.
_KERNELS = (detect_bands, overflowed, unpack, sums_kernel, prefilter_kernel)

_helpers = None
_helpers_lock = threading.Lock()


def _forget_helpers():
    global _helpers
    _helpers = None  # a forked child has none of its parent's threads


os.register_at_fork(after_in_child=_forget_helpers)


def _helper_pool(threads):
    global _helpers
    with _helpers_lock:
        if _helpers is None:
            _helpers = ThreadPoolExecutor(max_workers=threads - 1,
                                          thread_name_prefix="cornerpipe-cpu")
        return _helpers


def _run(image, params, all_candidates):
    height, width = image.shape
    xlim = width - 2 * RADIUS
    if width < BLOCK + 2 * RADIUS:
        # Narrower than a block: pad on the right. The padding's pixels are never corners, and
        # the image's own pixels never look at them.
        padded = np.zeros((height, BLOCK + 2 * RADIUS), dtype=np.uint8)
        padded[:, :width] = image
        image, width = padded, BLOCK + 2 * RADIUS
    threads = THREADS
    n_bands = 1
    if threads > 1 and height * width >= PARALLEL_MIN_PIXELS:
        n_bands = max(1, min(BANDS_PER_THREAD * threads, (height - 2 * RADIUS) // MIN_BAND_ROWS))
    # Read-only, whatever the caller's array is: one compiled signature for all.
    flat = np.ascontiguousarray(image).reshape(-1).view()
    flat.flags.writeable = False
    options = params.options
    args = (flat, height, width, xlim, params.threshold, options.arc_length,
            SCORE_KINDS[options.score], options.nms, options.nms_ties == "keep", all_candidates,
            n_bands)
    # Room for a corner at every OUTPUT_SHARE-th pixel (real images have far fewer), or at
    # every pixel if that was not enough.
    share = OUTPUT_SHARE
    counts, out = _detect_on_threads(args, height, width, n_bands, share, threads)
    if overflowed(height, width, n_bands, share, counts):
        share = 1
        counts, out = _detect_on_threads(args, height, width, n_bands, share, threads)
    return unpack(height, width, n_bands, share, counts, out)


def _detect_on_threads(args, height, width, n_bands, share, threads):
    """Run detect_bands(*args, share, counts, out) on this thread and, for more than one
    band, on helper threads; returns counts and out."""
    counts = np.zeros(1 + n_bands, dtype=np.int64)
    out = np.empty((height - 2 * RADIUS) * (width - 2 * RADIUS) // share, dtype=np.int64)
    args = args + (share, counts, out)
    helpers = []
    if n_bands > 1:
        pool = _helper_pool(threads)
        helpers = [pool.submit(detect_bands, *args) for _ in range(min(threads, n_bands) - 1)]
    detect_bands(*args)
    # Bands are claimed one at a time, so once this thread finds none left only the helpers
    # that did start can still be busy; the others never run.
    for helper in helpers:
        if not helper.cancel():
            helper.result()
    return counts, out


def _run_seen(image, params, all_candidates):
    """``_run`` on the picture the segment test sees, with its candidates placed in
    ``image``: through a prefilter, that picture starts r pixels in and is 2 r smaller, and
    one under WINDOW x WINDOW pixels has no corners."""
    edge = spec.prefilter_radius(params.prefilter)
    if edge == 0:
        return _run(image, params, all_candidates)
    seen = filtered(image, params.prefilter)
    if min(seen.shape) < WINDOW:
        nothing = np.zeros(0, dtype=np.int32)
        return nothing, nothing, nothing, np.zeros(0, dtype=bool)
    xs, ys, scores, corner_flags = _run(seen, params, all_candidates)
    return xs + edge, ys + edge, scores, corner_flags


def cpu_corners(image, params):
    """Corners after NMS of a checked ``image``, as :class:`Corners`."""
    height, width = image.shape
    xs, ys, scores, _ = _run_seen(image, params, False)
    return Corners(x=xs, y=ys, score=scores, width=width, height=height, params=params)


def cpu_maps(image, params):
    """Per-pixel candidate flag (the segment test), score and corner flag (after NMS) of a
    checked ``image``, exactly as :func:`cornerpipe.model.reference_maps` gives them."""
    xs, ys, scores, corner_flags = _run_seen(image, params, True)
    candidate = np.zeros(image.shape, dtype=bool)
    score = np.zeros(image.shape, dtype=np.int32)
    corner = np.zeros(image.shape, dtype=bool)
    candidate[ys, xs] = True
    score[ys, xs] = scores
    corner[ys[corner_flags], xs[corner_flags]] = True
    return CornerMaps(candidate=candidate, score=score, corner=corner, params=params)


def warm_up():
    """Compile the kernels, or load them from numba's disk cache; returns the seconds taken.

    The first detection in a process pays this anyway; calling it first keeps it out of a
    measurement. Compiling happens once per machine (and again when any source of the kernels
    changes, :mod:`cornerpipe.cpu.cache`): numba keeps the result in the ``__pycache__``
    beside them, or under the user's cache directory when that is not writable
    (``NUMBA_CACHE_DIR`` chooses another place).
    """
    begin = time.perf_counter()
    cpu_corners(np.zeros((WINDOW, WINDOW), dtype=np.uint8), spec.resolve_params(0))
    filtered(np.zeros((WINDOW, WINDOW), dtype=np.uint8), next(iter(spec.PREFILTERS)))
    harris_sums(np.zeros((WINDOW, WINDOW), dtype=np.uint8), (), ())
    return time.perf_counter() - begin


def compiled_before():
    """Whether numba's disk cache holds the kernels for their current source, so that warming
    up loads them instead of compiling (None when numba's cache cannot be asked)."""
    try:
        return all(bool(kernel._cache._cache_file._load_index())
                   for kernel in _KERNELS)
    except (AttributeError, OSError, EOFError):  # not numba's usual cache layout
        return None


def cache_state():
    """Where numba keeps the compiled kernels, and whether this process loaded them from there
    (False when it compiled them, or has not run them yet)."""
    loaded = all(k.stats.cache_hits and not k.stats.cache_misses for k in _KERNELS)
    return detect_bands.stats.cache_path, loaded
