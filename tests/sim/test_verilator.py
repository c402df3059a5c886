"""Real frames, whole and cropped, through the RTL in Verilator, bit-exact with the golden model
and OpenCV."""

import functools
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from cornerpipe import corner_maps, simulate
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.sim.codec import decode_frame, decode_keypoints, frame_beats, split_keypoint_frames
from cornerpipe.sim.verilator import SharedHeader, build, run_verilator
from cornerpipe.tools import ToolError
from oracles import opencv_keypoints, points
from real_images import GRAY_IMAGES, gray_image

pytestmark = pytest.mark.verilator

#: One generated width for all of them: one build per preset, and a runtime width below it.
MAX_WIDTH = 1024


def same_build(lanes, preset):
    """The mark that keeps the tests of one Verilator build on one xdist worker (make test's
    ``--dist loadgroup``): there the first builds it and the others find it cached."""
    return pytest.mark.xdist_group(f"verilator-{lanes}-{preset}-{MAX_WIDTH}")


@pytest.fixture
def optimised(monkeypatch):
    """Builds with the C++ optimised (cornerpipe.sim.verilator.OPTIMISATION) rather than the
    suite's quick builds: the two 1-lane builds here run some thirty whole frames each, where
    the optimised loop saves more than its longer compile costs."""
    monkeypatch.setenv("CORNERPIPE_VERILATOR_OPTIMISE", "1")


@functools.cache
def reference(name, threshold, preset="kraft2008"):
    """The golden model's maps of a real picture, worked out once for all the tests here."""
    return corner_maps(gray_image(name), threshold, preset=preset, backend="reference")


@pytest.mark.parametrize("preset", [pytest.param(preset, marks=same_build(1, preset))
                                    for preset in ("kraft2008", "opencv")])
@pytest.mark.parametrize("name", GRAY_IMAGES)
def test_real_image_is_bit_exact(name, preset, optimised):
    """Each picture at two thresholds, one run at full rate and one with stalls on both sides
    (the stream's handling is the same at every threshold, the corners are not)."""
    image = gray_image(name)
    for threshold, stalls in ((20, 0.0), (35, 0.3)):
        model = reference(name, threshold, preset)
        result = simulate(image, threshold, preset=preset, simulator="verilator",
                          stalls=stalls, seed=threshold, max_width=MAX_WIDTH)
        mismatched = ((result.maps.corner != model.corner)
                      | (result.maps.score != model.score)
                      | (result.maps.candidate != model.candidate))
        assert not mismatched.any(), (name, preset, threshold, stalls,
                                      np.argwhere(mismatched)[:5])
        height, width = image.shape
        assert result.cycles >= width * height
        if stalls == 0.0:
            assert result.cycles <= width * height + result.maps.score.shape[1] * 5 + 64
        if preset == "opencv":
            assert points(result.corners) == opencv_keypoints(image, threshold)


#: (lanes, preset) builds for the multi-lane regression: every lane count, both presets at 16,
#: the widest (tests/gateware/test_lanes.py has both at 8 too, in Amaranth's simulator).
LANE_BUILDS = [pytest.param(lanes, preset, id=f"{lanes}-{preset}",
                             marks=same_build(lanes, preset))
               for lanes, preset in [(2, "opencv"), (4, "kraft2008"), (8, "kraft2008"),
                                     (16, "kraft2008"), (16, "opencv")]]


@pytest.mark.parametrize("lanes, preset", LANE_BUILDS)
def test_lanes_on_real_images(lanes, preset):
    """Several pixels per clock on real frames, with gaps on the input and stalls on both
    outputs: the dense output equals the golden model on every pixel and the keypoint list
    (what simulate's corners are read from) equals the model's corners."""
    for name in ("camera", "text", "coins"):
        image = gray_image(name)
        assert image.shape[1] % lanes == 0, (name, image.shape)
        model = reference(name, 35, preset)
        result = simulate(image, 35, preset=preset, lanes=lanes, stalls=0.3, seed=lanes,
                          max_width=MAX_WIDTH)
        assert result.maps.equals(model), (name, lanes, preset)
        assert result.corners == model.corners(), (name, lanes, preset)
        assert len(result.corners) > 50
        if preset == "opencv":
            assert points(result.corners) == opencv_keypoints(image, 35)


