"""The property sets, each on the configurations it is checked on, with its mode and depth:
the table ``make formal`` runs and ``tests/formal`` runs a test per row of."""

from dataclasses import dataclass

from ..gateware import ProcessorConfig
from ..gateware.layouts import CIRCLE_SIZE
from ..gateware.stages.score import ARC_MINIMA_LATENCY, MaxThresholdScore
from .driver import ENGINE, ENGINE_NOT_UNROLLED, ENGINE_SYNTHESISED, run_sby
from .properties.axi_lite import AxiLiteBench
from .properties.conservation import (
    FrameSyncBench,
    KeypointListBench,
    ProcessorFrameBench,
)
from .properties.grid import GridSelectorBench
from .properties.recovery import ProcessorRecoveryBench, RecoveryBench
from .properties.streams import (
    FrameEndBench,
    IpStreamBench,
    ProcessorStreamBench,
)
from .properties.window import (
    ArcMinimaBench,
    BestArcBench,
    CandidateBench,
    ThresholderBench,
)

__all__ = ["Check", "CHECKS", "small_config", "run_check"]


#: FrameSync as a processor with nms = 0 (lag 3 lines) at 4 lanes has it: 12 x 7 frames are
#: 3 beats a line, the shortest frames (in beats) any configuration takes, so that a bounded
#: check reaches a whole frame, its padding and the next SOF.
FRAME_SYNC = dict(max_width=12, max_height=8, lanes=4, lag=3, width=12, height=7)


#: The processor with the fewest cycles per frame: 3 beats a line at lanes 4, no NMS (lag 3
#: lines), no keypoint list; 43 cycles for a 12 x 7 frame.
FRAME_PROCESSOR = ProcessorConfig.create(max_width=12, max_height=7, lanes=4, nms=0,
                                         keypoints=False)

#: The cycles of garbage before the frames in the processor's recovery check.
PROCESSOR_GARBAGE = 6


def small_config(lanes=1):
    """The smallest processor worth proving things of: lines of up to 8 pixels, frames of up
    to 8 lines (the line buffers are 8 / lanes deep)."""
    return ProcessorConfig.create(max_width=8, max_height=8, lanes=lanes)


@dataclass(frozen=True)
class Check:
    """One sby task: a property set's bench on one configuration."""
    name: str
    property_set: str
    config: str
    bench: object       # a function of no arguments that builds the bench
    mode: str
    depth: int
    timeout: int = 300
    cone: bool = False     # cut to what the properties read (driver.CONE)
    engine: str = ENGINE   # or ENGINE_NOT_UNROLLED, ENGINE_SYNTHESISED (where each is faster)


