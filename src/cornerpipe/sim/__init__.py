"""Simulating the processor: :func:`simulate` streams an image through it, in Verilator
(:mod:`.verilator`) or Amaranth's simulator (:mod:`.amaranth`); :mod:`.codec` turns images into
beats and beats back into results, for both and for every test."""

import numbers
from dataclasses import dataclass
from pathlib import Path

from .. import spec
from ..results import CornerMaps, Corners

__all__ = ["SIMULATORS", "HardwareError", "SimulationResult", "run_stream", "simulate"]

SIMULATORS = ("verilator", "amaranth")


class HardwareError(Exception):
    """The simulated processor broke the stream contract (wrong beat count or frame flags)."""


@dataclass(frozen=True, eq=False)
class SimulationResult:
    corners: Corners
    maps: CornerMaps
    cycles: int          # from the first pixel in to the last beat out
    simulator: str
    max_width: int
    lanes: int = 1


def run_stream(simulator, config, beats, settings, **options):
    """Run ``beats`` through the processor ``config`` describes, in ``simulator``; see
    :func:`cornerpipe.sim.amaranth.run_amaranth` for the arguments and results."""
    if simulator == "verilator":
        from .verilator import run_verilator
        run = run_verilator(config, beats, settings, **options)
        return run.outputs, run.cycles, run.errors
    from ..gateware import FastProcessor
    from .amaranth import run_amaranth
    options.pop("progress", None)
    return run_amaranth(FastProcessor(config), beats, settings, **options)


def _fitting_width(width):
    """The smallest power of two that holds ``width``: one generated processor (and one cached
    Verilator build) serves many image sizes."""
    return max(16, 1 << (int(width) - 1).bit_length())


def simulate(image, threshold, *, preset=spec.DEFAULT_PRESET, arc_length=None, score=None,
             nms=None, nms_ties=None, simulator="verilator", stalls=0.0, seed=0, max_width=None,
             lanes=1, vcd=None, progress=None):
    """Stream ``image`` through the FAST processor in a simulator.

    Takes :func:`cornerpipe.detect`'s detection arguments (a
    :class:`~cornerpipe.DetectorParams` for ``threshold`` too). ``stalls`` is the chance, per
    clock cycle, of a gap in the input and (independently) of a stall on the output, drawn from
    ``seed``; the keypoint list is stalled the same way. The processor is generated with
    ``max_width`` (default: the smallest power of two of at least 16 that holds the image
    width) and ``lanes`` pixels per clock (1, 2, 4 or 8; the image width must be a multiple).

    Returns a :class:`SimulationResult` whose ``corners`` (read from the processor's keypoint
    list) and ``maps`` (from its dense output) have the same form as
    :func:`cornerpipe.detect`'s and :func:`cornerpipe.corner_maps`'s, and the frame's cycle
    count.
    """
    from ..gateware import ProcessorConfig
    from .codec import decode_frame, decode_keypoints, frame_beats

    params = spec.resolve_params(threshold, preset, arc_length=arc_length, score=score,
                                 nms=nms, nms_ties=nms_ties)
    spec.check_image(image)
    if simulator not in SIMULATORS:
        raise ValueError(f"simulator must be one of {', '.join(SIMULATORS)}, not {simulator!r}")
    if (isinstance(stalls, bool) or not isinstance(stalls, numbers.Real)
            or not 0.0 <= stalls < 1.0):
        raise ValueError(f"stalls must be a probability in [0, 1), not {stalls!r}")
    height, width = image.shape
    # Height costs only counter bits: one generous default keeps one build per width.
    config = ProcessorConfig.create(
        max_width=_fitting_width(width) if max_width is None else max_width,
        max_height=max(4096, _fitting_width(height)), lanes=lanes, options=params.options)
    try:
        config.check_frame(width, height)
    except ValueError as problem:
        raise ValueError(str(problem).replace("the frame", "the image")) from None
    if vcd is not None:
        Path(vcd).parent.mkdir(parents=True, exist_ok=True)   # both simulators need it
    keypoints = []
    outputs, cycles, _ = run_stream(simulator, config, frame_beats(image, lanes),
                                    {0: (params.threshold, width, height)}, stalls=stalls,
                                    seed=seed, expected=width * height // lanes, vcd=vcd,
                                    progress=progress, keypoints=keypoints)
    maps = decode_frame(outputs, image.shape, params, lanes)
    corners = decode_keypoints(keypoints, image.shape, config, params)
    return SimulationResult(corners=corners, maps=maps, cycles=cycles, simulator=simulator,
                            max_width=config.max_width, lanes=lanes)
