"""The made-up test pictures, dense in corners (and in equal scores, for NMS ties): one
generator for every test that needs a picture that is not a real one."""

import numpy as np

__all__ = ["KINDS", "pattern", "picture"]

KINDS = ("noise", "blocks", "stripes", "checker", "grid", "squares")


def pattern(kind, width, height, rng):
    """A test picture of ``kind`` with plenty of corners (and of equal scores for NMS ties)."""
    yy, xx = np.mgrid[:height, :width]
    if kind == "noise":
        image = rng.integers(0, 256, (height, width))
    elif kind == "squares":  # bright and dark squares on gray noise, like a scene's corners
        image = rng.integers(90, 110, (height, width))
        for _ in range(max(12, width * height // 30)):
            y, x = rng.integers(0, height - 4), rng.integers(0, width - 4)
            size = rng.integers(2, 7)
            image[y:y + size, x:x + size] = rng.choice([10, 240])
    elif kind == "blocks":
        image = rng.integers(95, 106, (height, width))
        for _ in range(width * height // 25):
            y, x = rng.integers(0, height - 2), rng.integers(0, width - 2)
            h, w = rng.integers(2, 7, 2)
            image[y:y + h, x:x + w] = rng.choice([10, 60, 170, 240])
    elif kind == "stripes":
        a, b = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1)][rng.integers(5)]
        period = int(rng.integers(3, 7))
        image = np.where((a * xx + b * yy) % period < period // 2 + 1, 200, 50)
        for _ in range(4):  # stripe ends are corners
            y, x = rng.integers(0, height - 3), rng.integers(0, width - 3)
            image[y:y + rng.integers(3, 8), x:x + rng.integers(3, 8)] = 125
    elif kind == "checker":
        cell = int(rng.integers(2, 4))
        oy, ox = rng.integers(0, cell, 2)
        low = int(rng.integers(0, 100))
        high = int(rng.integers(low + 60, 256))
        image = np.where(((yy + oy) // cell + (xx + ox) // cell) % 2, high, low)
        image = image + rng.integers(-2, 3, image.shape) * (rng.random() < 0.5)
    else:  # squares on a regular grid: many corners, many of them with equal scores
        size, gap = int(rng.integers(1, 4)), int(rng.integers(2, 5))
        oy, ox = rng.integers(0, size + gap, 2)
        low = int(rng.integers(0, 100))
        high = int(rng.integers(low + 60, 256))
        on = ((yy + oy) % (size + gap) < size) & ((xx + ox) % (size + gap) < size)
        image = np.where(on, high, low)
    return np.clip(image, 0, 255).astype(np.uint8)


def picture(width, height, seed, kind="squares"):
    """A ``kind`` pattern (default: squares on gray noise) drawn from ``seed``."""
    return pattern(kind, width, height, np.random.default_rng(seed))
