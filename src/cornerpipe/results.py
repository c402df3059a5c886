"""What a detector returns: the per-pixel maps and the corner list derived from them, and
reading corner lists back from the files the command line writes."""

import csv
import json
import numbers
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .spec import DetectorParams, ParameterError, check_integer, check_mask, resolve_params

__all__ = ["CornerMaps", "Corners", "Corner", "read_corners", "JSON_SCHEMA", "CSV_HEADER",
           "CSV_HARRIS_HEADER", "RANKS"]

#: The version of the ``--json`` document's layout, ``{"schema": 1, "images": [...]}``.
JSON_SCHEMA = 1
#: The ``--csv`` columns: one row per corner.
CSV_HEADER = ("image", "x", "y", "score")
#: The ``--csv`` columns of corners with their Harris responses (``--harris``).
CSV_HARRIS_HEADER = CSV_HEADER + ("harris",)
#: What ``rank`` orders corners by: the score, or the exact Harris response
#: (:func:`cornerpipe.harris.exact_response`).
RANKS = ("score", "harris")


class Corner(NamedTuple):
    x: int
    y: int
    score: int


def _described(params):
    """How a repr names the parameters: ", preset kraft2008, t=35, ..." (nothing if unknown)."""
    return "" if params is None else f", {params.describe()}"


@dataclass(frozen=True, eq=False, repr=False)
class CornerMaps:
    """Per-pixel outputs, each H x W: what the gateware is checked against pixel by pixel, with
    the names of its output pixel.

    ``candidate`` is the segment test (the corner flag before NMS), ``score`` the corner score
    (0 where not a candidate), ``corner`` the corner flag after NMS. (``corner`` used to be the
    flag before NMS and ``survivor`` the one after; ``survivor`` still reads ``corner``, with a
    DeprecationWarning.)
    """
    candidate: np.ndarray
    score: np.ndarray
    corner: np.ndarray
    params: DetectorParams

    @property
    def survivor(self):
        """Deprecated: the corner flag after NMS, which is :attr:`corner` now."""
        warnings.warn("CornerMaps.survivor is deprecated: it is CornerMaps.corner now (after "
                      "NMS), and the flag before NMS is CornerMaps.candidate",
                      DeprecationWarning, stacklevel=2)
        return self.corner

    def __repr__(self):
        height, width = self.corner.shape
        return (f"CornerMaps({width} x {height}, {np.count_nonzero(self.candidate)} "
                f"candidates, {np.count_nonzero(self.corner)} corners{_described(self.params)})")

    def within(self, mask):
        """These maps with ``corner`` kept only where ``mask`` (a bool or uint8 array of the
        image's shape) is non-zero; ``candidate`` and ``score`` stay the whole image's, as
        NMS saw them (a corner outside the mask still suppresses its neighbours inside)."""
        return replace(self, corner=self.corner & check_mask(mask, self.corner.shape))

    def corners(self):
        """The corners after NMS, as :class:`Corners` in raster order."""
        y, x = np.nonzero(self.corner)  # np.nonzero walks in raster order
        height, width = self.corner.shape
        return Corners(x=x.astype(np.int32), y=y.astype(np.int32),
                       score=self.score[y, x].astype(np.int32), width=width, height=height,
                       params=self.params)

    def equals(self, other):
        return (np.array_equal(self.candidate, other.candidate)
                and np.array_equal(self.score, other.score)
                and np.array_equal(self.corner, other.corner))