@pytest.mark.parametrize("lanes, preset", LANE_BUILDS)
def test_lanes_on_real_image_crops(lanes, preset):
    """Crops of real pictures (camera, gray astronaut) as the smallest frames at 16 lanes,
    back to back in one stream, with gaps on the input and stalls on the dense output and the
    keypoint list: each frame's maps are bit-exact and its keypoint list holds the model's
    corners, with one end beat per frame. (Amaranth's simulator takes seconds to set up a
    16-lane processor; these builds are made for test_lanes_on_real_images.)"""
    crops = [(gray_image("camera")[100:116, 200:248], 20),
             (gray_image("astronaut")[60:76, 180:228], 25)]
    config = ProcessorConfig.create(max_width=MAX_WIDTH, max_height=4096, lanes=lanes,
                                    preset=preset)
    beats, settings = [], {}
    for image, threshold in crops:
        settings[len(beats)] = (threshold, image.shape[1], image.shape[0])
        beats += frame_beats(image, lanes)
    run = run_verilator(config, beats, settings, stalls=0.35, seed=lanes)
    listed = split_keypoint_frames(run.keypoints, config)
    assert run.errors == 0 and len(listed) == len(crops)
    start = corners = 0
    for (image, threshold), keypoints in zip(crops, listed):
        model = corner_maps(image, threshold, preset=preset, backend="reference")
        count = image.size // lanes
        assert decode_frame(run.outputs[start:start + count], image.shape, model.params,
                            lanes).equals(model)
        assert decode_keypoints(keypoints, image.shape, config, model.params) == model.corners()
        start += count
        corners += len(model.corners())
    assert start == len(run.outputs)
    assert corners >= 5


