"""Features followed through a sequence of frames: ORB features per frame (from the CPU path,
a simulated IP core or a board), matched to the previous frame and to a keyframe by their
descriptors (OpenCV's ``BFMatcher``), and the camera's motion estimated from the matches
(OpenCV's RANSAC ``findHomography``, or with a camera matrix ``findEssentialMat`` and
``recoverPose``): :func:`track` yields one record per frame."""

import functools
import time
from dataclasses import dataclass

import numpy as np

from ..spec import ParameterError, check_integer

__all__ = ["track", "Features", "cpu_extractor", "ip_extractor", "board_extractor",
           "orb_reference", "MATCHERS", "DEFAULT_MAX_FEATURES", "DEFAULT_KEYFRAME_INLIERS"]

#: How matches are kept: both ways nearest (cross-check) or Lowe's ratio test.
MATCHERS = ("cross-check", "ratio")
#: The features kept per frame, those of highest Harris response (ORB's ``nfeatures``).
DEFAULT_MAX_FEATURES = 1000
#: A keyframe is renewed when fewer of its matches than this survive RANSAC.
DEFAULT_KEYFRAME_INLIERS = 100
#: RANSAC's reprojection threshold in pixels (OpenCV's default for findHomography).
RANSAC_PX = 3.0


@dataclass(frozen=True)
class Features:
    """One frame's features: (k, 2) float32 positions and (k, 32) uint8 descriptors."""
    points: np.ndarray
    descriptors: np.ndarray

    def __len__(self):
        return len(self.points)


def _from_corners(corners):
    return Features(np.column_stack([corners.x, corners.y]).astype(np.float32),
                    np.ascontiguousarray(corners.descriptors, dtype=np.uint8))


def cpu_extractor(threshold=20, edge=31, max_features=DEFAULT_MAX_FEATURES,
                  backend="cpu", grid=None, prefilter=None):
    """cornerpipe's ORB features of a frame (:func:`cornerpipe.features`), the
    ``max_features`` ORB keeps (``nfeatures``: those of highest Harris response).

    With ``prefilter`` (one of ``spec.PREFILTERS``) the corners are those of the opencv
    preset on the smoothed picture (:func:`cornerpipe.detect` with that prefilter), cut and
    described as ORB cuts and describes its own, on the picture as it is. With ``grid`` (a
    :class:`~cornerpipe.grid.GridParams`, :func:`cornerpipe.grid.resolve_grid`) the corners
    are spread as ORB-SLAM spreads them before it describes them: the corners at least
    ``edge`` pixels from every edge, the best of each cell by the grid's rank (its fallback
    threshold where a cell found too few), then at most ``max_features`` of them, every
    cell's best first (``detect`` with that grid, a mask of the edge and ``max_corners``)."""
    from ..detect import features
    if grid is None and prefilter is None:
        def extract(pixels):
            return _from_corners(features(pixels, threshold, edge=edge,
                                          nfeatures=max_features, backend=backend))
        return extract
    from ..cpu import cpu_describe
    from ..detect import detect
    from ..orb import inside_edge
    params = _described_on_the_host(threshold, edge, max_features, prefilter)

    @functools.cache
    def inside(height, width):
        ys, xs = np.mgrid[:height, :width]
        return inside_edge(xs.ravel(), ys.ravel(), width, height, edge).reshape(height, width)

    def extract(pixels):
        if grid is None:
            return _from_corners(cpu_describe(pixels, detect(pixels, params, backend=backend),
                                              edge, max_features))
        corners = detect(pixels, params, backend=backend, grid=grid, mask=inside(*pixels.shape),
                         max_corners=max_features, rank=grid.rank)
        return _from_corners(cpu_describe(pixels, corners.in_raster_order(), edge))
    return extract


def _described_on_the_host(threshold, edge, max_features, prefilter=None):
    """The opencv preset's DetectorParams at ``threshold`` (with ``prefilter``), once
    ``edge`` and ``max_features`` are checked: what every extractor that describes its
    corners on the host (cornerpipe.cpu.cpu_describe) starts from."""
    from .. import spec
    from ..orb import check_edge, check_nfeatures
    check_edge(edge)
    check_nfeatures(max_features)
    return spec.resolve_params(threshold, "opencv", prefilter=prefilter)