@dataclass(frozen=True, eq=False, repr=False)
class Corners:
    """Corners with their scores, the image's size and the parameters used.

    A detector gives them in raster order (by y, then x); :meth:`strongest` (and
    ``max_corners``) gives them strongest first, :meth:`in_raster_order` back in raster order.
    Equality compares the order too. ``harris`` (float32, OpenCV's ORB response) and
    ``harris_exact`` (int64, the exact integer form that ranks) are None unless the Harris
    responses were asked for (:mod:`cornerpipe.harris`). ORB features
    (:func:`cornerpipe.features`) carry ``angle``, float32 degrees as ``cv2.KeyPoint.angle``
    (their orientation bin's), and ``descriptors``, an (N, 32) uint8 array; both are None for
    bare corners.
    """
    x: np.ndarray
    y: np.ndarray
    score: np.ndarray
    width: int
    height: int
    params: DetectorParams
    harris: np.ndarray | None = None
    harris_exact: np.ndarray | None = None
    angle: np.ndarray | None = None
    descriptors: np.ndarray | None = None

    def __len__(self):
        return len(self.x)

    def __repr__(self):
        count = f"{len(self)} corner{'' if len(self) == 1 else 's'}"
        size = "" if self.width is None else f", {self.width} x {self.height}"
        return f"Corners({count}{size}{_described(self.params)})"

    def __iter__(self):
        for x, y, score in zip(self.x.tolist(), self.y.tolist(), self.score.tolist()):
            yield Corner(x, y, score)

    def __getitem__(self, index):
        """One :class:`Corner` for an integer; a :class:`Corners` for a slice, an index array
        or a boolean mask."""
        if isinstance(index, numbers.Integral) and not isinstance(index, bool):
            return Corner(int(self.x[index]), int(self.y[index]), int(self.score[index]))
        extra = {name: getattr(self, name)[index] for name in _PER_CORNER
                 if getattr(self, name) is not None}
        return replace(self, x=self.x[index], y=self.y[index], score=self.score[index], **extra)

    def to_numpy(self):
        """An (N, 3) int32 array of x, y, score rows."""
        return np.stack([self.x, self.y, self.score], axis=1).astype(np.int32).reshape(-1, 3)

    def to_cv_keypoints(self):
        """The corners as OpenCV ``cv2.KeyPoint`` objects (size 7, the circle's diameter, as
        OpenCV's FAST gives them; ``response`` the score, or the Harris response when the
        corners have it, as ORB gives it). ORB features are as OpenCV's ORB gives them: size 31
        (the patch), their ``angle``, octave 0. Needs OpenCV installed."""
        try:
            import cv2
        except ImportError:
            raise ImportError("to_cv_keypoints needs OpenCV: pip install "
                              "opencv-python-headless") from None
        responses = self.score if self.harris is None else self.harris
        if self.angle is None:
            return [cv2.KeyPoint(float(x), float(y), 7.0, -1.0, float(response))
                    for x, y, response in zip(self.x.tolist(), self.y.tolist(),
                                              responses.tolist())]
        return [cv2.KeyPoint(float(x), float(y), 31.0, float(angle), float(response), 0)
                for x, y, angle, response in zip(self.x.tolist(), self.y.tolist(),
                                                 self.angle.tolist(), responses.tolist())]

    def strongest(self, count=None, rank="score"):
        """The ``count`` corners of highest score, or of highest Harris response with
        ``rank="harris"`` (all of them for None), strongest first; of equal ones, the first in
        raster order comes first."""
        if count is not None:
            check_integer("max_corners", count, least=1, expected="a positive integer or None")
        # lexsort's last key is its first: the rank down, then y, then x.
        order = np.lexsort((self.x, self.y, -self._rank_key(rank)))
        return self[order[:count]]

    def _rank_key(self, rank):
        if rank not in RANKS:
            raise ParameterError("rank", f"must be one of {', '.join(RANKS)}, not {rank!r}")
        if rank == "score":
            return self.score.astype(np.int64)
        if self.harris_exact is None:
            raise ParameterError("rank", "'harris' needs corners with their Harris responses "
                                         "(detect(..., harris=True))")
        return self.harris_exact

    def in_raster_order(self):
        """These corners in raster order (by y, then x), as a detector gives them."""
        return self[np.lexsort((self.x, self.y))]

    def within(self, mask):
        """The corners where ``mask`` (a bool or uint8 array of the image's shape, as OpenCV's
        masks) is non-zero, in the same order."""
        return self[check_mask(mask, (self.height, self.width))[self.y, self.x]]

    def __eq__(self, other):
        if not isinstance(other, Corners):
            return NotImplemented
        return ((self.width, self.height, self.params) == (other.width, other.height, other.params)
                and np.array_equal(self.x, other.x) and np.array_equal(self.y, other.y)
                and np.array_equal(self.score, other.score)
                and all(_same_or_none(getattr(self, name), getattr(other, name))
                        for name in _PER_CORNER))

    def to_dict(self, image=None):
        record = {} if image is None else {"image": image}
        record.update(width=self.width, height=self.height,
                      params=None if self.params is None else self.params.to_dict(),
                      corners=[{"x": int(x), "y": int(y), "score": int(s)}
                               for x, y, s in zip(self.x, self.y, self.score)])
        if self.harris is not None:
            for point, harris in zip(record["corners"], self.harris.tolist()):
                point["harris"] = harris
        if self.angle is not None:
            for point, angle, descriptor in zip(record["corners"], self.angle.tolist(),
                                                self.descriptors):
                point.update(angle=angle, descriptor=descriptor.tobytes().hex())
        return record


