"""The cpu backend (cornerpipe.cpu) against the golden model, bit for bit: every map
(candidate, the corner flag before NMS; score; corner, after NMS) and the corner list, on
random images with random parameters and on every gray image scikit-image ships, on one thread
and cut into bands.

The tunables are set where they are read, in cornerpipe.cpu.driver (see patched)."""

import contextlib
import dataclasses
import functools
import inspect
import json
import multiprocessing
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
import skimage.data
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cornerpipe
from cornerpipe import cpu, spec
from cornerpipe.cpu import driver, kernel
from cornerpipe.model import reference_maps
from real_images import GRAY_IMAGES, gray_image
from support import only_error, run

SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: Every 2-D gray uint8 image in scikit-image's data (the non-square ones too), and astronaut
#: in gray.
GRAY_IMAGE_NAMES = tuple(sorted(GRAY_IMAGES))


@contextlib.contextmanager
def patched(**settings):
    """cornerpipe.cpu.driver's tunables changed for the duration (it reads them at every call;
    cornerpipe.cpu only re-exports their values)."""
    saved = {name: getattr(driver, name) for name in settings}
    for name, value in settings.items():
        setattr(driver, name, value)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(driver, name, value)


def bands(threads, per_thread=driver.BANDS_PER_THREAD, min_rows=driver.MIN_BAND_ROWS):
    """Run every image, however small, on ``threads`` threads, cut into ``threads *
    per_thread`` bands of at least ``min_rows`` rows."""
    return patched(THREADS=threads, PARALLEL_MIN_PIXELS=0, BANDS_PER_THREAD=per_thread,
                   MIN_BAND_ROWS=min_rows)


def assert_same(image, params, reference=None):
    """cpu_maps and cpu_corners equal the golden model's maps and corners."""
    reference = reference_maps(image, params) if reference is None else reference
    maps = cpu.cpu_maps(image, params)
    for name in ("candidate", "score", "corner"):
        got, expected = getattr(maps, name), getattr(reference, name)
        assert got.dtype == expected.dtype and got.shape == expected.shape, name
        mismatch = np.argwhere(got != expected)
        assert not len(mismatch), (f"{name} differs at {len(mismatch)} pixels, first (y, x) "
                                   f"{tuple(mismatch[0])}: {got[tuple(mismatch[0])]} instead "
                                   f"of {expected[tuple(mismatch[0])]} ({params.describe()})")
    corners = cpu.cpu_corners(image, params)
    assert corners == reference.corners(), params.describe()
    for name in ("x", "y", "score"):
        assert getattr(corners, name).dtype == np.int32, name


# --- random images -------------------------------------------------------------------------

@st.composite
def images(draw):
    """Noise around a base level with shapes stamped on it, so that corners of both
    polarities, long arcs, equal neighbouring scores and the border all occur."""
    height = draw(st.integers(7, 64))
    width = draw(st.integers(7, 64))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    base = draw(st.integers(0, 255))
    amplitude = draw(st.sampled_from([0, 3, 12, 60]))
    image = np.clip(base + rng.integers(-amplitude, amplitude + 1, (height, width)), 0, 255)
    for _ in range(draw(st.integers(0, 8))):
        kind = draw(st.sampled_from(["rectangle", "dot", "patch", "saturated"]))
        x0, y0 = rng.integers(-3, width), rng.integers(-3, height)
        x1, y1 = x0 + rng.integers(1, 16), y0 + rng.integers(1, 16)
        window = (slice(max(y0, 0), max(y1, 0)), slice(max(x0, 0), max(x1, 0)))
        if kind == "rectangle":
            image[window] = rng.integers(0, 256)
        elif kind == "dot":
            image[rng.integers(0, height), rng.integers(0, width)] = rng.integers(0, 256)
        elif kind == "patch":
            block = image[window]
            block[...] = rng.integers(0, 256, block.shape)
        else:  # near the ends of the range, where I_p + t and I_p - t leave 0..255
            block = image[window]
            block[...] = rng.choice([0, 1, 2, 253, 254, 255], block.shape)
    return image.astype(np.uint8)


parameters = st.builds(
    lambda threshold, preset, overrides: spec.resolve_params(threshold, preset, **overrides),
    st.one_of(st.integers(0, 255), st.integers(0, 40)),
    st.sampled_from(sorted(spec.PRESETS)),
    st.fixed_dictionaries({}, optional={"arc_length": st.integers(9, 16),
                                        "score": st.sampled_from(spec.SCORES),
                                        "nms": st.sampled_from(spec.NMS_SIZES),
                                        "nms_ties": st.sampled_from(spec.NMS_TIES)}))


