"""The public detection API: check the arguments, then run a backend."""

from . import grid as spread
from . import orb, spec
from .model import reference_features, reference_harris, reference_maps
from .results import RANKS

__all__ = ["detect", "corner_maps", "features", "orb_params", "BACKENDS", "DEFAULT_BACKEND"]

#: ``cpu`` is the numba kernel (:mod:`cornerpipe.cpu`), ``reference`` the numpy golden model
#: (:mod:`cornerpipe.model`); they give identical results.
BACKENDS = ("cpu", "reference")
DEFAULT_BACKEND = "cpu"
#: The corners of ORB features: the opencv preset's.
ORB_OPTIONS = spec.resolve_options(orb.PRESET)


def _cpu():
    from . import cpu  # numba takes a while to import: only when the cpu backend runs

    return cpu


def _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter, backend,
           mask):
    params = spec.resolve_params(threshold, preset, arc_length=arc_length, score=score,
                                 nms=nms, nms_ties=nms_ties, prefilter=prefilter)
    spec.check_image(image)
    spec.check_mask(mask, image.shape)   # before the detection, not after it
    if backend not in BACKENDS:
        raise spec.ParameterError("backend", f"must be one of {', '.join(BACKENDS)}, not "
                                             f"{backend!r}")
    return params


def corner_maps(image, threshold=spec.DEFAULT_THRESHOLD, *, preset=spec.DEFAULT_PRESET,
                arc_length=None, score=None, nms=None, nms_ties=None, prefilter=None,
                backend=DEFAULT_BACKEND, mask=None):
    """Per-pixel maps of a FAST detection: ``candidate`` (the corner flag before NMS),
    ``score`` and ``corner`` (after NMS).

    Takes the same arguments as :func:`detect` (a :class:`~cornerpipe.DetectorParams` too)
    and returns a :class:`CornerMaps`. A ``mask`` clears ``corner`` where it is zero, after
    NMS as in :func:`detect`; ``candidate`` and ``score`` stay the whole image's, the maps NMS
    worked on, so that ``corner_maps(..., mask=m).corners()`` is ``detect(..., mask=m)``.
    """
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter,
                    backend, mask)
    maps = _cpu().cpu_maps(image, params) if backend == "cpu" else reference_maps(image, params)
    return maps if mask is None else maps.within(mask)


