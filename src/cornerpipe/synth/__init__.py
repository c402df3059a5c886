"""Synthesis and place and route of the FAST processor with the YoWASP tools.

:func:`synthesize` writes the processor's Verilog, runs yosys (``synth_ice40``, ``synth_ecp5``
or ``synth_xilinx``) and, for the iCE40 and ECP5 targets, nextpnr once per placement seed; it
measures the cycles per frame in a Verilator simulation of one ``max_width`` x ``max_height``
frame, and returns a :class:`SynthResult`. Every number is read from a JSON file the tools
write (yosys ``stat -json``, nextpnr ``--report``); logs are kept in the work directory and only
quoted when a tool fails.

Where the numbers come from (``Resources.sources`` says the same per result):

==================  =========================  ===========================  =======================
field               iCE40                      ECP5                         Xilinx (xc7, xc3s)
==================  =========================  ===========================  =======================
``luts``            yosys ``SB_LUT4``          yosys ``LUT4`` + 2 per       yosys ``LUT1``..``LUT6``
                                               ``CCU2C``                    + ``INV`` (a LUT1)
``flip_flops``      yosys ``SB_DFF*``          nextpnr ``TRELLIS_FF``       yosys ``FD*``
``carry_cells``     yosys ``SB_CARRY``         yosys ``CCU2C``              yosys ``CARRY4``,
                                                                            ``CARRY8``, ``MUXCY``
``block_rams``      nextpnr ``ICESTORM_RAM``   nextpnr ``DP16KD``           yosys ``RAMB*``
``lut_rams``        (none on iCE40)            yosys ``TRELLIS_DPR16X4``    yosys ``RAM<n>*``,
                                                                            ``SRL*``
``dsps``            nextpnr ``ICESTORM_DSP``   nextpnr ``MULT18X18D``       yosys ``DSP48*``,
                                                                            ``MULT18X18*``
``logic_cells``     nextpnr ``ICESTORM_LC``    nextpnr ``TRELLIS_COMB``     none (no PnR)
==================  =========================  ===========================  =======================

``luts`` counts the LUTs yosys maps the logic to (what the paper's Table 1 counts);
``logic_cells`` is nextpnr's count of the LUT sites the placed design occupies, which on iCE40
also holds the flip-flops and carries that have no LUT of their own. ``block_ram_bits`` is the
capacity of the used blocks (4 kbit iCE40, 18 kbit ECP5 / RAMB18 / RAMB16, 36 kbit RAMB36) and
``memory_bits`` the size of the design's memories, from a yosys ``stat`` of the RTL before
mapping. Fmax is nextpnr's achieved frequency per seed; the median is over the seeds; Mpixel/s
is the median Fmax at one pixel per clock; frames/s divides it by the simulated cycles per frame.

The modules, by what they are: :mod:`.results` (:class:`SynthResult`, :class:`TimedOut` and
the printed table), :mod:`.sweeps` (:func:`sweep`: many designs at once, each placement run a
job of :func:`cornerpipe.batch.ordered_map`, killed past its time limit), :mod:`.single`
(:func:`synthesize`, a sweep of one design), :mod:`.wrapper` (:class:`PinLimitedTop`, for a
package with fewer pins than the ports), :mod:`.targets` (the targets and the resource
counting), :mod:`.runs` (the tool runs, each reused when its inputs are unchanged) and
:mod:`.report` (``cornerpipe report``).
"""

from ..tools import ToolError, ToolTimeout
from .results import SynthResult, TimedOut, format_result
from .runs import tool_versions
from .single import synthesize
from .sweeps import ROUTERS, TOPS, CycleCount, Design, Placement, frame_image, run_job, sweep
from .targets import ECP5_SPEEDS, FAMILIES, LABELS, TARGETS, Family, Resources, Target
from .wrapper import PinLimitedTop

__all__ = ["TARGETS", "TOPS", "ROUTERS", "FAMILIES", "ECP5_SPEEDS", "LABELS", "Target", "Family",
           "Resources",
           "SynthResult", "PinLimitedTop", "synthesize", "Design", "Placement", "CycleCount",
           "run_job", "TimedOut", "sweep", "tool_versions", "format_result", "ToolError",
           "ToolTimeout", "frame_image"]
