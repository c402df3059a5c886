"""The detector rules of SPEC.md pinned by hand-made patches whose outcome is worked out here.

Most tests use a 7 x 7 patch: its only interior pixel is the centre (3, 3), whose 16 circle
pixels are set one by one in the spec's order (index 0 is the top pixel (0, -3), then clockwise).
Everything that is not on the circle is set to the centre value, so it is neither bright nor dark
and cannot help a wrong circle.
"""

import json

import numpy as np
import pytest

import cornerpipe
from naive import CIRCLE


def patch(centre, ring, fill=None):
    """7 x 7 uint8 patch: ``centre`` at (3, 3), ``ring[k]`` at circle pixel k."""
    assert len(ring) == 16
    image = np.full((7, 7), centre if fill is None else fill, dtype=np.uint8)
    image[3, 3] = centre
    for (dx, dy), value in zip(CIRCLE, ring):
        image[3 + dy, 3 + dx] = value
    return image


def ring_with(background, values):
    """16 circle values: ``background`` except ``values[k]`` at index k."""
    return [values.get(k, background) for k in range(16)]


def centre_result(image, threshold, **options):
    """(is corner, score) of the centre pixel of a 7 x 7 patch, checking nothing else is."""
    options.setdefault("nms", 0)
    maps = cornerpipe.corner_maps(image, threshold, **options)
    others = maps.candidate.copy()
    others[3, 3] = False
    assert not others.any(), "only (3, 3) is interior in a 7 x 7 image"
    assert not maps.score[others | ~maps.candidate].any(), "non-corners have score 0"
    return bool(maps.candidate[3, 3]), int(maps.score[3, 3])


def field(height, width, dots, background=200):
    """A ``background`` image with ``dots`` = {(x, y): value}."""
    image = np.full((height, width), background, dtype=np.uint8)
    for (x, y), value in dots.items():
        image[y, x] = value
    return image


def positions(mask):
    ys, xs = np.nonzero(mask)
    return sorted(zip(xs.tolist(), ys.tolist()))


# --- the bright / dark rule ------------------------------------------------------------------

def test_difference_equal_to_threshold_is_neither_bright_nor_dark():
    # Centre 100, t = 20: 120 is I_p + t exactly (not bright), 80 is I_p - t (not dark).
    assert centre_result(patch(100, [120] * 16), 20) == (False, 0)
    assert centre_result(patch(100, [80] * 16), 20) == (False, 0)
    # One more step makes all 16 bright (dark), each contributing 121 - 100 - 20 = 1.
    assert centre_result(patch(100, [121] * 16), 20) == (True, 16)
    assert centre_result(patch(100, [79] * 16), 20) == (True, 16)


def test_threshold_equality_with_max_threshold_score():
    # All 16 at margin 21: the largest t' still a corner is 20, so the score is 20 == t.
    assert centre_result(patch(100, [121] * 16), 20, score="max-threshold") == (True, 20)
    assert centre_result(patch(100, [121] * 16), 21, score="max-threshold") == (False, 0)


def test_no_eight_bit_wrap_around_bright():
    # Centre 250, t = 10: I_p + t = 260, which wraps to 4 in uint8; 255 is not > 260, so no
    # pixel is bright, and 255 is not < 240 either: no corner.
    assert centre_result(patch(250, [255] * 16), 10) == (False, 0)
    # 239 < 240 is dark: a genuine corner with score 16 * (250 - 239 - 10) = 16.
    assert centre_result(patch(250, [239] * 16), 10) == (True, 16)


def test_no_eight_bit_wrap_around_dark():
    # Centre 5, t = 10: I_p - t = -5 (251 with wrap-around); 0 is not < -5: no corner.
    assert centre_result(patch(5, [0] * 16), 10) == (False, 0)
    # 16 > 15 is bright: score 16 * (16 - 5 - 10) = 16.
    assert centre_result(patch(5, [16] * 16), 10) == (True, 16)


def test_extreme_scores_fit_their_bit_widths():
    # Centre 0, all 16 at 255, t = 0: sad = 16 * 255 = 4080 (< 4096, 12 bits);
    # max-threshold = 255 - 1 = 254 (8 bits).
    image = patch(0, [255] * 16)
    assert centre_result(image, 0) == (True, 4080)
    assert centre_result(image, 0, score="max-threshold") == (True, 254)
    # t = 254 is the last threshold at which 255 > 0 + t: each term is 1.
    assert centre_result(image, 254) == (True, 16)
    assert centre_result(image, 255) == (False, 0)
    # The dark mirror: centre 255, ring 0.
    assert centre_result(patch(255, [0] * 16), 0) == (True, 4080)
    assert centre_result(patch(255, [0] * 16), 0, score="max-threshold") == (True, 254)