def detect(image, threshold=spec.DEFAULT_THRESHOLD, *, preset=spec.DEFAULT_PRESET,
           arc_length=None, score=None, nms=None, nms_ties=None, prefilter=None,
           backend=DEFAULT_BACKEND, max_corners=None, mask=None, rank="score", harris=False,
           grid=None, per_cell=None, fallback_threshold=None, fallback_min=None):
    """Detect FAST corners in a grayscale image.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        At least 7 x 7 pixels.
    threshold : int or DetectorParams
        0..255, default 35 (``spec.DEFAULT_THRESHOLD``, the command line's). A circle pixel
        is bright if ``I_x > I_p + t`` and dark if ``I_x < I_p - t``.
        Or a :class:`~cornerpipe.DetectorParams` (``spec.resolve_params``), which holds every
        detection parameter, checked once when it was made: then give none of the five below
        nor ``preset``.
    preset : {"kraft2008", "opencv"}
        Supplies every parameter left as ``None``.
    arc_length : int, optional
        9..16 contiguous bright (or dark) circle pixels make a corner.
    score : {"sad", "max-threshold"}, optional
        Kraft 2008 eq. 1, or OpenCV's largest threshold at which p stays a corner.
    nms : {0, 3, 5}, optional
        Non-maximum suppression window; 0 turns it off.
    nms_ties : {"keep", "suppress"}, optional
        Whether a corner survives a neighbour of equal score.
    prefilter : {None, "gauss3", "gauss5"}, optional
        Smooth the image first, as ``cv2.GaussianBlur(image, (k, k), 0)`` (k = 3 or 5), bit
        for bit; then pixels within 3 + k // 2 of an edge are never corners (docs/spec.md).
    backend : {"cpu", "reference"}
        The implementation to run; both give identical results. ``cpu`` (the default) is
        compiled with numba and uses every core for large images; its first call in a
        process loads it from numba's disk cache, or compiles it once per machine
        (:func:`cornerpipe.cpu.warm_up`). ``reference`` is the numpy golden model.
    max_corners : int, optional
        Keep only this many corners, those ranked highest, and give them strongest first
        (of equal ones, the first in raster order comes first), as
        :meth:`Corners.strongest`; default all, in raster order. With a grid, of the grid's
        corners: every cell's best before the others, each part strongest first, and in that
        order.
    mask : (H, W) bool or uint8 ndarray, optional
        Corners only where it is non-zero, as OpenCV's ``detect(image, mask)``: applied after
        NMS (a corner outside the mask still suppresses its neighbours inside it), before
        the grid and ``max_corners``.
    rank : {"score", "harris"}
        What ``max_corners`` and the grid rank by: the score, or the Harris response (for
        ``max_corners`` its exact integer form, :func:`cornerpipe.harris.exact_response`; in
        a grid's cells the float response), which ``rank="harris"`` computes.
    harris : bool
        Give each corner its Harris response as OpenCV's ORB computes it
        (:mod:`cornerpipe.harris`): ``Corners.harris``, float32, and ``Corners.harris_exact``.
    grid : (int, int) or GridParams, optional
        Spread the corners over cells of this width and height in pixels (docs/spec.md,
        "Keypoints spread over a grid"): keep the best ``per_cell`` of each. Or a
        :class:`~cornerpipe.grid.GridParams` (``grid.resolve_grid``), then alone.
    per_cell : int, optional
        The most corners a cell keeps, 1 or more (default 1), those ranked highest; of equal
        ranks, the first in raster order.
    fallback_threshold : int, optional
        Below ``threshold``: in each cell where the detection at ``threshold`` found fewer than
        ``fallback_min`` corners, take those of a second detection at this threshold (its own
        scores and NMS) instead (ORB-SLAM's rule).
    fallback_min : int, optional
        1 or more (default 1, ORB-SLAM's: where the main threshold found none); only with
        ``fallback_threshold``.

    Returns
    -------
    Corners
        ``x``, ``y`` and ``score`` arrays in raster order (strongest first with
        ``max_corners``; :meth:`Corners.in_raster_order` puts them back; with a grid, cells in
        raster order and each cell's corners by rank), ``harris`` and ``harris_exact`` when
        asked for, and the parameters used. It is a sequence of ``Corner(x, y, score)`` too:
        ``len``, iteration, indexing, slicing, ``to_numpy()`` and ``to_cv_keypoints()``.

    Examples
    --------
    >>> import cornerpipe, numpy, skimage.data
    >>> image = skimage.data.camera()
    >>> corners = cornerpipe.detect(image, preset="opencv")   # threshold 35
    >>> corners.params.score, corners.params.threshold
    ('max-threshold', 35)
    >>> best = cornerpipe.detect(image, 35, preset="opencv", max_corners=10)
    >>> len(best), list(best.score) == sorted(best.score, reverse=True)
    (10, True)
    >>> top = numpy.zeros(image.shape, numpy.uint8)
    >>> top[:256] = 1                                          # only the upper half
    >>> int(cornerpipe.detect(image, mask=top).y.max()) < 256
    True
    >>> params = cornerpipe.spec.resolve_params(35, "opencv")   # checked once, for many calls
    >>> cornerpipe.detect(image, params) == corners
    True
    >>> ranked = cornerpipe.detect(image, params, max_corners=10, rank="harris")
    >>> len(ranked), ranked.harris.dtype
    (10, dtype('float32'))
    >>> spread = cornerpipe.detect(image, grid=(32, 32), per_cell=2, fallback_threshold=7)
    >>> len(spread) <= 16 * 16 * 2
    True
    """
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter,
                    backend, mask)
    if max_corners is not None:
        spec.check_integer("max_corners", max_corners, least=1,
                           expected="a positive integer or None")
    if rank not in RANKS:
        raise spec.ParameterError("rank", f"must be one of {', '.join(RANKS)}, not {rank!r}")
    # A grid given as cells ranks by ``rank``; a GridParams holds its own.
    grid_rank = rank if isinstance(grid, tuple | list) and rank != "score" else None
    grid = spread.resolve_grid(grid, threshold=params.threshold, per_cell=per_cell,
                               fallback_threshold=fallback_threshold, fallback_min=fallback_min,
                               rank=grid_rank)
    harris = harris or rank == "harris" or (grid is not None and grid.rank == "harris")
    corners = _corners(image, params, backend, mask, harris)
    if grid is None:
        return corners if max_corners is None else corners.strongest(max_corners, rank)
    corners = _spread(image, params, backend, mask, harris, grid, corners)
    return corners if max_corners is None else spread.strongest(corners, grid, max_corners)


