"""What a detector returns: the per-pixel maps and the corner list derived from them."""

from dataclasses import dataclass

import numpy as np

from .spec import DetectorParams

__all__ = ["CornerMaps", "Corners"]


@dataclass(frozen=True, eq=False)
class CornerMaps:
    """Per-pixel outputs, each H x W: what the gateware is checked against pixel by pixel.

    ``corner`` is the segment test before NMS, ``score`` the corner score (0 for non-corners),
    ``survivor`` the corner flag after NMS.
    """
    corner: np.ndarray
    score: np.ndarray
    survivor: np.ndarray
    params: DetectorParams

    def corners(self):
        y, x = np.nonzero(self.survivor)  # np.nonzero walks in raster order
        height, width = self.survivor.shape
        return Corners(x=x.astype(np.int32), y=y.astype(np.int32),
                       score=self.score[y, x].astype(np.int32), width=width, height=height,
                       params=self.params)

    def equals(self, other):
        return (np.array_equal(self.corner, other.corner)
                and np.array_equal(self.score, other.score)
                and np.array_equal(self.survivor, other.survivor))


@dataclass(frozen=True, eq=False)
class Corners:
    """Corners in raster order (by y, then x) with their scores and the parameters used."""
    x: np.ndarray
    y: np.ndarray
    score: np.ndarray
    width: int
    height: int
    params: DetectorParams

    def __len__(self):
        return len(self.x)

    def __eq__(self, other):
        if not isinstance(other, Corners):
            return NotImplemented
        return ((self.width, self.height, self.params) == (other.width, other.height, other.params)
                and np.array_equal(self.x, other.x) and np.array_equal(self.y, other.y)
                and np.array_equal(self.score, other.score))

    def to_dict(self, image=None):
        record = {} if image is None else {"image": image}
        record.update(width=self.width, height=self.height, params=self.params.to_dict(),
                      corners=[{"x": int(x), "y": int(y), "score": int(s)}
                               for x, y, s in zip(self.x, self.y, self.score)])
        return record
