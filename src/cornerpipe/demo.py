"""``make demo``: the whole system on the built-in default image.

The golden model (numpy), the CPU backend (numba) and the Verilator-simulated processor all
run on scikit-image's 512 x 512 ``camera``; the demo checks the CPU backend and the processor
against the golden model on every pixel, writes the overlay and the corners under ``out/``, and
prints a summary in which every figure names the backend that made it. The CPU backend's time
is that of a call after its first, which loads the numba kernel from its disk cache (or
compiles it, once per machine) and is timed apart. The frame rate is quoted at the clock that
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


def _timed(function, *arguments, **keywords):
    """(what ``function`` returns, the seconds it took)."""
    start = time.perf_counter()
    result = function(*arguments, **keywords)
    return result, time.perf_counter() - start


def _differing(maps, model):
    """How many pixels of ``maps`` differ from the golden model's in any of the three maps."""
    return int(((maps.corner != model.corner) | (maps.score != model.score)
                | (maps.candidate != model.candidate)).sum())


def main():
    image = default_image()
    params = spec.resolve_params(THRESHOLD, spec.DEFAULT_PRESET)
    print(f"cornerpipe demo: {image.name} ({image.pixels.shape[1]} x {image.pixels.shape[0]}, "
          f"scikit-image's built-in image), {params.describe()}", flush=True)

    model, model_seconds = _timed(corner_maps, image.pixels, params, backend="reference")
    # The CPU backend's first call in a process loads (or compiles) its kernel: timed apart.
    _, first_call_seconds = _timed(corner_maps, image.pixels, params, backend="cpu")
    cpu, cpu_seconds = _timed(corner_maps, image.pixels, params, backend="cpu")

    try:
        hardware, hardware_seconds = _timed(
            simulate, image.pixels, params, max_width=512,
            progress=lambda message: print(f"  {message}", flush=True))
    except (ToolError, HardwareError) as problem:
        print(f"cornerpipe: error: {problem}", file=sys.stderr)
        return 2
    cpu_mismatches = _differing(cpu, model)
    mismatches = _differing(hardware.maps, model)

    corners = model.corners()
    OUT.mkdir(exist_ok=True)
    write_overlay(OUT / "camera-corners.png", image.pixels, corners)
    write_json(OUT / "camera-corners.json", corners.to_dict(image.name))

    mhz, clock_source = synthesised_clock()
    rows = [
        ("corners (golden model, numpy)", f"{len(corners)}"),
        ("corners (CPU backend, numba)", f"{int(cpu.corner.sum())}"),
        ("corners (processor, Verilator)", f"{len(hardware.corners)}"),
        ("pixels that differ (CPU backend)", f"{cpu_mismatches} of {image.pixels.size}"),
        ("pixels that differ (processor)", f"{mismatches} of {image.pixels.size}"),
        ("cycles per frame (processor)", f"{hardware.cycles}"),
        ("frames/s (processor)",
         f"{mhz * 1e6 / hardware.cycles:.0f} at {mhz:.1f} MHz ({clock_source})"),
        ("golden model time", f"{model_seconds * 1e3:.1f} ms"),
        ("CPU backend time", f"{cpu_seconds * 1e3:.1f} ms (after its first call, which "
                             f"loaded or compiled the kernel in {first_call_seconds:.2f} s)"),
        ("simulation time", f"{hardware_seconds:.2f} s (Verilator, including any build)"),
        ("overlay", f"{OUT / 'camera-corners.png'}"),
        ("corners as JSON", f"{OUT / 'camera-corners.json'}"),
    ]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    failed = [(name, count) for name, count in (("the CPU backend", cpu_mismatches),
                                                ("the processor", mismatches)) if count]
    for name, count in failed:
        print(f"cornerpipe: error: {name} differs from the golden model on {count} pixels",
              file=sys.stderr)
    if failed:
        return 1
    print("the CPU backend and the processor match the golden model on every pixel")
    return 0


if __name__ == "__main__":
    sys.exit(main())