@SETTINGS
@given(image=images(), params=parameters)
def test_random_images_on_one_thread(image, params):
    with bands(1):
        assert_same(image, params)


@SETTINGS
@given(image=images(), params=parameters, threads=st.integers(2, 3),
       per_thread=st.integers(1, 4), min_rows=st.integers(1, 5))
def test_random_images_cut_into_bands(image, params, threads, per_thread, min_rows):
    # Bands as thin as one row: each one scores the rows around it that its NMS looks at.
    with bands(threads, per_thread, min_rows):
        assert_same(image, params)


@pytest.mark.parametrize("width", [7, 8, 37, 38, 39, 40, 45, 69, 70, 71, 102, 103])
@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
def test_widths_around_the_block_size(width, preset):
    # The kernel works on blocks of 32 pixels (BLOCK): images narrower than a block are padded,
    # and a row's last block overlaps the one before it.
    assert cpu.BLOCK == 32
    rng = np.random.default_rng(width)
    image = rng.integers(0, 256, (23, width)).astype(np.uint8)
    image[rng.random(image.shape) < 0.5] = 128
    for threshold in (10, 40):
        params = spec.resolve_params(threshold, preset)
        assert reference_maps(image, params).candidate.any() or width < 12
        assert_same(image, params)


@pytest.mark.parametrize("threads", [1, 3])
def test_more_corners_than_the_first_output_room(threads):
    # Noise at t = 0 makes a corner of about every third pixel, more than the room first made
    # for them (OUTPUT_SHARE): the kernel runs again with room for a corner at every pixel.
    image = np.random.default_rng(5).integers(0, 256, (120, 90)).astype(np.uint8)
    params = spec.resolve_params(0, "opencv", nms=0)
    assert reference_maps(image, params).candidate.mean() > 1 / driver.OUTPUT_SHARE
    with bands(threads, per_thread=2, min_rows=4):
        assert_same(image, params)
    # And with hardly any room first, for ordinary images and parameters too.
    with bands(threads, per_thread=2, min_rows=4), patched(OUTPUT_SHARE=1000):
        assert_same(gray_image("coins"), spec.resolve_params(20, "kraft2008"))
        assert_same(image, spec.resolve_params(30, "opencv"))


def test_all_sixteen_bright_or_dark():
    # A run of all 16 circle pixels: the wrap-around sum counts them twice and must still say
    # corner, with the right scores.
    image = np.full((9, 40), 100, dtype=np.uint8)
    image[4, 10] = 20   # all 16 brighter
    image[4, 20] = 250  # all 16 darker
    for params in (spec.resolve_params(30, preset, arc_length=n, nms=0)
                   for preset in spec.PRESETS for n in (9, 16)):
        assert_same(image, params)
        assert cpu.cpu_maps(image, params).candidate[4, [10, 20]].all()


# --- real images -----------------------------------------------------------------------------

@functools.cache
def real_reference(name, threshold, preset, arc_length):
    """The golden model's maps without NMS; NMS is applied per test with the spec's rule."""
    return reference_maps(gray_image(name),
                          spec.resolve_params(threshold, preset, arc_length=arc_length, nms=0))


def test_real_image_set():
    shapes = {name: gray_image(name).shape for name in GRAY_IMAGE_NAMES}
    assert shapes["coins"] == (303, 384) and shapes["page"] == (191, 384)
    assert shapes["text"] == (172, 448) and shapes["cell"] == (660, 550)
    # Nothing ships that the set leaves out: every other loader gives something else than a
    # 2-D uint8 picture, or needs a file the wheel does not ship, for which scikit-image skips
    # the test that asked (it would download it); any other failure of a loader fails here.
    for name in skimage.data.__all__:
        if name in GRAY_IMAGE_NAMES or name in ("astronaut", "download_all", "data_dir",
                                                "file_hash", "lfw_subset"):
            continue
        try:
            data = getattr(skimage.data, name)()
        except pytest.skip.Exception as skipped:
            assert str(skipped).startswith("Unable to download "), (name, str(skipped))
            continue
        assert not (isinstance(data, np.ndarray) and data.ndim == 2
                    and data.dtype == np.uint8), name


@pytest.mark.parametrize("arc_length", [9, 12])
@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
@pytest.mark.parametrize("name", GRAY_IMAGE_NAMES)
def test_real_images(name, preset, arc_length):
    image = gray_image(name)
    # At t = 5 even the faint cell image has corners (the checkerboard's square ones have no
    # arc of 12); at 30 the busy images still have many.
    for threshold in (5, 30):
        base = real_reference(name, threshold, preset, arc_length)
        assert (base.candidate.any() or threshold > 5
                or (name, arc_length) == ("checkerboard", 12)), "a vacuous comparison"
        for nms in spec.NMS_SIZES:
            params = spec.resolve_params(threshold, preset, arc_length=arc_length, nms=nms)
            corner = spec.non_max_suppression(base.score, base.candidate, nms, params.nms_ties)
            reference = dataclasses.replace(base, corner=corner, params=params)
            assert_same(image, params, reference)


