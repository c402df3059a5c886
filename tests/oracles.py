"""What the tests compare against: OpenCV's FAST (a test oracle only, never used by the
package), and the golden model for a frame of the processor's output beats."""

import numpy as np

import cornerpipe
from cornerpipe.sim.codec import decode_frame

__all__ = ["opencv_keypoints", "points", "check_frame"]


def opencv_keypoints(image, threshold, nonmax=True, mask=None):
    """cv2.FastFeatureDetector (TYPE_9_16) as sorted (y, x, response) triples, of the points
    where ``mask`` (uint8, as OpenCV takes it) is not 0 if given."""
    import cv2

    detector = cv2.FastFeatureDetector_create(threshold, nonmax,
                                              cv2.FastFeatureDetector_TYPE_9_16)
    found = []
    for point in detector.detect(image, mask):
        x, y = point.pt
        # OpenCV reports FAST corners at pixel centres with an integer score.
        assert x == int(x) and y == int(y) and point.response == int(point.response)
        found.append((int(y), int(x), int(point.response)))
    return sorted(found)


def points(corners):
    """cornerpipe's Corners as sorted (y, x, score) triples, to compare with OpenCV's."""
    return sorted(zip(corners.y.tolist(), corners.x.tolist(), corners.score.tolist()))


def check_frame(words, image, threshold, options, lanes=1):
    """The output beats of one frame equal the golden model on every pixel (and carry SOF and
    EOL where they belong: decode_frame checks that); returns the model's maps."""
    model = cornerpipe.corner_maps(image, threshold, backend="reference", **options)
    maps = decode_frame(words, image.shape, model.params, lanes)
    np.testing.assert_array_equal(maps.candidate, model.candidate, "candidate")
    np.testing.assert_array_equal(maps.score, model.score, "score")
    np.testing.assert_array_equal(maps.corner, model.corner, "corner")
    return model