# --- the arc (segment) test ------------------------------------------------------------------

@pytest.mark.parametrize("arc_length", [9, 12, 16])
@pytest.mark.parametrize("polarity", ["bright", "dark"])
@pytest.mark.parametrize("start", range(16))
def test_arc_of_exactly_n_versus_n_minus_one(arc_length, polarity, start):
    # Centre 100, t = 20; the arc pixels are 150 (bright) or 50 (dark), margin 50, each worth
    # 50 - 20 = 30 in the sad score; the others are 100 (neutral).
    value = 150 if polarity == "bright" else 50

    def arc(length):
        return ring_with(100, {(start + k) % 16: value for k in range(length)})

    assert centre_result(patch(100, arc(arc_length)), 20, arc_length=arc_length) == (
        True, 30 * arc_length)
    assert centre_result(patch(100, arc(arc_length - 1)), 20, arc_length=arc_length) == (
        False, 0)


def test_longer_arc_is_a_corner_at_every_shorter_arc_length():
    # 12 contiguous bright pixels: a corner for n = 9..12, not for n = 13..16.
    image = patch(100, ring_with(100, dict.fromkeys(range(12), 150)))
    for n in range(9, 17):
        assert centre_result(image, 20, arc_length=n)[0] == (n <= 12), n


def test_arc_wrapping_past_pixel_16_back_to_pixel_1():
    # Spec pixels 13..16 and 1..5 (indices 12..15 and 0..4) bright: 9 contiguous pixels only
    # when the circle is read circularly; in index order they are runs of 5 and 4.
    bright = [12, 13, 14, 15, 0, 1, 2, 3, 4]
    image = patch(100, ring_with(100, dict.fromkeys(bright, 150)))
    assert centre_result(image, 20) == (True, 9 * 30)
    # Drop pixel 1 (index 0): runs of 4 and 4 remain, no corner.
    image = patch(100, ring_with(100, {k: 150 for k in bright if k != 0}))
    assert centre_result(image, 20) == (False, 0)


def test_many_bright_pixels_but_no_contiguous_arc():
    # 14 bright pixels, with indices 8 and 15 neutral: the runs are 0..7 (8 long) and 9..14
    # (6 long), so there is no arc of 9 at all.
    image = patch(100, ring_with(150, {8: 100, 15: 100}))
    assert centre_result(image, 20) == (False, 0)
    # With only index 8 neutral, 9..15 + 0..7 is a circular run of 15: a corner, 15 * 30.
    image = patch(100, ring_with(150, {8: 100}))
    assert centre_result(image, 20) == (True, 15 * 30)


def test_mixed_polarity_arc_is_not_a_corner():
    # 5 bright then 4 dark: 9 contiguous pixels that differ from the centre, but not all of one
    # kind. The bright run is 5 and the dark run is 4: no corner.
    values = dict.fromkeys(range(5), 150)
    values.update(dict.fromkeys(range(5, 9), 50))
    assert centre_result(patch(100, ring_with(100, values)), 20) == (False, 0)


def test_only_circle_pixels_count():
    # Every pixel of the 7 x 7 patch except the circle is 255, far brighter than the centre;
    # the circle itself is neutral: no corner.
    assert centre_result(patch(100, [100] * 16, fill=255), 20) == (False, 0)
    assert centre_result(patch(100, [100] * 16, fill=0), 20) == (False, 0)


# --- the border ------------------------------------------------------------------------------

# A 17-wide, 12-high image of 200 with one pixel 0: that pixel sees 16 bright circle pixels (a
# corner with any n), while any other pixel sees at most one dark pixel (not a corner).
# Interior: 3 <= x < 17 - 3 = 14, 3 <= y < 12 - 3 = 9.
@pytest.mark.parametrize("x, y, inside", [
    (2, 6, False), (3, 6, True), (13, 6, True), (14, 6, False), (16, 6, False), (0, 6, False),
    (8, 2, False), (8, 3, True), (8, 8, True), (8, 9, False), (8, 11, False), (8, 0, False),
    (2, 2, False), (14, 9, False), (3, 3, True), (13, 8, True),
])
@pytest.mark.parametrize("preset", ["kraft2008", "opencv"])
def test_border_pixels_are_never_corners(x, y, inside, preset):
    image = field(12, 17, {(x, y): 0})
    for nms in (0, None):
        maps = cornerpipe.corner_maps(image, 20, preset=preset, arc_length=16, nms=nms)
        expected = [(x, y)] if inside else []
        assert positions(maps.candidate) == expected
        assert positions(maps.corner) == expected
        assert positions(maps.score) == expected
    corners = cornerpipe.detect(image, 20, preset=preset)
    assert list(zip(corners.x.tolist(), corners.y.tolist())) == ([(x, y)] if inside else [])


