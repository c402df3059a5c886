"""Shared fixtures: the real test images, and small helpers to build hand-made patches."""

import os

import pytest

# The suite's Verilator builds compile without C++ optimisation (see
# cornerpipe.sim.verilator.QUICK_BUILD): each runs a few frames, so the compiler's time is most
# of their cost. Set here, before any test, so that the command-line tests' processes get it too.
os.environ.setdefault("CORNERPIPE_VERILATOR_OPTIMISE", "0")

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