def ip_extractor(threshold=20, edge=31, max_features=DEFAULT_MAX_FEATURES, *, lanes=1,
                 prefilter=None, progress=None):
    """The ORB features of the corners the IP core finds, simulated in Verilator
    (:func:`cornerpipe.sim.ip_core.run_ip`: the generated core driven through its AXI4-Lite
    registers and video stream, its keypoint stream read), built with the opencv preset (and
    ``prefilter``) for each frame size met, at ``lanes`` pixels per clock; their orientations
    and descriptors are computed on the host, as :func:`cpu_extractor` computes them, so that
    the records equal the CPU path's. ``progress`` hears about a build."""
    from ..cpu import cpu_describe
    from ..extras import need
    from ..results import Corners
    need("hdl", "sim")
    from ..gateware import ProcessorConfig
    from ..sim.ip_core import run_ip
    params = _described_on_the_host(threshold, edge, max_features, prefilter)

    @functools.cache
    def built_for(height, width):
        return ProcessorConfig.create(max_width=width, max_height=height,
                                      options=params.options, lanes=lanes)

    def extract(pixels):
        height, width = pixels.shape
        [frame] = run_ip(built_for(height, width), [(pixels, params.threshold)],
                         progress=progress)
        x, y, score = frame.keypoints.T
        corners = Corners(x=x, y=y, score=score, width=width, height=height, params=params)
        return _from_corners(cpu_describe(pixels, corners, edge, max_features))
    return extract


def board_extractor(port, threshold=20, edge=31, max_features=DEFAULT_MAX_FEATURES):
    """The ORB features of the corners a board finds (:class:`cornerpipe.boards.host.Board`
    on ``port``, a serial port or ``socket://HOST:PORT`` for ``board simulate``), built with the
    opencv preset: its corners are the CPU path's, and their orientations and descriptors
    are computed here, on the host, as :func:`cpu_extractor` computes them."""
    from ..boards.host import Board, BoardError, open_port
    from ..cpu import cpu_describe
    params = _described_on_the_host(threshold, edge, max_features)
    link = open_port(port)
    board = Board(link)
    built = board.info().options
    if built != params.options:
        link.close()
        raise BoardError(f"the board's build detects with {built.describe()}, not the opencv "
                         "preset the ORB features are made of: build it with --preset opencv")

    def extract(pixels):
        corners, reply = board.detect(pixels, params)
        if reply.dropped:
            raise BoardError(f"the board dropped {reply.dropped} of the frame's {reply.count} "
                             "keypoints (its FIFO or link was full): raise the threshold")
        return _from_corners(cpu_describe(pixels, corners, edge, max_features))
    extract.close = link.close
    return extract


def orb_reference(levels, threshold=20, edge=31, max_features=DEFAULT_MAX_FEATURES):
    """OpenCV's ORB at ``levels`` pyramid levels with the same settings: the reference."""
    import cv2
    orb = cv2.ORB_create(nfeatures=max_features, nlevels=levels, fastThreshold=threshold,
                         edgeThreshold=edge)

    def extract(pixels):
        keypoints, descriptors = orb.detectAndCompute(pixels, None)
        points = np.array([keypoint.pt for keypoint in keypoints], dtype=np.float32)
        return Features(points.reshape(-1, 2),
                        np.zeros((0, 32), np.uint8) if descriptors is None else descriptors)
    return extract


def _match(first, second, matcher, ratio):
    """Index pairs (into ``first``, into ``second``) of the matched features."""
    import cv2
    if len(first) == 0 or len(second) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if matcher == "cross-check":
        found = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(first.descriptors,
                                                                       second.descriptors)
    else:
        pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(first.descriptors,
                                                         second.descriptors, k=2)
        found = [pair[0] for pair in pairs
                 if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance]
    return np.array([(m.queryIdx, m.trainIdx) for m in found], dtype=np.int64).reshape(-1, 2)


def _homography(first, second, pairs):
    """RANSAC's homography from ``first``'s pixels to ``second``'s and its inlier mask."""
    import cv2
    if len(pairs) < 4:
        return None, np.zeros(len(pairs), dtype=bool)
    matrix, mask = cv2.findHomography(first.points[pairs[:, 0]], second.points[pairs[:, 1]],
                                      cv2.RANSAC, RANSAC_PX)
    if matrix is None:
        return None, np.zeros(len(pairs), dtype=bool)
    return matrix, mask.ravel().astype(bool)


def _pose(first, second, pairs, camera):
    """The relative pose (rotation, unit translation, inliers) from the essential matrix."""
    import cv2
    if len(pairs) < 5:
        return None
    fx, fy, cx, cy = camera
    matrix = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=np.float64)
    a, b = first.points[pairs[:, 0]], second.points[pairs[:, 1]]
    essential, mask = cv2.findEssentialMat(a, b, matrix, cv2.RANSAC, 0.999, 1.0)
    if essential is None or essential.shape != (3, 3):
        return None
    inliers, rotation, translation, _ = cv2.recoverPose(essential, a, b, matrix, mask=mask)
    return {"inliers": int(inliers), "rotation": rotation.tolist(),
            "translation": translation.ravel().tolist()}