# --- the sad score ---------------------------------------------------------------------------

def test_sad_sums_over_all_bright_pixels_not_only_the_arc():
    # Centre 100, t = 20. Indices 0..8: 150, each 150 - 100 - 20 = 30, the 9-arc: 270.
    # Index 12: 180, an isolated bright pixel off the arc: 180 - 100 - 20 = 60.
    # Index 10: 50, dark: 100 - 50 - 20 = 30 in the dark sum.
    # Bright sum 270 + 60 = 330 beats dark sum 30: V = 330 (an arc-only sum would give 270).
    values = dict.fromkeys(range(9), 150)
    values.update({12: 180, 10: 50})
    assert centre_result(patch(100, ring_with(100, values)), 20) == (True, 330)


def test_sad_dark_sum_beats_bright_sum():
    # Centre 100, t = 10. Indices 0..8: 60, dark, each 100 - 60 - 10 = 30: dark sum 270.
    # Indices 10 and 13: 130, bright, each 130 - 100 - 10 = 20: bright sum 40.
    # V = max(40, 270) = 270 (not 40, not 310).
    values = dict.fromkeys(range(9), 60)
    values.update({10: 130, 13: 130})
    assert centre_result(patch(100, ring_with(100, values)), 10) == (True, 270)


def test_sad_is_the_larger_sum_even_against_the_arc_polarity():
    # Centre 100, t = 10. A dark arc 0..8 of 80: each 100 - 80 - 10 = 10, dark sum 90.
    # Indices 10 and 13: 200, bright, each 200 - 100 - 10 = 90: bright sum 180.
    # The corner is dark, but V = max(180, 90) = 180.
    values = dict.fromkeys(range(9), 80)
    values.update({10: 200, 13: 200})
    assert centre_result(patch(100, ring_with(100, values)), 10) == (True, 180)


# --- the max-threshold score -----------------------------------------------------------------

# Centre 100; margins (I_x - I_p) by index: 0 -> 20, 1..9 -> 30 40 50 60 70 60 50 40 35, the
# rest 0. Arcs of 9 entirely bright: 0..8 (smallest margin 20) and 1..9 (smallest margin 30);
# every other arc holds a margin-0 pixel. So the score is 30 - 1 = 29, for any t <= 29.
MARGINS = {0: 20, 1: 30, 2: 40, 3: 50, 4: 60, 5: 70, 6: 60, 7: 50, 8: 40, 9: 35}


@pytest.mark.parametrize("sign", [1, -1])
def test_max_threshold_score_by_hand(sign):
    centre = 100 if sign == 1 else 150  # the dark mirror: I_x = I_p - margin
    image = patch(centre, ring_with(centre, {k: centre + sign * m for k, m in MARGINS.items()}))
    for t in (0, 10, 29):
        assert centre_result(image, t, score="max-threshold") == (True, 29)
        assert centre_result(image, t, preset="opencv", nms=0) == (True, 29)
    # 29 is the largest threshold at which the centre is a corner:
    assert centre_result(image, 30, score="max-threshold") == (False, 0)
    # With n = 10 the only full arc is 0..9, smallest margin 20: score 19.
    assert centre_result(image, 10, score="max-threshold", arc_length=10) == (True, 19)
    assert centre_result(image, 19, score="max-threshold", arc_length=10) == (True, 19)
    assert centre_result(image, 20, score="max-threshold", arc_length=10) == (False, 0)
    # The same patch with sad at t = 10: (20+30+40+50+60+70+60+50+40+35) - 10 * 10 = 355.
    assert centre_result(image, 10, score="sad") == (True, 355)


# --- non-maximum suppression -----------------------------------------------------------------

# Two dots on a 200 background (13 wide and 11 high with the first dot at (5, 5), or 15 x 13 with
# it at (6, 6)). A dot of value v sees 16 bright circle pixels, sad score 16 * (200 - v - 20) at
# t = 20, unless the other dot lies on its circle (offset (2, 2) and the like, the only circle
# offsets within a 5 x 5 window): the other dot (0 or 10) is then neutral for it
# (|0 - 10| < 20), leaving 15 bright pixels. Every other pixel sees at most two dark pixels and
# is no corner.
ON_CIRCLE = {(dx, dy) for dx, dy in CIRCLE}


