"""A camera moving over a photograph along a known path: frames and the true homography
between each frame and the one before, so that a tracker's estimates can be scored."""

import numpy as np

__all__ = ["moving_camera", "corner_error"]


def _pose(step, count, width, height, rng):
    """The homography from the canvas to frame ``step``: a slow pan, a sway of rotation and
    scale, a little perspective, and a small random shake."""
    phase = 2 * np.pi * step / max(count, 1)
    angle = np.deg2rad(6) * np.sin(phase)
    scale = 1.0 + 0.08 * np.sin(2 * phase)
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    tx = -0.15 * width * np.sin(phase) + rng.normal(0, 0.3)
    ty = -0.10 * height * np.cos(phase) + rng.normal(0, 0.3)
    cx, cy = width / 2, height / 2
    return np.array([[c, -s, cx - c * cx + s * cy + tx],
                     [s, c, cy - s * cx - c * cy + ty],
                     [2e-5 * np.sin(phase), 1e-5 * np.cos(phase), 1.0]])


def moving_camera(photo, *, frames=100, size=(640, 480), noise=2.0, seed=1):
    """``frames`` frames of ``size`` (width, height) of the 8-bit grayscale ``photo``, scaled
    to cover them with room to move, each with Gaussian noise of sigma ``noise``: yields
    (frame, homography from the previous frame's pixels to this one's, or None for the
    first)."""
    import cv2
    width, height = size
    photo = np.asarray(photo)
    cover = 1.5 * max(width / photo.shape[1], height / photo.shape[0])
    centre = np.array([[1, 0, -(photo.shape[1] * cover - width) / 2],
                       [0, 1, -(photo.shape[0] * cover - height) / 2], [0, 0, 1.0]]) \
        @ np.diag([cover, cover, 1.0])
    rng = np.random.default_rng(seed)
    previous = None
    for step in range(frames):
        pose = _pose(step, frames, width, height, rng) @ centre
        frame = cv2.warpPerspective(photo, pose, (width, height), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REFLECT_101)
        if noise:
            frame = np.clip(np.rint(frame + rng.normal(0, noise, frame.shape)), 0, 255) \
                .astype(np.uint8)
        yield frame, None if previous is None else pose @ np.linalg.inv(previous)
        previous = pose


def corner_error(estimated, true, size):
    """The mean distance (px) between the frame's four corners mapped by ``estimated`` and by
    ``true``: how far off an estimated homography puts the picture."""
    width, height = size
    corners = np.array([[0, 0, 1], [width - 1, 0, 1], [width - 1, height - 1, 1],
                        [0, height - 1, 1]], dtype=np.float64).T
    mapped = [matrix @ corners for matrix in (np.asarray(estimated), np.asarray(true))]
    points = [m[:2] / m[2] for m in mapped]
    return float(np.mean(np.hypot(*(points[0] - points[1]))))