@pytest.mark.parametrize("lanes", [1, 4])
def test_ecp5_block_rams_on_real_images(lanes):
    """The processor with its line buffers in ECP5 DP16KD blocks (output registers on), as
    synthesised for the ECP5 targets, simulated with the DP16KD model in the Verilator build:
    bit-exact on real frames, with gaps and stalls, like the inferred memories it replaces."""
    config = ProcessorConfig.create(max_width=MAX_WIDTH, max_height=MAX_WIDTH, lanes=lanes,
                                    registered_rams=True, ecp5_block_rams=True)
    for name in ("camera", "coins"):
        image = gray_image(name)
        height, width = image.shape
        model = reference(name, 35)
        run = run_verilator(config, frame_beats(image, lanes), {0: (35, width, height)},
                            stalls=0.3, seed=lanes, expected=width * height // lanes)
        maps = decode_frame(run.outputs, image.shape, model.params, lanes)
        assert maps.equals(model), (name, lanes)
        assert run.errors == 0 and model.corner.sum() > 50


@same_build(1, "kraft2008")
def test_stalls_stretch_the_frame(optimised):
    image = gray_image("coins")
    continuous = simulate(image, 35, max_width=MAX_WIDTH)
    stalled = simulate(image, 35, max_width=MAX_WIDTH, stalls=0.5, seed=3)
    assert stalled.corners == continuous.corners
    # Half of the cycles lose the input and half lose the output: far more cycles overall.
    assert stalled.cycles > 1.5 * continuous.cycles


@same_build(1, "kraft2008")
def test_run_reports_its_own_simulation_time(optimised):
    image = gray_image("coins")
    height, width = image.shape
    # The configuration simulate() picks for this image with MAX_WIDTH: the same build.
    config = ProcessorConfig.create(max_width=MAX_WIDTH)
    run = run_verilator(config, frame_beats(image), {0: (35, width, height)},
                        expected=width * height)
    assert run.errors == 0 and len(run.outputs) == width * height
    # The loop also clocks the edge that ends the last cycle.
    assert width * height <= run.cycles < run.clocked
    assert run.loop_seconds > 0 and run.loop_cpu_seconds > 0
    assert run.cycles_per_second == run.clocked / run.loop_seconds


def test_vcd_is_written(tmp_path):
    # At most 16 wide: the traced build that tests/sim/test_simulate_cli.py's waveform takes,
    # one build fewer on a clean clone; a crop with corners, for the maps to say something.
    image = gray_image("camera")[100:120, 200:216].copy()
    vcd = tmp_path / "wave.vcd"
    result = simulate(image, 20, vcd=vcd)
    text = vcd.read_text()
    assert "$enddefinitions" in text and "i___05Fvalid" in text.replace("i__valid",
                                                                        "i___05Fvalid")
    assert result.maps.equals(corner_maps(image, 20, backend="reference"))
    assert result.maps.corner.any()


def test_missing_compiler_is_one_clear_message(tmp_path, monkeypatch):
    monkeypatch.setenv("CORNERPIPE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", "no-such-c++-compiler")
    with pytest.raises(ToolError, match=r"needs a C\+\+ compiler \('no-such-c\+\+-compiler'\)"):
        build(ProcessorConfig.create(max_width=16, max_height=16))
    assert not any((tmp_path / "cache").rglob("harness"))

    image = tmp_path / "small.png"
    Image.fromarray(gray_image("microaneurysms")).save(image)
    run = subprocess.run([sys.executable, "-m", "cornerpipe", "simulate", str(image)],
                         capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.splitlines()[-1].startswith("cornerpipe: error: Verilator needs a C++")
    assert "Traceback" not in run.stderr


def test_failed_build_is_reported_and_never_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("CORNERPIPE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", "false")  # exists, and fails every compilation
    # The configuration simulate() picks for a 16 x 16 image, so that it finds this build.
    processor = ProcessorConfig.create(max_width=16, max_height=4096)
    with pytest.raises(ToolError, match=r"the Verilator build failed \(exit \d+\)"):
        build(processor)
    builds, headers = tmp_path / "cache" / "verilator", tmp_path / "cache" / "verilator-pch"
    assert list(builds.iterdir()) == [] and list(headers.iterdir()) == []

    # The compiler, through a script that notes what it compiles and what it warns of.
    compiled, warnings = tmp_path / "compiled.txt", tmp_path / "warnings.txt"
    compiler = tmp_path / "c++"
    compiler.write_text(f'#!/bin/sh\necho "$@" >> {compiled}\nexec g++ "$@" 2>> {warnings}\n')
    compiler.chmod(0o755)
    monkeypatch.setenv("CXX", str(compiler))
    executable = build(processor)
    assert executable.exists()
    image = gray_image("microaneurysms")[:16, :16].copy()
    result = simulate(image, 10, max_width=16)
    assert result.maps.equals(corner_maps(image, 10, backend="reference"))
    assert list(builds.iterdir()) == [executable.parent]

    def runtime_compiles():
        return sum("include/verilated.cpp" in line for line in compiled.read_text().splitlines())

    def header_compiles():
        return sum("c++-header" in line for line in compiled.read_text().splitlines())

    def check_every_file_reads_its_header():
        """Every C++ file of the builds so far is compiled with the precompiled header of
        its flags, and gcc used it (-Winvalid-pch says where it cannot)."""
        files = [line for line in compiled.read_text().splitlines() if line.endswith(".cpp")]
        assert files and all(any(f"-include {header}" in line
                                 for header in headers.glob(f"*/{SharedHeader.NAME}"))
                             for line in files)
        assert "Winvalid-pch" not in warnings.read_text()
    assert runtime_compiles() == 1 and header_compiles() == 1
    check_every_file_reads_its_header()
    # Another design with the same flags takes Verilator's runtime and headers as the first
    # compiled them.
    wider = ProcessorConfig.create(max_width=32, max_height=4096)
    build(wider)
    assert runtime_compiles() == 1 and header_compiles() == 1
    assert simulate(image, 10, max_width=32).maps.equals(result.maps)

    # A waveform needs tracing compiled in: a cache entry of its own, next to the fast one,
    # and a runtime and headers of its own.
    traced = build(processor, trace=True)
    assert traced.parent != executable.parent and executable.exists()
    assert len(list(builds.iterdir())) == 3 and traced.parent in builds.iterdir()
    assert runtime_compiles() == 2 and header_compiles() == 2
    check_every_file_reads_its_header()


def test_every_setting_of_the_processor_keys_its_build():
    """A build made for one configuration is never taken for another: a change to any of
    its settings (the grid's maximum per cell, which the key once left out, among them)
    gives another key."""
    from dataclasses import replace

    from cornerpipe.sim.verilator import _build_key
    base = ProcessorConfig.create(max_width=32, max_height=16)
    changed = [replace(base, max_width=48), replace(base, max_height=24), replace(base, lanes=2),
               replace(base, registered_rams=True), replace(base, keypoints=False),
               replace(base, grid_max_per_cell=2), replace(base, harris=True),
               ProcessorConfig.create(max_width=32, max_height=16, preset="opencv")]
    keys = {_build_key(config, False)[0] for config in [base, *changed]}
    assert len(keys) == len(changed) + 1
    assert _build_key(base, True)[0] not in keys


def test_a_build_made_at_once_twice_is_compiled_once(tmp_path, monkeypatch):
    """Two builders of one target at the same time (two test workers, say): the second waits
    for the first's build and uses it, rather than compile the same again."""
    import threading
    import time

    from cornerpipe.sim import verilator
    monkeypatch.setenv("CORNERPIPE_CACHE_DIR", str(tmp_path / "cache"))
    compiled = []
    # The key of the runtime objects asks the compiler its version, once a process: here,
    # before the compiler is replaced.
    verilator.toolchain_description()

    def compile_slowly(command, cwd, **options):
        compiled.append(cwd)
        time.sleep(0.5)
        (cwd / "obj").mkdir(exist_ok=True)
        (cwd / "obj" / "harness").write_text("built")
        return subprocess.CompletedProcess(command, 0, "", "")
    monkeypatch.setattr(verilator.subprocess, "run", compile_slowly)
    target = tmp_path / "verilator" / "key"
    found = []

    def builder():
        found.append(verilator.cached_build(target, "harness", {}, lambda folder: ["top.v"],
                                            top="top", compiler="c++"))
    threads = [threading.Thread(target=builder) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(compiled) == 1
    assert found == [target / "harness"] * 2 and (target / "harness").read_text() == "built"