def dot_score(value, offset):
    return (16 - (offset in ON_CIRCLE)) * (200 - value - 20)


@pytest.mark.parametrize("offset", [(1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2), (2, 1),
                                    (-1, 2), (2, 2), (-2, 2), (3, 0), (2, 3)])
@pytest.mark.parametrize("nms", [3, 5])
@pytest.mark.parametrize("ties", ["keep", "suppress"])
def test_nms_equal_scores(offset, nms, ties):
    dx, dy = offset
    first, second = (6, 6), (6 + dx, 6 + dy)
    image = field(13, 15, {first: 0, second: 0})
    maps = cornerpipe.corner_maps(image, 20, nms=nms, nms_ties=ties)
    assert positions(maps.candidate) == sorted([first, second])
    score = dot_score(0, offset)
    assert maps.score[6, 6] == maps.score[6 + dy, 6 + dx] == score
    in_window = max(abs(dx), abs(dy)) <= nms // 2
    # keep: V_p >= V_q for all q, so equal neighbours both stay; suppress: V_p > V_q, so both
    # go - unless the other is outside the window.
    survive = ties == "keep" or not in_window
    assert positions(maps.corner) == (sorted([first, second]) if survive else [])


@pytest.mark.parametrize("ties", ["keep", "suppress"])
def test_nms_equal_scores_max_threshold(ties):
    # Adjacent dots of 0 on 200: all 16 margins 200, score 199 for both.
    image = field(11, 13, {(5, 5): 0, (6, 5): 0})
    maps = cornerpipe.corner_maps(image, 20, preset="opencv", nms_ties=ties)
    assert maps.score[5, 5] == maps.score[5, 6] == 199
    assert positions(maps.corner) == ([(5, 5), (6, 5)] if ties == "keep" else [])


@pytest.mark.parametrize("offset", [(2, 0), (0, 2), (2, 1), (-2, -1), (2, -2), (-1, -2)])
@pytest.mark.parametrize("ties", ["keep", "suppress"])
def test_nms_5x5_suppresses_a_neighbour_at_distance_2_but_3x3_does_not(offset, ties):
    dx, dy = offset
    strong, weak = (5, 5), (5 + dx, 5 + dy)
    image = field(11, 13, {strong: 0, weak: 10})
    maps5 = cornerpipe.corner_maps(image, 20, nms=5, nms_ties=ties)
    maps3 = cornerpipe.corner_maps(image, 20, nms=3, nms_ties=ties)
    assert maps5.score[5, 5] == dot_score(0, offset) > maps5.score[5 + dy, 5 + dx] == dot_score(
        10, offset)
    assert positions(maps5.corner) == [strong]
    assert positions(maps3.corner) == sorted([strong, weak])


@pytest.mark.parametrize("preset", ["kraft2008", "opencv"])
def test_nms_0_keeps_every_corner(preset):
    image = field(11, 13, {(5, 5): 0, (6, 5): 0, (7, 6): 10, (5, 7): 30})
    maps = cornerpipe.corner_maps(image, 20, preset=preset, nms=0, nms_ties="suppress")
    assert positions(maps.candidate) == [(5, 5), (5, 7), (6, 5), (7, 6)]
    assert np.array_equal(maps.corner, maps.candidate)
    with_nms = cornerpipe.corner_maps(image, 20, preset=preset, nms_ties="suppress")
    assert with_nms.corner.sum() < maps.corner.sum()  # so nms=0 did turn something off


def test_nms_window_is_centred():
    # A weaker corner two pixels left of a stronger one is suppressed in 5 x 5 exactly like one
    # two pixels right; one three pixels away is not (see test_nms_equal_scores for 3 x 3).
    for dx in (-2, 2):
        image = field(11, 15, {(7, 5): 0, (7 + dx, 5): 10})
        assert positions(cornerpipe.corner_maps(image, 20).corner) == [(7, 5)]
    for dx in (-3, 3):
        image = field(11, 15, {(7, 5): 0, (7 + dx, 5): 10})
        corners = positions(cornerpipe.corner_maps(image, 20).corner)
        assert corners == sorted([(7, 5), (7 + dx, 5)])


# --- the per-pixel maps ----------------------------------------------------------------------