#: The optional fields that hold a value per corner.
_PER_CORNER = ("harris", "harris_exact", "angle", "descriptors")


def _same_or_none(one, other):
    return (one is None and other is None) or (
        one is not None and other is not None and np.array_equal(one, other))


def _from_record(record):
    params = record.get("params")
    params = None if params is None else resolve_params(**params)
    points = record["corners"]
    column = lambda key: np.array([p[key] for p in points], dtype=np.int32)  # noqa: E731
    harris = (np.array([p["harris"] for p in points], dtype=np.float32)
              if points and "harris" in points[0] else None)
    features = {}
    if points and "angle" in points[0]:
        features = dict(angle=np.array([p["angle"] for p in points], dtype=np.float32),
                        descriptors=np.array([bytearray.fromhex(p["descriptor"])
                                              for p in points], dtype=np.uint8))
    return Corners(x=column("x"), y=column("y"), score=column("score"), width=record["width"],
                   height=record["height"], params=params, harris=harris, **features)


def _from_csv_rows(rows):
    x, y, score = (np.array([int(row[k]) for row in rows], dtype=np.int32) for k in range(3))
    harris = (np.array([float(row[3]) for row in rows], dtype=np.float32)
              if len(rows[0]) > 3 else None)
    return Corners(x, y, score, width=None, height=None, params=None, harris=harris)


def read_corners(path):
    """Read back what ``cornerpipe detect`` wrote with ``--json``, ``--jsonl`` or ``--csv``.

    Returns a dict from image name to :class:`Corners`, in the file's order. A CSV file has no
    sizes or parameters: its ``Corners`` have ``width``, ``height`` and ``params`` None.
    The format is told by the extension (``.csv``, ``.jsonl``), else by the contents.

    Examples
    --------
    >>> import cornerpipe
    >>> corners = cornerpipe.read_corners("corners.json")   # doctest: +SKIP
    >>> corners["camera"].to_numpy()[:2]                    # doctest: +SKIP
    array([[202,  63,  23],
           [199,  65,  24]], dtype=int32)
    """
    path = Path(path)
    text = path.read_text()
    if path.suffix.lower() == ".csv" or text.startswith(",".join(CSV_HEADER)):
        rows = list(csv.reader(text.splitlines()))
        if not rows or tuple(rows[0]) not in (CSV_HEADER, CSV_HARRIS_HEADER):
            raise ValueError(f"{path}: a corners CSV starts with the header "
                             f"{','.join(CSV_HEADER)} (and ,harris)")
        grouped = {}
        for name, *values in rows[1:]:
            grouped.setdefault(name, []).append(values)
        return {name: _from_csv_rows(points) for name, points in grouped.items()}
    problem = ValueError(f"{path}: not a cornerpipe corners file (JSON with schema "
                         f"{JSON_SCHEMA}, JSON Lines or CSV)")
    try:
        if path.suffix.lower() == ".jsonl":
            records = [json.loads(line) for line in text.splitlines() if line.strip()]
        else:
            try:
                document = json.loads(text)
            except json.JSONDecodeError:   # several documents: JSON Lines
                records = [json.loads(line) for line in text.splitlines() if line.strip()]
            else:
                if isinstance(document, dict) and "corners" in document:
                    records = [document]   # JSON Lines of one image
                elif isinstance(document, dict) and document.get("schema") == JSON_SCHEMA:
                    records = document["images"]
                else:
                    raise problem
        return {record.get("image", str(index)): _from_record(record)
                for index, record in enumerate(records)}
    except (KeyError, TypeError, AttributeError, json.JSONDecodeError):
        raise problem from None
