"""The real test pictures: scikit-image's gray images, and its colour photographs in gray,
loaded once."""

import functools

import numpy as np

__all__ = ["GRAY_IMAGES", "SQUARE_IMAGES", "COLOUR_PHOTOGRAPHS", "gray_image"]

#: Every 2-D gray uint8 image in scikit-image's data (square and not), and astronaut in gray.
GRAY_IMAGES = ("camera", "brick", "grass", "gravel", "moon", "astronaut", "cell", "checkerboard",
               "clock", "coins", "microaneurysms", "page", "text")
#: The 512 x 512 ones among them.
SQUARE_IMAGES = ("camera", "brick", "grass", "gravel", "moon", "astronaut")
#: scikit-image's other colour photographs (shipped with it, no download), in gray too.
COLOUR_PHOTOGRAPHS = ("chelsea", "coffee", "rocket", "hubble_deep_field", "immunohistochemistry",
                      "retina")


@functools.cache
def gray_image(name):
    """The picture ``name`` of GRAY_IMAGES or COLOUR_PHOTOGRAPHS as a read-only uint8 array
    (tests share it); colour ones converted as the CLI converts them (Pillow's "L")."""
    import skimage.data
    from PIL import Image

    pixels = getattr(skimage.data, name)()
    if pixels.ndim == 3:
        pixels = np.asarray(Image.fromarray(pixels).convert("L"))
    assert pixels.ndim == 2 and pixels.dtype == np.uint8, name
    pixels.setflags(write=False)
    return pixels
