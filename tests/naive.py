"""A deliberately naive, per-pixel, pure-Python reading of /work/shared/SPEC.md.

Written from the spec text alone, without looking at :mod:`cornerpipe.spec`: its own copy of the
circle, plain loops over Python ints (so there is no 8-bit wrap-around to forget), and, where the
spec gives a definition, the definition itself rather than a closed form:

* the arc test looks for the longest circular run of bright (dark) pixels;
* the ``max-threshold`` score is found by searching for the largest t' at which p is still a
  corner, instead of "best arc's smallest margin minus 1".

It is slow (a 64 x 64 image takes a few tens of milliseconds), which is fine for the property
tests that compare the package against it.
"""

# SPEC.md, "Circle": (dx, dy), clockwise from the top.
CIRCLE = [
    (0, -3), (1, -3), (2, -2), (3, -1), (3, 0), (3, 1), (2, 2), (1, 3),
    (0, 3), (-1, 3), (-2, 2), (-3, 1), (-3, 0), (-3, -1), (-2, -2), (-1, -3),
]

# SPEC.md, "Presets".
PRESETS = {
    "kraft2008": {"arc_length": 9, "score": "sad", "nms": 5, "nms_ties": "keep"},
    "opencv": {"arc_length": 9, "score": "max-threshold", "nms": 3, "nms_ties": "suppress"},
}


def longest_circular_run(flags):
    """Length of the longest run of True in a circular list of 16 flags."""
    if all(flags):
        return len(flags)
    best = 0
    run = 0
    for flag in flags + flags:  # walking round twice sees every run that wraps past the end
        if flag:
            run += 1
            best = max(best, run)
        else:
            run = 0
    return best


def ring_of(pixels, x, y):
    return [pixels[y + dy][x + dx] for dx, dy in CIRCLE]


def is_corner(centre, ring, threshold, arc_length):
    bright = [value > centre + threshold for value in ring]
    dark = [value < centre - threshold for value in ring]
    return (longest_circular_run(bright) >= arc_length
            or longest_circular_run(dark) >= arc_length)


def sad_score(centre, ring, threshold):
    bright_sum = 0
    dark_sum = 0
    for value in ring:
        if value > centre + threshold:
            bright_sum += value - centre - threshold
        if value < centre - threshold:
            dark_sum += centre - value - threshold
    return max(bright_sum, dark_sum)


def max_threshold_score(centre, ring, threshold, arc_length):
    """The largest t' for which p is still a corner. p is a corner at ``threshold``; no pixel is
    a corner at t' = 255 (I_x > I_p + 255 is impossible for 8-bit values). Being a corner only
    gets harder as t' grows, so bisect between the two."""
    low, high = threshold, 255
    while high - low > 1:
        middle = (low + high) // 2
        if is_corner(centre, ring, middle, arc_length):
            low = middle
        else:
            high = middle
    return low


def naive_maps(image, threshold, arc_length, score, nms, nms_ties):
    """(candidate, score, corner) as lists of lists, H rows of W entries: the corner flag before
    NMS, the score and the corner flag after NMS, as :class:`cornerpipe.CornerMaps` names them."""
    pixels = image.tolist()
    height = len(pixels)
    width = len(pixels[0])
    candidate = [[False] * width for _ in range(height)]
    scores = [[0] * width for _ in range(height)]
    for y in range(3, height - 3):
        for x in range(3, width - 3):
            centre = pixels[y][x]
            ring = ring_of(pixels, x, y)
            if not is_corner(centre, ring, threshold, arc_length):
                continue
            candidate[y][x] = True
            if score == "sad":
                scores[y][x] = sad_score(centre, ring, threshold)
            elif score == "max-threshold":
                scores[y][x] = max_threshold_score(centre, ring, threshold, arc_length)
            else:
                raise AssertionError(score)

    corner = [[False] * width for _ in range(height)]
    half = nms // 2
    for y in range(height):
        for x in range(width):
            if not candidate[y][x]:
                continue
            alive = True
            for dy in range(-half, half + 1):
                for dx in range(-half, half + 1):
                    if dx == 0 and dy == 0:
                        continue
                    qx = x + dx
                    qy = y + dy
                    other = scores[qy][qx] if 0 <= qx < width and 0 <= qy < height else 0
                    if nms_ties == "keep":
                        alive = alive and scores[y][x] >= other
                    else:
                        alive = alive and scores[y][x] > other
            corner[y][x] = alive
    return candidate, scores, corner


def naive_corners(corner, scores):
    """The corners after NMS as (x, y, score) in raster order."""
    found = []
    for y, row in enumerate(corner):
        for x, alive in enumerate(row):
            if alive:
                found.append((x, y, scores[y][x]))
    return found
