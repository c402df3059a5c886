"""``synthesize()``: one design synthesised, placed and routed for each seed, and simulated
for its cycles per frame (a :func:`~.sweeps.sweep` of one design)."""

from .. import spec
from ..tools import ToolError
from .sweeps import Design, sweep

__all__ = ["synthesize"]


def synthesize(target, *, max_width=512, max_height=None, options=None,
               preset=spec.DEFAULT_PRESET, arc_length=None, score=None, nms=None, nms_ties=None,
               prefilter=None, lanes=1, registered_rams=None, keypoints=True, seeds=(1,),
               speed=None, goal_mhz=None, work_dir=None, progress=None, top="processor",
               router=None, grid_max_per_cell=0, orb=False):
    """Synthesise (and place and route) the processor for ``target`` (a key of
    :data:`TARGETS`), and simulate one ``max_width`` x ``max_height`` frame for its cycle count.

    ``max_height`` defaults to ``max_width``. ``options`` (a
    :class:`~cornerpipe.spec.DetectorOptions`) gives the detector options at once, instead of
    ``preset`` and its overrides (and ``prefilter``). ``lanes`` is the pixels per clock;
    ``registered_rams`` (default: on for the ECP5 targets, whose block RAMs are slow to
    output, off elsewhere) puts a register behind the window's block RAM reads too (the NMS's
    always have one), on ECP5 the DP16KD blocks' own output registers (instantiated, see
    :mod:`cornerpipe.gateware.stages.line_memory`); ``keypoints`` False leaves out the
    keypoint-list output (the paper's interface). ``speed`` is the ECP5 speed grade (6, 7 or 8;
    default 8, the fastest; ignored elsewhere). ``goal_mhz`` is nextpnr's ``--freq`` (default:
    the target's). The tools run in ``work_dir`` (default: a directory per design under the
    cornerpipe cache); outputs of unchanged steps are reused. The seeds are placed at once, one
    per core (this is a :func:`sweep` of one design). ``progress`` (a callable taking
    a message) hears about each step. ``top`` is ``"processor"`` (the bare processor) or
    ``"ip"`` (the IP core around it, :class:`~cornerpipe.gateware.axi.FastIP`, which needs
    ``keypoints``); the cycles per frame are the processor's either way. ``router`` is
    nextpnr's (``"router1"`` or ``"router2"``; default: see :meth:`Design.nextpnr_router`).
    ``grid_max_per_cell`` generates the grid on the keypoint list, with at most that many
    keypoints per cell (0: none). ``orb`` the ORB features on the keypoint list (with the
    Harris sums they need).

    Raises ValueError for bad arguments (the processor's from
    :meth:`ProcessorConfig.create <cornerpipe.gateware.ProcessorConfig.create>`) and
    :class:`~cornerpipe.tools.ToolError` when a tool is missing or fails.
    """
    if options is not None:
        preset, arc_length, score, nms, nms_ties, prefilter = (
            options.preset, options.arc_length, options.score, options.nms, options.nms_ties,
            options.prefilter)
    design = Design(target, max_width, max_height, preset, arc_length, score, nms, nms_ties,
                    lanes, registered_rams, keypoints, top, speed, goal_mhz, router, prefilter,
                    grid_max_per_cell, orb)
    outcome, = sweep([design], seeds, work_dir=work_dir, progress=progress)
    if isinstance(outcome, str):
        raise ToolError(outcome)
    return outcome
