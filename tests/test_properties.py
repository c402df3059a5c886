"""Property tests: the package against the naive per-pixel reading of the spec (tests/naive.py).

Images are low-contrast noise with structured shapes stamped on it (rectangles, dots, lines and
random patches), so that corners of both polarities, long arcs and NMS neighbours do occur.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import cornerpipe
from naive import PRESETS, naive_corners, naive_maps

SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def images(draw):
    height = draw(st.integers(7, 64))
    width = draw(st.integers(7, 64))
    base = draw(st.integers(0, 255))
    amplitude = draw(st.integers(0, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    noise = np.random.default_rng(seed).integers(-amplitude, amplitude + 1, (height, width))
    image = np.clip(base + noise, 0, 255).astype(np.uint8)

    value = st.integers(0, 255)
    x = st.integers(-3, width + 2)
    y = st.integers(-3, height + 2)
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["rectangle", "dot", "line", "patch"]))
        if kind == "rectangle":
            x0, x1 = sorted((draw(x), draw(x)))
            y0, y1 = sorted((draw(y), draw(y)))
            image[max(y0, 0):max(y1, 0) + 1, max(x0, 0):max(x1, 0) + 1] = draw(value)
        elif kind == "dot":
            image[draw(st.integers(0, height - 1)), draw(st.integers(0, width - 1))] = draw(value)
        elif kind == "line":  # a diagonal line, one pixel thick
            x0, y0, length = draw(x), draw(y), draw(st.integers(1, 40))
            step = draw(st.sampled_from([-1, 1]))
            shade = draw(value)
            for k in range(length):
                if 0 <= y0 + k < height and 0 <= x0 + step * k < width:
                    image[y0 + k, x0 + step * k] = shade
        else:  # a small patch of arbitrary pixels
            size = draw(st.integers(3, 9))
            stamp = draw(arrays(np.uint8, (size, size), elements=value))
            top = draw(st.integers(0, max(height - size, 0)))
            left = draw(st.integers(0, max(width - size, 0)))
            block = image[top:top + size, left:left + size]
            block[...] = stamp[:block.shape[0], :block.shape[1]]
    return image


thresholds = st.one_of(st.integers(0, 255), st.integers(0, 40))
overrides = st.fixed_dictionaries({}, optional={
    "arc_length": st.integers(9, 16),
    "score": st.sampled_from(["sad", "max-threshold"]),
    "nms": st.sampled_from([0, 3, 5]),
    "nms_ties": st.sampled_from(["keep", "suppress"]),
})


def effective(preset, options):
    """The parameters the spec says apply: the preset's, overridden by explicit ones."""
    params = dict(PRESETS[preset])
    params.update(options)
    return params


def check_against_naive(image, threshold, preset, options):
    params = effective(preset, options)
    maps = cornerpipe.corner_maps(image, threshold, preset=preset, **options)
    assert maps.params.to_dict() == dict(threshold=threshold, preset=preset, **params)

    candidate, score, corner = naive_maps(image, threshold, **params)
    assert np.array_equal(maps.candidate, np.array(candidate, dtype=bool))
    assert np.array_equal(maps.score, np.array(score, dtype=np.int64))
    assert np.array_equal(maps.corner, np.array(corner, dtype=bool))

    corners = cornerpipe.detect(image, threshold, preset=preset, **options)
    got = list(zip(corners.x.tolist(), corners.y.tolist(), corners.score.tolist()))
    assert got == naive_corners(corner, score)
    assert (corners.width, corners.height) == (image.shape[1], image.shape[0])
    return maps


@SETTINGS
@given(image=images(), threshold=thresholds, preset=st.sampled_from(sorted(PRESETS)),
       options=overrides)
def test_maps_equal_naive(image, threshold, preset, options):
    check_against_naive(image, threshold, preset, options)


@SETTINGS
@given(image=images(), threshold=st.integers(0, 40), preset=st.sampled_from(sorted(PRESETS)),
       options=st.fixed_dictionaries({
           "arc_length": st.integers(9, 16),
           "score": st.sampled_from(["sad", "max-threshold"]),
           "nms": st.sampled_from([0, 3, 5]),
           "nms_ties": st.sampled_from(["keep", "suppress"]),
       }))
def test_explicit_keywords_override_the_preset(image, threshold, preset, options):
    # Every parameter given explicitly: the preset must not matter at all.
    maps = check_against_naive(image, threshold, preset, options)
    other = "opencv" if preset == "kraft2008" else "kraft2008"
    assert maps.equals(cornerpipe.corner_maps(image, threshold, preset=other, **options))


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_real_image_crops_equal_naive(real_images, preset):
    # A 48 x 64 crop of every real image, at a threshold where all of them have corners.
    for name, pixels in real_images:
        crop = np.ascontiguousarray(pixels[200:248, 300:364])
        maps = check_against_naive(crop, 12, preset, {})
        assert maps.candidate.any(), name


def test_overrides_that_are_falsy_or_equal_to_the_default_still_apply():
    # nms=0 must not be mistaken for "not given" (a classic `nms or default` slip).
    image = np.full((20, 20), 200, dtype=np.uint8)
    image[8, 8] = image[8, 9] = 0  # two adjacent corners of equal score
    maps = cornerpipe.corner_maps(image, 20, preset="opencv", nms=0)
    assert maps.params.nms == 0 and maps.params.score == "max-threshold"
    assert int(maps.corner.sum()) == 2  # with the preset's 3 x 3 suppress ties: 0
    assert int(cornerpipe.corner_maps(image, 20, preset="opencv").corner.sum()) == 0
    maps = cornerpipe.corner_maps(image, 0, preset="kraft2008", nms_ties="suppress", nms=3)
    assert maps.params.threshold == 0
    assert (maps.params.nms, maps.params.nms_ties, maps.params.score) == (3, "suppress", "sad")


def test_generated_images_have_corners():
    # Guard against a strategy that makes the properties vacuous: across many drawn images,
    # a good share of the examples at a low threshold have corners and some of them lose
    # corners to NMS. Derandomized, the draws still differ from one process to another:
    # Hypothesis mixes in the constants of the modules the process has imported (60 draws
    # gave 32 pictures with candidates alone and 19 in the suite), hence as many draws as
    # the properties make and a guard of a quarter.
    drawn = []

    @settings(max_examples=150, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(image=images())
    def collect(image):
        maps = cornerpipe.corner_maps(image, 10, preset="opencv")
        drawn.append((int(maps.candidate.sum()), int(maps.corner.sum())))

    collect()
    with_candidates = sum(1 for candidates, _ in drawn if candidates)
    assert with_candidates >= len(drawn) // 4, drawn
    assert any(corners < candidates for candidates, corners in drawn), drawn
