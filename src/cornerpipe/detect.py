"""The public detection API: check the arguments, then run a backend."""

from . import orb, spec
from .model import reference_features, reference_maps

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


def _check(image, threshold, preset, arc_length, score, nms, nms_ties, backend):
    params = spec.resolve_params(threshold, preset, arc_length=arc_length, score=score,
                                 nms=nms, nms_ties=nms_ties)
    spec.check_image(image)
    if backend not in BACKENDS:
        raise spec.ParameterError("backend", f"must be one of {', '.join(BACKENDS)}, not "
                                             f"{backend!r}")
    return params


def corner_maps(image, threshold, *, preset=spec.DEFAULT_PRESET, arc_length=None, score=None,
                nms=None, nms_ties=None, backend=DEFAULT_BACKEND):
    """Per-pixel maps of a FAST detection: ``candidate`` (the corner flag before NMS),
    ``score`` and ``corner`` (after NMS).

    Takes the same arguments as :func:`detect` (a :class:`~cornerpipe.DetectorParams` too)
    and returns a :class:`CornerMaps`.
    """
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, backend)
    if backend == "cpu":
        return _cpu().cpu_maps(image, params)
    return reference_maps(image, params)


def detect(image, threshold, *, preset=spec.DEFAULT_PRESET, arc_length=None, score=None,
           nms=None, nms_ties=None, backend=DEFAULT_BACKEND, max_corners=None):
    """Detect FAST corners in a grayscale image.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        At least 7 x 7 pixels.
    threshold : int or DetectorParams
        0..255. A circle pixel is bright if ``I_x > I_p + t`` and dark if ``I_x < I_p - t``.
        Or a :class:`~cornerpipe.DetectorParams` (``spec.resolve_params``), which holds every
        detection parameter, checked once when it was made: then give none of the four below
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
    backend : {"cpu", "reference"}
        The implementation to run; both give identical results. ``cpu`` (the default) is
        compiled with numba and uses every core for large images; its first call in a
        process loads it from numba's disk cache, or compiles it once per machine
        (:func:`cornerpipe.cpu.warm_up`). ``reference`` is the numpy golden model.
    max_corners : int, optional
        Keep only this many corners, those of highest score (of equal scores, the first in
        raster order); default all.

    Returns
    -------
    Corners
        ``x``, ``y`` and ``score`` arrays in raster order, and the parameters used. It is a
        sequence of ``Corner(x, y, score)`` too: ``len``, iteration, indexing, slicing,
        ``to_numpy()`` and ``to_cv_keypoints()``.

    Examples
    --------
    >>> import cornerpipe, skimage.data
    >>> corners = cornerpipe.detect(skimage.data.camera(), 35, preset="opencv")
    >>> len(corners) > 0, corners.params.score
    (True, 'max-threshold')
    >>> best = cornerpipe.detect(skimage.data.camera(), 35, max_corners=10)
    >>> len(best), best[0].score >= min(corners.score)
    (10, True)
    >>> params = cornerpipe.spec.resolve_params(35, "opencv")   # checked once, for many calls
    >>> cornerpipe.detect(skimage.data.camera(), params) == corners
    True
    """
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, backend)
    if max_corners is not None:
        spec.check_integer("max_corners", max_corners, least=1,
                           expected="a positive integer or None")
    if backend == "cpu":
        corners = _cpu().cpu_corners(image, params)
    else:
        corners = reference_maps(image, params).corners()
    return corners if max_corners is None else corners.strongest(max_corners)


def orb_params(threshold, edge):
    """The checked (DetectorParams, edge) of ORB features (see :func:`features`)."""
    # A DetectorParams comes alone, without a preset.
    given = isinstance(threshold, spec.DetectorParams)
    params = spec.resolve_params(threshold, spec.DEFAULT_PRESET if given else orb.PRESET)
    if params.options.describe(preset=False) != ORB_OPTIONS.describe(preset=False):
        raise spec.ParameterError("preset", f"must be {orb.PRESET} for ORB features (OpenCV's "
                                            f"FAST), not {params.options.describe()}")
    return params, orb.check_edge(edge)


def features(image, threshold=orb.DEFAULT_THRESHOLD, *, edge=orb.DEFAULT_EDGE,
             backend=DEFAULT_BACKEND):
    """ORB features at one level: oriented FAST corners with 256-bit descriptors, those of
    ``cv2.ORB_create(nfeatures=..., nlevels=1, fastThreshold=threshold, edgeThreshold=edge)``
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
    backend : {"cpu", "reference"}
        As for :func:`detect`; both give identical features.

    Returns
    -------
    Corners
        In raster order, with ``angle`` (float32 degrees, the centre of the keypoint's
        orientation bin, as ``cv2.KeyPoint.angle``) and ``descriptors`` ((N, 32) uint8);
        ``to_cv_keypoints()`` gives OpenCV's keypoints (size 31, octave 0) for
        ``cv2.ORB.compute``.

    Examples
    --------
    >>> import cornerpipe, skimage.data
    >>> found = cornerpipe.features(skimage.data.camera())
    >>> found.descriptors.shape == (len(found), 32), found.params.describe()
    (True, 'preset opencv, t=20, n=9, score max-threshold, nms 3x3 suppress ties')
    """
    params, edge = orb_params(threshold, edge)
    _check(image, params, spec.DEFAULT_PRESET, None, None, None, None, backend)
    if backend == "cpu":
        return _cpu().cpu_features(image, params, edge)
    return reference_features(image, params, edge)