CHECKS = (
    Check("streams_processor_lanes1", "1 stream rules", "processor, max_width 8, max_height 8, "
          "lanes 1, kraft2008", lambda: ProcessorStreamBench(small_config(1)), "prove", 3),
    Check("streams_processor_lanes2", "1 stream rules", "processor, max_width 8, max_height 8, "
          "lanes 2, kraft2008", lambda: ProcessorStreamBench(small_config(2)), "prove", 3),
    Check("streams_ip_lanes1", "1 stream rules", "FastIP, max_width 8, max_height 8, lanes 1",
          lambda: IpStreamBench(small_config(1)), "bmc", 12),
    Check("streams_frame_end", "1 stream rules", "FrameEnd (the IP's frame_done order), 2 "
          "frames in flight", FrameEndBench, "bmc", 20),
    Check("window_thresholder", "4 per-window logic", "Thresholder (one lane), two cycles",
          ThresholderBench, "prove", 2, engine=ENGINE_SYNTHESISED),
    Check("window_thresholder_one_cycle", "4 per-window logic", "Thresholder (one lane), one "
          "cycle on complemented bounds (no route registers)",
          lambda: ThresholderBench(route_registers=False), "prove", 2,
          engine=ENGINE_SYNTHESISED),
    Check("window_sad_n9", "4 per-window logic", "Candidate: SegmentTest n = 9, SadScore",
          lambda: CandidateBench(score="sad", arc_length=9), "prove", 7),
    # max-threshold in two halves (properties/window.py): the arc minima one arc a step,
    # complete in a bounded check of the pipeline's latency + 16 steps; then the maximum
    # over the arcs from free arc minima.
    # Deep enough for the last arc's step (ArcMinimaBench), and for the score behind the
    # minima plus the cycle the induction steps from (BestArcBench).
    Check("window_max_threshold_arcs_n9", "4 per-window logic", "MaxThresholdScore's arc "
          "minima, n = 9, one arc a step", lambda: ArcMinimaBench(arc_length=9), "bmc",
          ARC_MINIMA_LATENCY + CIRCLE_SIZE),
    Check("window_max_threshold_best", "4 per-window logic", "MaxThresholdScore from free "
          "arc minima", lambda: BestArcBench(arc_length=9), "prove",
          MaxThresholdScore.latency_for(arc_length=9) + 1),
    # FrameSync's properties read its flags and counts, not the pixels it passes on: run cut
    # to them (32.6 s of CPU cut, 69.7 s uncut).
    Check("conservation_framesync", "2 conservation", "FrameSync, lanes 4, lag 3 (nms 0), "
          "12 x 7 frames, max_width 12", lambda: FrameSyncBench(**FRAME_SYNC), "bmc", 34,
          cone=True, engine=ENGINE_SYNTHESISED),
    Check("conservation_keypoints", "2 conservation", "KeypointList, lanes 1, sad, "
          "max_width 8, max_height 8", lambda: KeypointListBench(
              score="sad", lanes=1, max_width=8, max_height=8), "bmc", 20),
    # The processor's frame flags and beats, not its pixels or scores: cut (6.3 s of CPU,
    # 21.5 s uncut).
    Check("conservation_processor_frame", "2 conservation", "processor, lanes 4, nms 0, no "
          "keypoint list, max_width 12, max_height 7: one 12 x 7 frame, no gaps or stalls",
          lambda: ProcessorFrameBench(FRAME_PROCESSOR, width=12, height=7), "bmc",
          FRAME_PROCESSOR.cycles_per_frame(12, 7) + 2, cone=True, engine=ENGINE_NOT_UNROLLED),
    # Cut, as conservation_framesync (7.7 s of CPU, 18.4 s uncut).
    Check("recovery_framesync", "3 recovery", "FrameSync, lanes 4, lag 3 (nms 0), 6 cycles "
          "of garbage, then 12 x 7 frames", lambda: RecoveryBench(**FRAME_SYNC, garbage=6),
          "bmc", 30, cone=True),
    # The processor's recovery reads its frame flags and candidates only: run cut to them
    # (its frame flags alone, 2 cycles of garbage, 76 steps: 163 s uncut, 6 s cut).
    Check("recovery_processor", "3 recovery", "processor, lanes 4, nms 0, no keypoint "
          f"list, max_width 12, max_height 7: {PROCESSOR_GARBAGE} cycles of garbage, then "
          "12 x 7 frames, no gaps or stalls",
          lambda: ProcessorRecoveryBench(FRAME_PROCESSOR, width=12, height=7,
                                         garbage=PROCESSOR_GARBAGE),
          "bmc", ProcessorRecoveryBench.depth_for(FRAME_PROCESSOR, width=12, height=7,
                                                  garbage=PROCESSOR_GARBAGE), cone=True,
          engine=ENGINE_NOT_UNROLLED),
    Check("grid_selector", "6 grid", "GridSelector, 2 cells a row, 2 rows of cells, at most 2 "
          "per cell", GridSelectorBench, "bmc", 12, cone=True),
    Check("axi_lite", "5 AXI4-Lite slave", "the IP's register map, max_width 8, max_height 8",
          lambda: AxiLiteBench(small_config(1)), "bmc", 12),
)


def run_check(check, root=None, vcd=True):
    """Run ``check``; returns the driver's :class:`~.driver.FormalResult` (``vcd``: see
    :func:`~.driver.run_sby`)."""
    return run_sby(check.name, check.bench(), mode=check.mode, depth=check.depth,
                   timeout=check.timeout, cone=check.cone, engine=check.engine, vcd=vcd,
                   root=root)
