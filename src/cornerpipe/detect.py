"""The public detection API: check the arguments, then run a backend."""

from . import spec
from .model import reference_maps

__all__ = ["detect", "corner_maps", "BACKENDS", "DEFAULT_BACKEND"]

#: ``cpu`` is the numba kernel (:mod:`cornerpipe.cpu`), ``reference`` the numpy golden model
#: (:mod:`cornerpipe.model`); they give identical results.
BACKENDS = ("cpu", "reference")
DEFAULT_BACKEND = "cpu"


def _cpu():
    from . import cpu  # numba takes a while to import: only when the cpu backend runs

    return cpu


def _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter, backend):
    params = spec.resolve_params(threshold, preset, arc_length=arc_length, score=score,
                                 nms=nms, nms_ties=nms_ties, prefilter=prefilter)
    spec.check_image(image)
    if backend not in BACKENDS:
        raise spec.ParameterError("backend", f"must be one of {', '.join(BACKENDS)}, not "
                                             f"{backend!r}")
    return params


def corner_maps(image, threshold, *, preset=spec.DEFAULT_PRESET, arc_length=None, score=None,
                nms=None, nms_ties=None, prefilter=None, backend=DEFAULT_BACKEND):
    """Per-pixel maps of a FAST detection: ``candidate`` (the corner flag before NMS),
    ``score`` and ``corner`` (after NMS).

    Takes the same arguments as :func:`detect` (a :class:`~cornerpipe.DetectorParams` too)
    and returns a :class:`CornerMaps`.
    """
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter,
                    backend)
    if backend == "cpu":
        return _cpu().cpu_maps(image, params)
    return reference_maps(image, params)


def detect(image, threshold, *, preset=spec.DEFAULT_PRESET, arc_length=None, score=None,
           nms=None, nms_ties=None, prefilter=None, backend=DEFAULT_BACKEND,
           max_corners=None):
    """Detect FAST corners in a grayscale image.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        At least 7 x 7 pixels.
    threshold : int or DetectorParams
        0..255. A circle pixel is bright if ``I_x > I_p + t`` and dark if ``I_x < I_p - t``.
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
    params = _check(image, threshold, preset, arc_length, score, nms, nms_ties, prefilter,
                    backend)
    if max_corners is not None:
        spec.check_integer("max_corners", max_corners, least=1,
                           expected="a positive integer or None")
    if backend == "cpu":
        corners = _cpu().cpu_corners(image, params)
    else:
        corners = reference_maps(image, params).corners()
    return corners if max_corners is None else corners.strongest(max_corners)
