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

from .spec import DetectorParams, check_integer, resolve_params

__all__ = ["CornerMaps", "Corners", "Corner", "read_corners", "JSON_SCHEMA", "CSV_HEADER"]

#: The version of the ``--json`` document's layout, ``{"schema": 1, "images": [...]}``.
JSON_SCHEMA = 1
#: The ``--csv`` columns: one row per corner.
CSV_HEADER = ("image", "x", "y", "score")


class Corner(NamedTuple):
    x: int
    y: int
    score: int


@dataclass(frozen=True, eq=False)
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

    def corners(self):
        y, x = np.nonzero(self.corner)  # np.nonzero walks in raster order
        height, width = self.corner.shape
        return Corners(x=x.astype(np.int32), y=y.astype(np.int32),
                       score=self.score[y, x].astype(np.int32), width=width, height=height,
                       params=self.params)

    def equals(self, other):
        return (np.array_equal(self.candidate, other.candidate)
                and np.array_equal(self.score, other.score)
                and np.array_equal(self.corner, other.corner))


@dataclass(frozen=True, eq=False)
class Corners:
    """Corners in raster order (by y, then x) with their scores and the parameters used.

    ORB features (:func:`cornerpipe.features`) carry ``angle`` too, float32 degrees as
    ``cv2.KeyPoint.angle`` (their orientation bin's), and ``descriptors``, an (N, 32) uint8
    array; both are None for bare corners.
    """
    x: np.ndarray
    y: np.ndarray
    score: np.ndarray
    width: int
    height: int
    params: DetectorParams
    angle: np.ndarray | None = None
    descriptors: np.ndarray | None = None

    def __len__(self):
        return len(self.x)

    def __iter__(self):
        for x, y, score in zip(self.x.tolist(), self.y.tolist(), self.score.tolist()):
            yield Corner(x, y, score)

    def __getitem__(self, index):
        """One :class:`Corner` for an integer; a :class:`Corners` for a slice, an index array
        or a boolean mask."""
        if isinstance(index, numbers.Integral) and not isinstance(index, bool):
            return Corner(int(self.x[index]), int(self.y[index]), int(self.score[index]))
        return replace(self, x=self.x[index], y=self.y[index], score=self.score[index],
                       **{name: getattr(self, name)[index] for name in _FEATURES
                          if getattr(self, name) is not None})

    def to_numpy(self):
        """An (N, 3) int32 array of x, y, score rows."""
        return np.stack([self.x, self.y, self.score], axis=1).astype(np.int32).reshape(-1, 3)

    def to_cv_keypoints(self):
        """The corners as OpenCV ``cv2.KeyPoint`` objects (size 7, the circle's diameter, as
        OpenCV's FAST gives them; ``response`` the score). ORB features are as OpenCV's ORB
        gives them: size 31 (the patch), their ``angle``, octave 0. Needs OpenCV installed."""
        try:
            import cv2
        except ImportError:
            raise ImportError("to_cv_keypoints needs OpenCV: pip install "
                              "opencv-python-headless") from None
        if self.angle is None:
            return [cv2.KeyPoint(float(x), float(y), 7.0, -1.0, float(score))
                    for x, y, score in self]
        return [cv2.KeyPoint(float(x), float(y), 31.0, float(angle), float(score), 0)
                for x, y, score, angle in zip(self.x.tolist(), self.y.tolist(),
                                              self.score.tolist(), self.angle.tolist())]

    def strongest(self, count):
        """The ``count`` corners of highest score (of equal scores, the first in raster order),
        still in raster order."""
        check_integer("max_corners", count, least=1, expected="a positive integer or None")
        if count >= len(self):
            return self
        best = np.sort(np.argsort(-self.score.astype(np.int64), kind="stable")[:count])
        return self[best]

    def __eq__(self, other):
        if not isinstance(other, Corners):
            return NotImplemented
        return ((self.width, self.height, self.params) == (other.width, other.height, other.params)
                and np.array_equal(self.x, other.x) and np.array_equal(self.y, other.y)
                and np.array_equal(self.score, other.score)
                and all(_same(getattr(self, name), getattr(other, name)) for name in _FEATURES))

    def to_dict(self, image=None):
        record = {} if image is None else {"image": image}
        record.update(width=self.width, height=self.height,
                      params=None if self.params is None else self.params.to_dict(),
                      corners=[{"x": int(x), "y": int(y), "score": int(s)}
                               for x, y, s in zip(self.x, self.y, self.score)])
        if self.angle is not None:
            for corner, angle, descriptor in zip(record["corners"], self.angle.tolist(),
                                                 self.descriptors):
                corner.update(angle=angle, descriptor=descriptor.tobytes().hex())
        return record


#: The fields only ORB features have.
_FEATURES = ("angle", "descriptors")


def _same(mine, theirs):
    return (mine is None and theirs is None) or (
        mine is not None and theirs is not None and np.array_equal(mine, theirs))


def _from_record(record):
    params = record.get("params")
    params = None if params is None else resolve_params(**params)
    points = record["corners"]
    column = lambda key: np.array([p[key] for p in points], dtype=np.int32)  # noqa: E731
    features = {}
    if points and "angle" in points[0]:
        features = dict(angle=np.array([p["angle"] for p in points], dtype=np.float32),
                        descriptors=np.array([bytearray.fromhex(p["descriptor"])
                                              for p in points], dtype=np.uint8))
    return Corners(x=column("x"), y=column("y"), score=column("score"), width=record["width"],
                   height=record["height"], params=params, **features)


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
        if not rows or tuple(rows[0]) != CSV_HEADER:
            raise ValueError(f"{path}: a corners CSV starts with the header "
                             f"{','.join(CSV_HEADER)}")
        grouped = {}
        for name, x, y, score in rows[1:]:
            grouped.setdefault(name, []).append((int(x), int(y), int(score)))
        return {name: Corners(*(np.array(column, dtype=np.int32) for column in zip(*points)),
                              width=None, height=None, params=None)
                for name, points in grouped.items()}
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