@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
def test_real_images_on_many_threads(preset):
    # More threads than cores, and many bands: the bands still meet without a seam.
    with bands(4, per_thread=4, min_rows=8):
        for name in ("camera", "coins", "text"):
            assert_same(gray_image(name), spec.resolve_params(20, preset))


@pytest.mark.parametrize("preset", sorted(spec.PRESETS))
def test_full_hd_frame(preset):
    # By default a 1920 x 1080 frame runs on every core (when there are several).
    assert driver.PARALLEL_MIN_PIXELS <= 1920 * 1080
    tiles = [gray_image(name) for name in ("camera", "astronaut", "grass", "brick")]
    frame = np.vstack([np.hstack(tiles)[:, :1920]] * 3)[:1080]
    assert_same(frame, spec.resolve_params(25, preset))


# --- inputs and calls -------------------------------------------------------------------------

def test_any_memory_layout():
    image = np.asarray(gray_image("coins"))
    params = spec.resolve_params(25, "opencv")
    expected = reference_maps(image, params)
    writable = image.copy()
    fortran = np.asfortranarray(image)
    strided = np.ascontiguousarray(np.repeat(image, 2, axis=1))[:, ::2]
    for variant in (writable, fortran, strided, image):
        assert cpu.cpu_corners(variant, params) == expected.corners()
    assert np.array_equal(writable, image)  # the input is left alone


def test_public_api_defaults_to_cpu():
    for function in (cornerpipe.detect, cornerpipe.corner_maps):
        assert inspect.signature(function).parameters["backend"].default == "cpu"
    image = gray_image("camera")
    for preset in spec.PRESETS:
        cpu_maps = cornerpipe.corner_maps(image, 30, preset=preset)
        reference = cornerpipe.corner_maps(image, 30, preset=preset, backend="reference")
        assert cpu_maps.equals(reference)
        assert (cornerpipe.detect(image, 30, preset=preset)
                == cornerpipe.detect(image, 30, preset=preset, backend="reference"))


def test_repeated_parameters_are_still_checked():
    image = gray_image("camera")
    assert cornerpipe.detect(image, 35).params.threshold == 35
    for bad in (35.0, True, np.float64(35)):
        with pytest.raises(spec.ParameterError, match="threshold must be an integer"):
            cornerpipe.detect(image, bad)
    with pytest.raises(ValueError, match="nms must be one of 0, 3, 5, not"):
        cornerpipe.detect(image, 35, nms=[3])


