"""The picture pairs of the quality benchmark, each with the homography that maps the first
picture's pixels to the second's: folders in the layout of the Oxford affine set and HPatches,
the graf pair of Debian's ``opencv-doc`` package, and synthetic warps of any pictures.

The synthetic warps are made with OpenCV (``warpPerspective``, ``GaussianBlur``): the
benchmark is a report beside the detector, and OpenCV is its reference, never part of the
CPU path.
"""

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..spec import ParameterError

__all__ = ["Pair", "FAMILIES", "GEOMETRIC", "OPENCV_DOC", "parse_families", "synthetic_pairs",
           "folder_pairs", "opencv_doc_pairs", "gray"]

#: Where Debian's opencv-doc package puts its sample data (graf1.png, graf3.png, H1to3p.xml).
OPENCV_DOC = Path("/usr/share/doc/opencv-doc/examples/data")

#: Each family of synthetic warps and its default levels: rotation about the centre (degrees),
#: scale about the centre, perspective (the largest corner jitter, a share of the picture's
#: size, seeded), Gaussian noise (sigma, on both pictures, independently), Gaussian blur
#: (sigma, of the second picture), brightness and contrast (gain/offset of the second).
FAMILIES = {
    "rotation": tuple(range(0, 360, 15)),
    "scale": (0.5, 0.625, 0.75, 0.875, 1.25, 1.5, 1.75, 2.0),
    "perspective": (0.05, 0.1, 0.15, 0.2),
    "noise": (0, 2, 4, 8, 12, 16, 20, 30, 40, 50),
    "blur": (0.5, 1.0, 1.5, 2.0, 2.5, 3.0),
    "light": ("1.0/40", "1.0/-40", "0.6/0", "1.4/0", "0.7/30"),
}
#: The families that move the picture (the others change its pixels in place).
GEOMETRIC = ("rotation", "scale", "perspective")


@dataclass(frozen=True)
class Pair:
    """Two grayscale pictures and the homography from A's pixels to B's."""
    family: str          # a key of FAMILIES, or "real" for a pair with a measured homography
    level: object        # the family's level (a number or gain/offset), or the pair's name
    source: str          # the picture (or the folder) the pair comes from
    a: np.ndarray
    b: np.ndarray
    homography: np.ndarray


def gray(pixels):
    """8-bit grayscale, as ITU-R 601-2 luma (Pillow's ``convert("L")``) for colour pictures."""
    pixels = np.asarray(pixels)
    if pixels.ndim == 3:
        from PIL import Image
        return np.asarray(Image.fromarray(pixels[..., :3].astype(np.uint8)).convert("L"))
    if pixels.dtype != np.uint8:
        raise ParameterError("images", f"must be 8-bit pictures, not {pixels.dtype}")
    return pixels


def _level(family, text):
    if family == "light":
        gain, _, offset = text.partition("/")
        try:
            float(gain), float(offset)
        except ValueError:
            raise ParameterError("families",
                                 f"light levels are gain/offset, not {text!r}") from None
        return text
    try:
        return float(text) if "." in text else int(text)
    except ValueError:
        raise ParameterError("families", f"{family} levels are numbers, not {text!r}") from None


def parse_families(text):
    """``family[:level:level...],...`` (or ``all``): {family: levels}, the defaults of
    :data:`FAMILIES` where no level is given; ``none`` for no synthetic pairs."""
    if text == "all":
        return dict(FAMILIES)
    if text == "none":
        return {}
    families = {}
    for part in text.split(","):
        family, *levels = part.split(":")
        if family not in FAMILIES:
            raise ParameterError("families", f"{family!r} is not one of "
                                             f"{', '.join(FAMILIES)} (or all, none)")
        families[family] = tuple(_level(family, level) for level in levels) \
            if levels else FAMILIES[family]
    return families


def _about_centre(shape, matrix):
    height, width = shape
    cx, cy = (width - 1) / 2, (height - 1) / 2
    to_origin = np.array([[1, 0, -cx], [0, 1, -cy], [0, 0, 1]], dtype=np.float64)
    back = np.array([[1, 0, cx], [0, 1, cy], [0, 0, 1]], dtype=np.float64)
    return back @ matrix @ to_origin


