"""cornerpipe: a verified FAST corner-detection processor for FPGAs, and the software to use it."""

from .detect import corner_maps, detect
from .results import CornerMaps, Corners
from .sim import SimulationResult, simulate
from .spec import PRESETS, DetectorOptions, DetectorParams

__all__ = ["PRESETS", "CornerMaps", "Corners", "DetectorOptions", "DetectorParams",
           "SimulationResult", "corner_maps", "detect", "simulate"]
