"""The real test pictures: scikit-image's gray images and astronaut in gray, and twenty crops of
its photographs (PHOTO_CROPS), each loaded once."""

import functools

import numpy as np

__all__ = ["GRAY_IMAGES", "SQUARE_IMAGES", "gray_image", "PHOTO_CROPS", "CROP", "photo_crop"]

#: Every 2-D gray uint8 image in scikit-image's data (square and not), and astronaut in gray.
GRAY_IMAGES = ("camera", "brick", "grass", "gravel", "moon", "astronaut", "cell", "checkerboard",
               "clock", "coins", "microaneurysms", "page", "text")
#: The 512 x 512 ones among them.
SQUARE_IMAGES = ("camera", "brick", "grass", "gravel", "moon", "astronaut")


@functools.cache
def gray_image(name):
    """The picture ``name`` of GRAY_IMAGES as a read-only uint8 array (tests share it)."""
    import skimage.data
    from PIL import Image

    if name == "astronaut":
        pixels = np.asarray(Image.fromarray(skimage.data.astronaut()).convert("L"))
    else:
        pixels = getattr(skimage.data, name)()
    assert pixels.ndim == 2 and pixels.dtype == np.uint8, name
    pixels.setflags(write=False)
    return pixels


#: Twenty distinct crops of sixteen real photographs, all with corners at t = 40 inside ORB's
#: default border of 31, for tests against OpenCV's features: (picture, top, left)
#: of a crop of at most CROP x CROP pixels (top and left None: the centre's), colour ones made
#: gray by Pillow's convert("L") (ITU-R 601-2 luma), the rule for colour files.
PHOTO_CROPS = {
    "camera": ("camera", None, None), "camera-top-left": ("camera", 0, 0),
    "astronaut": ("astronaut", None, None), "astronaut-top-right": ("astronaut", 0, 256),
    "coffee": ("coffee", None, None), "chelsea": ("chelsea", None, None),
    "rocket": ("rocket", None, None), "coins": ("coins", None, None),
    "moon": ("moon", None, None), "page": ("page", None, None), "text": ("text", None, None),
    "brick": ("brick", None, None), "grass": ("grass", None, None),
    "gravel": ("gravel", None, None), "immunohistochemistry": ("immunohistochemistry", None, None),
    "hubble_deep_field": ("hubble_deep_field", None, None),
    "hubble_deep_field-top-left": ("hubble_deep_field", 0, 0),
    "coffee-bottom-left": ("coffee", 144, 0), "coins-right": ("coins", 0, 128),
    "rocket-bottom-left": ("rocket", 171, 0),
}
CROP = 256


@functools.cache
def photo_crop(name):
    """The crop ``name`` of PHOTO_CROPS as a read-only, contiguous uint8 array."""
    import skimage.data
    from PIL import Image

    picture, top, left = PHOTO_CROPS[name]
    pixels = getattr(skimage.data, picture)()
    if pixels.ndim == 3:
        pixels = np.asarray(Image.fromarray(pixels[..., :3]).convert("L"))
    height, width = pixels.shape
    top = max(0, (height - CROP) // 2) if top is None else top
    left = max(0, (width - CROP) // 2) if left is None else left
    pixels = np.ascontiguousarray(pixels[top:top + CROP, left:left + CROP])
    assert pixels.dtype == np.uint8, name
    pixels.setflags(write=False)
    return pixels