def _geometry(family, level, shape, rng):
    if family == "rotation":
        angle = np.deg2rad(level)
        c, s = np.cos(angle), np.sin(angle)
        return _about_centre(shape, np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    if family == "scale":
        return _about_centre(shape, np.diag([level, level, 1.0]))
    import cv2
    height, width = shape
    corners = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]],
                       dtype=np.float32)
    jitter = rng.uniform(-level, level, size=(4, 2)) * np.array([width, height])
    return cv2.getPerspectiveTransform(corners, (corners + jitter).astype(np.float32)) \
        .astype(np.float64)


def _noisy(pixels, sigma, rng):
    if sigma == 0:
        return pixels
    noisy = pixels + rng.normal(0.0, sigma, size=pixels.shape)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def synthetic_pairs(images, families, seed=1):
    """The pairs of every family's levels for each of ``images`` ({name: 8-bit grayscale}).
    Each pair's random numbers (jitter, noise) come from ``seed``, the picture and the level,
    so a pair is the same whatever else is asked for."""
    import cv2
    for source, pixels in images.items():
        pixels = gray(pixels)
        shape = pixels.shape
        for family, levels in families.items():
            for index, level in enumerate(levels):
                rng = np.random.default_rng([seed, sum(source.encode()), index,
                                             list(FAMILIES).index(family)])
                a, homography = pixels, np.eye(3)
                if family in GEOMETRIC:
                    homography = _geometry(family, level, shape, rng)
                    b = cv2.warpPerspective(pixels, homography, shape[::-1],
                                            flags=cv2.INTER_LINEAR,
                                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
                elif family == "noise":
                    a, b = _noisy(pixels, level, rng), _noisy(pixels, level, rng)
                elif family == "blur":
                    b = cv2.GaussianBlur(pixels, (0, 0), level)
                else:
                    gain, offset = (float(part) for part in level.split("/"))
                    b = np.clip(np.rint(pixels * gain + offset), 0, 255).astype(np.uint8)
                yield Pair(family, level, source, a, b, homography)


def _read_homography(path):
    """A 3 x 3 homography from an Oxford/HPatches text file or an OpenCV XML/YAML file."""
    text = Path(path).read_text()
    match = re.search(r"<data>(.*?)</data>", text, re.S)
    numbers = [float(value) for value in (match[1] if match else text).split()]
    if len(numbers) != 9:
        raise ParameterError("pairs", f"{path}: a homography is 9 numbers, not {len(numbers)}")
    return np.array(numbers).reshape(3, 3)


def _load(path):
    from ..images import load_image
    return load_image(path)


def folder_pairs(folder):
    """The pairs (1, k) of a folder in the Oxford affine layout (``img1.ppm`` ...,
    ``H1to2p`` ...) or the HPatches one (``1.ppm`` ..., ``H_1_2`` ...)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ParameterError("pairs", f"{str(folder)!r} is not a folder")
    pictures = {}
    for path in folder.iterdir():
        match = re.fullmatch(r"(?:img)?(\d+)\.(?:ppm|pgm|png|jpg)", path.name)
        if match:
            pictures[int(match[1])] = path
    homographies = {}
    for path in folder.iterdir():
        match = re.fullmatch(r"H(?:_1_|1to)(\d+)p?", path.name)
        if match:
            homographies[int(match[1])] = path
    if 1 not in pictures or not (homographies.keys() & pictures.keys()):
        raise ParameterError("pairs", f"{str(folder)!r} holds no pair in the Oxford "
                                      "(img1.ppm, H1to2p) or HPatches (1.ppm, H_1_2) layout")
    first = _load(pictures[1])
    for index in sorted(homographies.keys() & pictures.keys()):
        yield Pair("real", f"{folder.name} 1-{index}", str(folder.name), first,
                   _load(pictures[index]), _read_homography(homographies[index]))


def opencv_doc_pairs(folder=OPENCV_DOC):
    """The graf 1-3 pair of Debian's opencv-doc package, if it is installed (else none)."""
    folder = Path(folder)
    names = ("graf1.png", "graf3.png", "H1to3p.xml")
    if not all((folder / name).is_file() for name in names):
        return
    yield Pair("real", "graf 1-3", "opencv-doc", _load(folder / names[0]),
               _load(folder / names[1]), _read_homography(folder / names[2]))
