"""Simulating the processor: :func:`simulate` streams an image through it, in Verilator
(:mod:`.verilator`) or Amaranth's simulator (:mod:`.amaranth`); :mod:`.codec` turns images into
beats and beats back into results, for both and for every test."""

import numbers
from dataclasses import dataclass, replace
from pathlib import Path

from .. import spec
from ..results import CornerMaps, Corners

__all__ = ["SIMULATORS", "HardwareError", "StreamRun", "run_stream", "simulate"]

SIMULATORS = ("verilator", "amaranth")


class HardwareError(Exception):
    """The simulated processor broke the stream contract (wrong beat count or frame flags)."""


@dataclass(frozen=True, eq=False)
class StreamRun:
    """What a run of beats through a simulated design gives, whichever the simulator: the
    Amaranth bench (:mod:`.amaranth`), Verilator (:mod:`.verilator`) and :func:`simulate`
    return this one shape, each filling in what it measures."""
    outputs: object = ()        # the output payloads as ints (Verilator: int64 array if they fit)
    keypoints: list = ()        # the keypoint-list payloads as ints (a processor's)
    errors: int | None = None   # the malformed-frame count at the end (a design that counts them)
    cycles: int = 0             # from the first input accepted to the last output out, both in
    accepted: list = ()         # the cycle of each input transfer (Amaranth)
    delivered: list = ()        # the cycle of each output transfer (Amaranth)
    resets: list = ()           # the cycles on which the bench asserted reset (Amaranth)
    clocked: int = 0            # every clock cycle simulated (Verilator)
    loop_seconds: float = 0.0   # wall time of the clocking loop alone (Verilator)
    loop_cpu_seconds: float = 0.0   # processor time of that loop (Verilator)
    simulator: str = ""
    maps: CornerMaps | None = None      # the dense output decoded (simulate)
    corners: Corners | None = None      # the keypoint list decoded (simulate)
    max_width: int | None = None        # of the processor generated (simulate)
    lanes: int = 1

    @property
    def cycles_per_second(self):
        """Clock cycles simulated per second of the loop's wall time (Verilator)."""
        return self.clocked / self.loop_seconds


def run_stream(simulator, config, beats, settings, **options):
    """Run ``beats`` through the processor ``config`` describes, in ``simulator``; see
    :func:`cornerpipe.sim.amaranth.run_amaranth` for the arguments. Returns a
    :class:`StreamRun`."""
    if simulator == "verilator":
        from .verilator import run_verilator
        return run_verilator(config, beats, settings, **options)
    from ..gateware import FastProcessor
    from .amaranth import run_amaranth
    options.pop("progress", None)
    return run_amaranth(FastProcessor(config), beats, settings, **options)


def _fitting_width(width):
    """The smallest power of two that holds ``width``: one generated processor (and one cached
    Verilator build) serves many image sizes."""
    return max(16, 1 << (int(width) - 1).bit_length())


def simulate(image, threshold=spec.DEFAULT_THRESHOLD, *, preset=spec.DEFAULT_PRESET,
             arc_length=None, score=None, nms=None, nms_ties=None, prefilter=None,
             simulator="verilator", stalls=0.0, seed=0, max_width=None, lanes=1, vcd=None,
             progress=None, mask=None, harris=False, orb=False, edge=None):
    """Stream ``image`` through the FAST processor in a simulator.

    Takes :func:`cornerpipe.detect`'s detection arguments (a
    :class:`~cornerpipe.DetectorParams` for ``threshold`` too) and its ``mask``, which the
    processor does not know: it is applied here, on the host, to the keypoints and to the
    dense output's ``corner`` map as it is in :func:`cornerpipe.detect` and
    :func:`cornerpipe.corner_maps`. ``stalls`` is the chance, per
    clock cycle, of a gap in the input and (independently) of a stall on the output, drawn from
    ``seed``; the keypoint list is stalled the same way. The processor is generated with
    ``max_width`` (default: the smallest power of two of at least 16 that holds the image
    width) and ``lanes`` pixels per clock (1, 2, 4 or 8; the image width must be a multiple);
    with ``harris`` it computes the Harris sums of each keypoint, and the corners carry their
    responses (``harris``, ``harris_exact``), as ``detect(..., harris=True)``'s do. With
    ``orb`` (the Harris sums with it) the processor has the ORB unit on its keypoint list
    (docs/spec.md, "ORB features in the processor"), and the corners are the ORB features
    inside ``edge`` (default ``cornerpipe.orb.DEFAULT_EDGE``), with ``angle`` and
    ``descriptors``, as :func:`cornerpipe.features`'s are (those the unit keeps up with).

    Returns the :class:`StreamRun`, with ``corners`` (read from the processor's keypoint list)
    and ``maps`` (from its dense output) in the same form as :func:`cornerpipe.detect`'s and
    :func:`cornerpipe.corner_maps`'s, and the frame's cycle count.
    """
    from ..gateware import ProcessorConfig
    from .codec import decode_frame, decode_keypoints, frame_beats

    params = spec.resolve_params(threshold, preset, arc_length=arc_length, score=score,
                                 nms=nms, nms_ties=nms_ties, prefilter=prefilter)
    spec.check_image(image)
    spec.check_mask(mask, image.shape)
    if simulator not in SIMULATORS:
        raise ValueError(f"simulator must be one of {', '.join(SIMULATORS)}, not {simulator!r}")
    if (isinstance(stalls, bool) or not isinstance(stalls, numbers.Real)
            or not 0.0 <= stalls < 1.0):
        raise ValueError(f"stalls must be a probability in [0, 1), not {stalls!r}")
    height, width = image.shape
    # Height costs only counter bits: one generous default keeps one build per width.
    config = ProcessorConfig.create(
        max_width=_fitting_width(width) if max_width is None else max_width,
        max_height=max(4096, _fitting_width(height)), lanes=lanes, options=params.options,
        harris=harris or orb, orb=orb)
    settings = (params.threshold, width, height)
    if orb:
        from ..gateware.stages.orb_features import min_edge
        from ..orb import DEFAULT_EDGE
        least = min_edge(config.lag)
        edge = DEFAULT_EDGE if edge is None else spec.check_integer(
            "edge", edge, least=least,
            expected=f"an integer of at least {least} (the processor's ORB unit describes "
                     f"no keypoint nearer the picture's edge)")
        settings += (edge,)
    elif edge is not None:
        raise spec.ParameterError("edge", "is for the ORB features: give it with orb=True")
    try:
        config.check_frame(width, height)
    except spec.ParameterError as problem:
        raise spec.ParameterError(None, problem.reason.replace("the frame", "the image"),
                                  problem.mentions) from None
    if vcd is not None:
        Path(vcd).parent.mkdir(parents=True, exist_ok=True)   # both simulators need it
    run = run_stream(simulator, config, frame_beats(image, lanes),
                     {0: settings}, stalls=stalls, seed=seed,
                     expected=width * height // lanes, vcd=vcd, progress=progress)
    maps = decode_frame(run.outputs, image.shape, params, lanes)
    corners = decode_keypoints(run.keypoints, image.shape, config, params)
    if mask is not None:
        maps, corners = maps.within(mask), corners.within(mask)
    return replace(run, maps=maps, corners=corners, max_width=config.max_width, lanes=lanes)
