"""Shared fixtures: the real test images, and small helpers to build hand-made patches."""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

# The suite's Verilator builds compile without C++ optimisation (see
# cornerpipe.sim.verilator.QUICK_BUILD): each runs a few frames, so the compiler's time is most
# of their cost. Set here, before any test, so that the command-line tests' processes get it too.
os.environ.setdefault("CORNERPIPE_VERILATOR_OPTIMISE", "0")

import warm_up
from real_images import SQUARE_IMAGES, gray_image

#: Every 512 x 512 gray image shipped in scikit-image's wheel, plus astronaut in gray.
REAL_IMAGE_NAMES = SQUARE_IMAGES


def _load_real_image(name):
    pixels = gray_image(name)
    assert pixels.shape == (512, 512), name
    return pixels


@pytest.fixture(scope="session")
def real_images():
    """[(name, 512 x 512 uint8 array)] for every image in REAL_IMAGE_NAMES."""
    return [(name, _load_real_image(name)) for name in REAL_IMAGE_NAMES]


@pytest.fixture(params=REAL_IMAGE_NAMES)
def real_image(request):
    """One (name, array) of REAL_IMAGE_NAMES per test instance."""
    return request.param, _load_real_image(request.param)


#: The tool-heavy kinds of test (pyproject.toml's markers), in the order ``make test`` starts
#: them: under ``pytest -n 2`` each worker takes the next tests when it is done, so the tests
#: of minutes go first and the many quick ones even out the end.
SLOW_FIRST = ("synth", "install", "formal", "cocotb", "verilator", "amaranth_sim")


def _rank(item):
    return next((rank for rank, marker in enumerate(SLOW_FIRST)
                 if item.get_closest_marker(marker)), len(SLOW_FIRST))


def pytest_configure(config):
    # pytest-xdist registers its mark; without it (``-p no:xdist``) the mark is still known.
    config.addinivalue_line("markers", "xdist_group(name): run on one xdist worker with the "
                            "other tests of its group under --dist loadgroup)")
    # Under pytest -n, the controller has numba compile the CPU kernels once into its disk
    # cache while the workers start on the tool-heavy tests, which do not need them; on a
    # fresh clone each worker, and each command-line test's process, would otherwise compile
    # them for itself. The warm-up is a ``cornerpipe detect`` run, which the test of the first
    # compile reads (the workers inherit the variable that names its folder).
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        folder = tempfile.mkdtemp(prefix="cornerpipe-warm-up-")
        os.environ[warm_up.FOLDER] = folder
        config.warm_up = folder, subprocess.Popen(
            [sys.executable, Path(__file__).with_name("warm_up.py"), folder],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # The tools' warm-up is waited for: the workers' first tests run the tools. A tool
        # that fails or hangs here is left to those tests to report.
        tools = [subprocess.Popen([sys.executable, "-c", command], stdin=subprocess.DEVNULL,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                 for command in warm_up.TOOL_COMMANDS]
        for tool in tools:
            try:
                tool.wait(timeout=warm_up.TOOL_TIMEOUT)
            except subprocess.TimeoutExpired:
                tool.kill()
                tool.wait()


def pytest_unconfigure(config):
    folder, process = getattr(config, "warm_up", (None, None))
    if process is not None:
        if process.poll() is None:
            process.terminate()
            process.wait()
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(items):
    """The slow kinds first (see :data:`SLOW_FIRST`), and the tests of a module that share a
    fixture made once per module (a running board, a report) in one xdist group, unless they
    have one already, so that one worker runs them and makes the fixture once."""
    items.sort(key=_rank)
    for item in items:
        shared = [name for name, definitions in item._fixtureinfo.name2fixturedefs.items()
                  if definitions[-1].scope in ("module", "package", "class")]
        if shared and not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
