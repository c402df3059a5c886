"""cornerpipe: a verified FAST corner-detection processor for FPGAs, and the software to use it."""

from .detect import corner_maps, detect, features
from .images import ImageError, load_image
from .results import Corner, CornerMaps, Corners, read_corners
from .sim import StreamRun, simulate
from .spec import PRESETS, DetectorOptions, DetectorParams

__all__ = ["PRESETS", "Corner", "CornerMaps", "Corners", "DetectorOptions", "DetectorParams",
           "ImageError", "StreamRun", "corner_maps", "detect", "features", "load_image",
           "read_corners", "simulate"]
