"""``make demo``: the whole system on the built-in default image.

The golden model and the Verilator-simulated processor both run on scikit-image's 512 x 512
``camera``; the demo checks them against each other on every pixel, writes the overlay and the
corners under ``out/``, and prints a summary. The frame rate is quoted at the clock that
synthesis reports for the iCE40 HX8K (docs/results.json, written by ``cornerpipe report``), or
at the paper's 130 MHz until that exists.
"""

import json
import sys
import time
from pathlib import Path

from . import spec
from .detect import corner_maps
from .files import write_json
from .images import default_image, write_overlay
from .sim import HardwareError, simulate
from .tools import ToolError

OUT = Path("out")
RESULTS = Path("docs/results.json")
THRESHOLD = spec.DEFAULT_THRESHOLD
PAPER_CLOCK_MHZ = 130.0


def synthesised_clock():
    """(MHz, where it came from): the kraft2008 iCE40 HX8K median Fmax, else the paper's."""
    try:
        results = json.loads(RESULTS.read_text())
        mhz = results["fmax_mhz"]["kraft2008"]["ice40-hx8k"]
        return float(mhz), f"iCE40 HX8K median Fmax from {RESULTS}"
    except (OSError, ValueError, KeyError, TypeError):
        return PAPER_CLOCK_MHZ, "the paper's clock (no synthesis results yet)"


def main():
    image = default_image()
    params = spec.resolve_params(THRESHOLD, spec.DEFAULT_PRESET)
    print(f"cornerpipe demo: {image.name} ({image.pixels.shape[1]} x {image.pixels.shape[0]}, "
          f"scikit-image's built-in image), {params.describe()}", flush=True)

    start = time.perf_counter()
    model = corner_maps(image.pixels, THRESHOLD)
    model_seconds = time.perf_counter() - start

    start = time.perf_counter()
    try:
        hardware = simulate(image.pixels, THRESHOLD, max_width=512,
                            progress=lambda message: print(f"  {message}", flush=True))
    except (ToolError, HardwareError) as problem:
        print(f"cornerpipe: error: {problem}", file=sys.stderr)
        return 2
    hardware_seconds = time.perf_counter() - start
    mismatches = int(((hardware.maps.corner != model.corner)
                      | (hardware.maps.score != model.score)
                      | (hardware.maps.candidate != model.candidate)).sum())

    corners = model.corners()
    OUT.mkdir(exist_ok=True)
    write_overlay(OUT / "camera-corners.png", image.pixels, corners)
    write_json(OUT / "camera-corners.json", corners.to_dict(image.name))

    mhz, clock_source = synthesised_clock()
    rows = [
        ("corners (golden model)", f"{len(corners)}"),
        ("corners (processor, Verilator)", f"{len(hardware.corners)}"),
        ("pixels that differ", f"{mismatches} of {image.pixels.size}"),
        ("cycles per frame", f"{hardware.cycles}"),
        ("frames/s", f"{mhz * 1e6 / hardware.cycles:.0f} at {mhz:.1f} MHz ({clock_source})"),
        ("golden model time", f"{model_seconds * 1e3:.1f} ms"),
        ("simulation time", f"{hardware_seconds:.2f} s (including any Verilator build)"),
        ("overlay", f"{OUT / 'camera-corners.png'}"),
        ("corners as JSON", f"{OUT / 'camera-corners.json'}"),
    ]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    if mismatches:
        print("cornerpipe: error: the processor differs from the golden model", file=sys.stderr)
        return 1
    print("the processor matches the golden model on every pixel")
    return 0


if __name__ == "__main__":
    sys.exit(main())