def test_concurrent_calls():
    images = [gray_image(name) for name in ("camera", "coins", "moon", "text")] * 3
    params = spec.resolve_params(20, "opencv")
    expected = [reference_maps(image, params).corners() for image in images[:4]] * 3
    results = [None] * len(images)

    def work(k):
        results[k] = cpu.cpu_corners(images[k], params)

    # Each call cut into bands that helper threads share out.
    with bands(2, per_thread=4, min_rows=16):
        threads = [threading.Thread(target=work, args=(k,)) for k in range(len(images))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert results == expected


def _count_in_child(threshold):
    with bands(2, per_thread=4, min_rows=16):
        return len(cornerpipe.detect(gray_image("camera"), threshold))


def test_forked_child_detects():
    # The helper threads do not survive fork(): a child must not wait for its parent's.
    with bands(2, per_thread=4, min_rows=16):
        expected = len(cornerpipe.detect(gray_image("camera"), 20))
    with multiprocessing.get_context("fork").Pool(1) as pool:
        count = pool.apply_async(_count_in_child, (20,)).get(timeout=120)
    assert count == expected


# --- the package -----------------------------------------------------------------------------

def test_the_tunables_take_effect(monkeypatch):
    # What patched() sets is what the driver reads: the bands an image is cut into, and the
    # room first made for its corners, follow.
    runs = []

    def detect_bands(*args):
        runs.append(args[10:12])  # n_bands, share
        return kernel.detect_bands(*args)

    monkeypatch.setattr(driver, "detect_bands", detect_bands)
    image = gray_image("camera")
    params = spec.resolve_params(20, "opencv")
    expected = reference_maps(image, params).corners()

    def runs_with(**settings):
        runs.clear()
        with patched(**settings):
            assert cpu.cpu_corners(image, params) == expected
        return sorted(set(runs))

    share = driver.OUTPUT_SHARE
    assert runs_with(THREADS=1, PARALLEL_MIN_PIXELS=0) == [(1, share)]
    assert runs_with(THREADS=3, PARALLEL_MIN_PIXELS=image.size + 1) == [(1, share)]
    assert runs_with(THREADS=3, PARALLEL_MIN_PIXELS=0, BANDS_PER_THREAD=2,
                     MIN_BAND_ROWS=4) == [(6, share)]
    # (512 - 6) // 200 rows: 2 bands.
    assert runs_with(THREADS=3, PARALLEL_MIN_PIXELS=0, BANDS_PER_THREAD=2,
                     MIN_BAND_ROWS=200) == [(2, share)]
    # Room for hardly any corners: a second run with room for all.
    assert runs_with(THREADS=1, OUTPUT_SHARE=100000) == [(1, 1), (1, 100000)]


# --- compilation -------------------------------------------------------------------------------

def test_warm_up_and_the_disk_cache():
    cpu.warm_up()
    # Once the kernels are in the process, a warm-up only detects the corners of a 7 x 7 image.
    assert cpu.warm_up() < 1
    # They are on disk where cache_state says.
    path, _ = cpu.cache_state()
    assert any(name.startswith("kernel.detect_bands") and name.endswith(".nbi")
               for name in os.listdir(path)), path
    # A second process finds the kernels on disk and does not compile them.
    script = ("from cornerpipe import cpu; import json; seconds = cpu.warm_up(); "
              "print(json.dumps([seconds, cpu.cache_state()]))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True).stdout
    seconds, (child_path, child_loaded) = json.loads(out)
    assert child_path == path and child_loaded is True
    assert seconds < 5


def _compiled_functions():
    """Every numba function of cornerpipe.cpu, with cache=True."""
    from numba.core.registry import CPUDispatcher
    return [value for module in (kernel, driver, cpu.features, cpu.grid, cpu.harris,
                                 cpu.prefilter)
            for value in vars(module).values()
            if isinstance(value, CPUDispatcher) and value.__module__ == module.__name__]


def test_the_disk_cache_is_keyed_on_every_source_of_the_kernels(monkeypatch):
    """numba keys a cached function on its own file; an edit of cpu/intrinsics.py or spec.py
    alone must not load the machine code compiled from the old ones (cpu/cache.py)."""
    import ast

    from cornerpipe.cpu import cache
    assert cache.KEYED
    functions = _compiled_functions()
    assert kernel.detect_bands in functions and len(functions) >= 8
    for function in functions:
        locator = function._cache._impl._locator
        assert type(locator).__name__.startswith("SourcesKeyed"), function
        assert locator.get_source_stamp()[1] == cache.sources_digest()
    # Another digest (another source) is another key.
    locator = kernel.detect_bands._cache._impl._locator
    stamp = locator.get_source_stamp()
    monkeypatch.setattr(cache, "sources_digest", lambda: "0" * 64)
    assert locator.get_source_stamp() != stamp
    # The sources: every module of cornerpipe that a module with kernels imports.
    package = cache.SOURCES[0].parent
    for path in package.glob("*.py"):
        tree = ast.parse(path.read_text())
        if "njit" not in path.read_text():
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package if node.level == 1 else package.parent
                names = [node.module] if node.module else [a.name for a in node.names]
                for name in names:
                    assert (base / f"{name.split('.')[0]}.py") in cache.SOURCES, (path, name)


def test_the_sources_digest_follows_their_contents(tmp_path, monkeypatch):
    from cornerpipe.cpu import cache
    copies = []
    for path in cache.SOURCES:
        copy = tmp_path / path.parent.name / path.name
        copy.parent.mkdir(exist_ok=True)
        copy.write_bytes(path.read_bytes())
        copies.append(copy)
    monkeypatch.setattr(cache, "SOURCES", tuple(copies))
    digest = cache.sources_digest.__wrapped__
    assert digest() == cache.sources_digest()
    intrinsics = next(copy for copy in copies if copy.name == "intrinsics.py")
    intrinsics.write_text(intrinsics.read_text() + "# an edit\n")
    assert digest() != cache.sources_digest()


def test_cli_detect_backend(capsys):
    outputs = {}
    for backend in (None, "cpu", "reference"):
        argv = ["detect", "--json", "-"] + ([] if backend is None else ["--backend", backend])
        status, out, _ = run(capsys, *argv)
        assert status == 0
        [outputs[backend]] = json.loads(out)["images"]
    assert outputs[None] == outputs["cpu"] == outputs["reference"]
    assert len(outputs[None]["corners"]) > 0
    status, _, err = run(capsys, "detect", "--backend", "gpu")
    assert status == 2 and "--backend" in only_error(err)