def _matrix(matrix):
    return None if matrix is None else np.asarray(matrix, dtype=np.float64).tolist()


def _check(matcher, ratio, keyframe_inliers, camera):
    if matcher not in MATCHERS:
        raise ParameterError("matcher", f"must be one of {', '.join(MATCHERS)}, not "
                                        f"{matcher!r}")
    if not (isinstance(ratio, int | float) and 0 < ratio < 1):
        raise ParameterError("ratio", f"must be a number between 0 and 1, not {ratio!r}")
    check_integer("keyframe_inliers", keyframe_inliers, least=4)
    if camera is not None and (len(camera) != 4 or not all(
            isinstance(value, int | float) and value > 0 for value in camera[:2])):
        raise ParameterError("camera", f"must be fx, fy, cx, cy with fx, fy > 0, not "
                                       f"{camera!r}")


def track(frames, *, extractor=None, matcher="cross-check", ratio=0.8,
          keyframe_inliers=DEFAULT_KEYFRAME_INLIERS, camera=None, with_features=False):
    """Follow features through ``frames`` (an iterable of 8-bit grayscale arrays, or of
    (name, array) pairs), yielding one record (a dict) per frame, in order.

    Each frame's features come from ``extractor`` (a function of the pixels giving
    :class:`Features`; default :func:`cpu_extractor`), are matched to the previous frame's
    and to the keyframe's (``matcher``: cross-checked nearest neighbours, or Lowe's ratio
    test with ``ratio``), and RANSAC estimates the homography of each: ``homography`` maps the
    previous frame's pixels to this one's, ``keyframe_homography`` the keyframe's (both None
    when too few matches). The first frame is the first keyframe; a frame whose keyframe
    inliers fall below ``keyframe_inliers`` becomes the next one (``keyframe_renewed``). With
    ``camera`` (fx, fy, cx, cy) a record holds the relative pose to the previous frame too.
    ``seconds`` gives the time of each step; with ``with_features`` the record keeps the
    frame's :class:`Features` and the inlier pairs under ``"_features"`` and
    ``"_inlier_pairs"`` (for drawing; not JSON).
    """
    _check(matcher, ratio, keyframe_inliers, camera)
    extract = extractor or cpu_extractor()
    previous = keyframe = None
    keyframe_index = None
    for index, frame in enumerate(frames):
        name, pixels = frame if isinstance(frame, tuple) else (None, frame)
        started = time.perf_counter()
        found = extract(pixels)
        extracted = time.perf_counter()
        record = {"frame": index, "features": len(found)}
        if name is not None:
            record = {"frame": index, "name": name, "features": len(found)}
        pairs = keyframe_pairs = np.zeros((0, 2), dtype=np.int64)
        matrix = keyframe_matrix = None
        mask = keyframe_mask = np.zeros(0, dtype=bool)
        if previous is not None:
            pairs = _match(previous, found, matcher, ratio)
            if keyframe is not previous:
                keyframe_pairs = _match(keyframe, found, matcher, ratio)
        matched = time.perf_counter()
        if previous is not None:
            matrix, mask = _homography(previous, found, pairs)
            if keyframe is previous:
                keyframe_pairs, keyframe_matrix, keyframe_mask = pairs, matrix, mask
            else:
                keyframe_matrix, keyframe_mask = _homography(keyframe, found, keyframe_pairs)
        record.update(matches=len(pairs), inliers=int(mask.sum()), homography=_matrix(matrix),
                      keyframe=keyframe_index, keyframe_matches=len(keyframe_pairs),
                      keyframe_inliers=int(keyframe_mask.sum()),
                      keyframe_homography=_matrix(keyframe_matrix))
        if camera is not None:
            record["pose"] = None if previous is None else _pose(previous, found, pairs, camera)
        estimated = time.perf_counter()
        renewed = keyframe is None or int(keyframe_mask.sum()) < keyframe_inliers
        if renewed:
            keyframe, keyframe_index = found, index
        record["keyframe_renewed"] = renewed
        record["seconds"] = {"features": extracted - started, "match": matched - extracted,
                             "estimate": estimated - matched}
        if with_features:
            record["_features"] = found
            record["_inlier_pairs"] = pairs[mask] if len(mask) else pairs[:0]
        previous = found
        yield record
