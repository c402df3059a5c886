"""How good the corners are: ``cornerpipe evaluate``'s repeatability, localisation and
coverage benchmark on picture pairs with a known homography (:mod:`.pairs`), of cornerpipe's
configurations and OpenCV's detectors (:mod:`.detectors`), scored by :mod:`.metrics`, run by
:mod:`.benchmark` and written by :mod:`.report` into docs/quality.md."""

from .benchmark import average, score
from .detectors import Detector, configuration, reference
from .metrics import coverage, score_pair
from .pairs import Pair, folder_pairs, opencv_doc_pairs, synthetic_pairs

__all__ = ["Pair", "Detector", "configuration", "reference", "score", "average", "score_pair",
           "coverage", "synthetic_pairs", "folder_pairs", "opencv_doc_pairs"]