def test_corner_maps_by_hand():
    # Dot 0 at (5, 5) and dot 10 at (7, 5) on 200, t = 20, kraft2008 (sad, 5 x 5, keep):
    # scores 16 * 180 = 2880 and 16 * 170 = 2720; within one 5 x 5 window, so only (5, 5)
    # survives.
    image = field(11, 13, {(5, 5): 0, (7, 5): 10})
    maps = cornerpipe.corner_maps(image, 20)
    assert maps.candidate.shape == maps.score.shape == maps.corner.shape == (11, 13)
    assert maps.candidate.dtype == bool and maps.corner.dtype == bool
    assert np.issubdtype(maps.score.dtype, np.integer)
    assert positions(maps.candidate) == [(5, 5), (7, 5)]
    expected_score = np.zeros((11, 13), dtype=np.int64)
    expected_score[5, 5] = 2880
    expected_score[5, 7] = 2720
    assert np.array_equal(maps.score, expected_score)
    # (8, 5) has dot (5, 5) on its circle (offset (-3, 0)): one dark pixel worth 180 to a sum,
    # but it is no corner, so its score is 0.
    assert maps.score[5, 8] == 0 and not maps.candidate[5, 8]
    assert positions(maps.corner) == [(5, 5)]
    assert maps.params == cornerpipe.DetectorParams(
        20, cornerpipe.DetectorOptions(9, "sad", 5, "keep", "kraft2008"))
    # detect() is the corner list of the same maps.
    corners = cornerpipe.detect(image, 20)
    assert corners == maps.corners()
    assert (corners.x.tolist(), corners.y.tolist(), corners.score.tolist()) == ([5], [5], [2880])
    # With 3 x 3 both survive; candidate and score maps do not depend on NMS.
    maps3 = cornerpipe.corner_maps(image, 20, nms=3)
    assert positions(maps3.corner) == [(5, 5), (7, 5)]
    assert np.array_equal(maps3.candidate, maps.candidate)
    assert np.array_equal(maps3.score, maps.score)


@pytest.mark.parametrize("backend", ["cpu", "reference"])
def test_survivor_is_the_corner_map_with_a_deprecation_warning(backend):
    # The maps' old name for the flag after NMS still reads it, and says what it is now.
    maps = cornerpipe.corner_maps(field(11, 13, {(5, 5): 0, (7, 5): 10}), 20, backend=backend)
    with pytest.warns(DeprecationWarning, match=r"CornerMaps\.corner .*CornerMaps\.candidate"):
        survivor = maps.survivor
    assert survivor is maps.corner
    assert positions(survivor) == [(5, 5)] != positions(maps.candidate)


# --- the corner list -------------------------------------------------------------------------

# Four isolated dots (19 wide, 18 high), given out of raster order; each scores 2880 at t = 20
# and none is within another's 5 x 5 window or on another's circle.
DOTS = [(12, 8), (3, 14), (10, 3), (4, 8)]
RASTER = [(10, 3), (4, 8), (12, 8), (3, 14)]


def test_corners_in_raster_order():
    image = field(18, 19, dict.fromkeys(DOTS, 0))
    corners = cornerpipe.detect(image, 20)
    assert len(corners) == 4
    assert list(zip(corners.x.tolist(), corners.y.tolist())) == RASTER
    assert corners.score.tolist() == [2880] * 4
    assert (corners.width, corners.height) == (19, 18)
    for array in (corners.x, corners.y, corners.score):
        assert np.issubdtype(array.dtype, np.integer)


def test_to_dict_matches_the_spec_json_form():
    image = field(18, 19, dict.fromkeys(DOTS, 0))
    corners = cornerpipe.detect(image, 20)
    record = corners.to_dict()
    assert list(record) == ["width", "height", "params", "corners"]
    assert record["width"] == 19 and record["height"] == 18
    params = record["params"]
    assert {key: params[key] for key in ("threshold", "arc_length", "score", "nms", "nms_ties")} \
        == {"threshold": 20, "arc_length": 9, "score": "sad", "nms": 5, "nms_ties": "keep"}
    assert record["corners"] == [{"x": x, "y": y, "score": 2880} for x, y in RASTER]
    for entry in record["corners"]:
        assert list(entry) == ["x", "y", "score"]
        assert all(type(value) is int for value in entry.values())  # plain ints, JSON-ready
    assert json.loads(json.dumps(record)) == record

    named = corners.to_dict("dots.png")
    assert list(named) == ["image", "width", "height", "params", "corners"]
    assert named["image"] == "dots.png"
    assert {k: v for k, v in named.items() if k != "image"} == record


def test_to_dict_with_no_corners():
    record = cornerpipe.detect(np.full((9, 8), 7, dtype=np.uint8), 0).to_dict()
    assert (record["width"], record["height"], record["corners"]) == (8, 9, [])