def _corners(image, params, backend, mask, harris):
    if backend == "cpu":
        corners = _cpu().cpu_corners(image, params)
    else:
        corners = reference_maps(image, params).corners()
    if mask is not None:
        corners = corners.within(mask)
    if harris:
        add_harris = _cpu().cpu_harris if backend == "cpu" else reference_harris
        corners = add_harris(image, corners)
    return corners


def _spread(image, params, backend, mask, harris, grid, main):
    """The grid's corners of ``main``, with a fallback detection only if a cell needs one."""
    fallback = None
    if spread.needs_fallback(main, grid):
        fallback = _corners(image, spec.resolve_params(grid.fallback_threshold, params.options),
                            backend, mask, harris)
    select = _cpu().cpu_select if backend == "cpu" else spread.select
    return spread.gather(main, fallback, select(main, fallback, grid))


def orb_params(threshold, edge, nfeatures=None):
    """The checked (DetectorParams, edge, nfeatures) of ORB features (see :func:`features`)."""
    # A DetectorParams comes alone, without a preset.
    given = isinstance(threshold, spec.DetectorParams)
    params = spec.resolve_params(threshold, spec.DEFAULT_PRESET if given else orb.PRESET)
    if params.options.describe(preset=False) != ORB_OPTIONS.describe(preset=False):
        raise spec.ParameterError("preset", f"must be {orb.PRESET} for ORB features (OpenCV's "
                                            f"FAST), not {params.options.describe()}")
    return params, orb.check_edge(edge), orb.check_nfeatures(nfeatures)


def features(image, threshold=orb.DEFAULT_THRESHOLD, *, edge=orb.DEFAULT_EDGE, nfeatures=None,
             backend=DEFAULT_BACKEND):
    """ORB features at one level: oriented FAST corners with 256-bit descriptors, those of
    ``cv2.ORB_create(nfeatures, nlevels=1, fastThreshold=threshold, edgeThreshold=edge)``
    (docs/spec.md, :mod:`cornerpipe.orb`).

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        At least 7 x 7 pixels.
    threshold : int or DetectorParams
        The FAST threshold t, 0..255 (default 20, ORB's); the corners are the ``opencv``
        preset's. Or a :class:`~cornerpipe.DetectorParams` of that preset.
    edge : int
        ORB's ``edgeThreshold`` (default 31): only corners with ``edge <= x < W - edge`` and
        ``edge <= y < H - edge`` are kept.
    nfeatures : int, optional
        ORB's ``nfeatures`` N: keep the 2N corners of highest FAST score, then of those the N
        of highest Harris response (ties at the cut all stay, as in OpenCV); default every
        corner (OpenCV's own default is 500).
    backend : {"cpu", "reference"}
        As for :func:`detect`; both give identical features.

    Returns
    -------
    Corners
        In raster order, with ``harris`` (ORB's response), ``angle`` (float32 degrees, the
        centre of the keypoint's orientation bin, as ``cv2.KeyPoint.angle``) and
        ``descriptors`` ((N, 32) uint8);
        ``to_cv_keypoints()`` gives OpenCV's keypoints (size 31, octave 0) for
        ``cv2.ORB.compute``.

    Examples
    --------
    >>> import cornerpipe, skimage.data
    >>> found = cornerpipe.features(skimage.data.camera())
    >>> found.descriptors.shape == (len(found), 32), found.params.describe()
    (True, 'preset opencv, t=20, n=9, score max-threshold, nms 3x3 suppress ties')
    """
    params, edge, nfeatures = orb_params(threshold, edge, nfeatures)
    _check(image, params, spec.DEFAULT_PRESET, None, None, None, None, None, backend, None)
    if backend == "cpu":
        return _cpu().cpu_features(image, params, edge, nfeatures)
    return reference_features(image, params, edge, nfeatures)
