"""Deliberately broken designs, built only here: each property set must FAIL on one of them
with a counterexample, or it proves nothing worth having.

A :class:`Shim` presents the design it wraps with the same ports, passing every one through
except those ``mutate`` redrives (a later assignment to a signal wins in Amaranth)."""

from amaranth.hdl import Module, ResetSignal, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In

from cornerpipe.formal.properties.window import FreeArcMinima
from cornerpipe.gateware.axi.lite import SLVERR
from cornerpipe.gateware.layouts import BOUND_COPIES, complemented
from cornerpipe.gateware.stages.candidate import Candidate
from cornerpipe.gateware.stages.grid import GridSelector
from cornerpipe.gateware.stages.score import arc_minima
from cornerpipe.gateware.stages.segment_test import SegmentTest
from unused_elaboratables import never_elaborated


class Shim(wiring.Component):
    def __init__(self, inner, mutate):
        self.inner = inner
        self.mutate = mutate
        super().__init__(inner.signature)

    def elaborate(self, platform):
        m = Module()
        m.submodules.inner = inner = self.inner
        for name, member in self.signature.members.items():
            outer, wrapped = getattr(self, name), getattr(inner, name)
            if member.is_signature:
                if member.flow == In:
                    wiring.connect(m, wiring.flipped(outer), wrapped)
                else:
                    wiring.connect(m, wrapped, wiring.flipped(outer))
            elif member.flow == In:
                m.d.comb += Value.cast(wrapped).eq(outer)
            else:
                m.d.comb += Value.cast(outer).eq(wrapped)
        self.mutate(m, self, inner)
        return m


def valid_after_reset(dut):
    """The dense stream is valid in the cycle after a reset."""
    def mutate(m, outer, inner):
        was_reset = Signal(reset_less=True)
        m.d.sync += was_reset.eq(ResetSignal())
        m.d.comb += outer.o.valid.eq(inner.o.valid | was_reset)
    return Shim(dut, mutate)


def b_valid_dropped(dut):
    """The IP's write response drops its valid every other cycle, ready or not."""
    def mutate(m, outer, inner):
        toggle = Signal()
        m.d.sync += toggle.eq(~toggle)
        m.d.comb += [outer.s_axi_ctrl_bvalid.eq(inner.s_axi_ctrl_bvalid & toggle),
                     inner.s_axi_ctrl_bready.eq(outer.s_axi_ctrl_bready & toggle)]
    return Shim(dut, mutate)


def response_doubled(dut):
    """The AXI4-Lite slave answers each write twice: B is valid again the cycle after it was
    taken."""
    def mutate(m, outer, inner):
        again = Signal()
        m.d.sync += again.eq(inner.bvalid & outer.bready)
        m.d.comb += outer.bvalid.eq(inner.bvalid | again)
    return Shim(dut, mutate)


def always_slverr(dut):
    """The AXI4-Lite slave answers SLVERR to every write, also to those it makes."""
    def mutate(m, outer, inner):
        m.d.comb += outer.bresp.eq(SLVERR)
    return Shim(dut, mutate)


def beat_swallowed(dut):
    """FrameSync loses its third emitted beat: valid low in that one cycle."""
    def mutate(m, outer, inner):
        emitted = Signal(2)
        beat = inner.o.valid & inner.o.ready & inner.o.payload.tags[0].emit
        with m.If(beat & (emitted != 3)):
            m.d.sync += emitted.eq(emitted + 1)
        m.d.comb += outer.o.valid.eq(inner.o.valid & ~(beat & (emitted == 2)))
    return Shim(dut, mutate)


def output_beat_swallowed(dut):
    """The processor loses its third dense beat: valid low in the cycle it is taken."""
    def mutate(m, outer, inner):
        taken = Signal(2)
        beat = inner.o.valid & inner.o.ready
        with m.If(beat & (taken != 3)):
            m.d.sync += taken.eq(taken + 1)
        m.d.comb += outer.o.valid.eq(inner.o.valid & ~(beat & (taken == 2)))
    return Shim(dut, mutate)


def count_off_by_one(dut):
    """The keypoint list's end beat counts one keypoint too many."""
    def mutate(m, outer, inner):
        with m.If(inner.o.payload.end):
            m.d.comb += outer.o.payload.count.eq(inner.o.payload.count + 1)
    return Shim(dut, mutate)


def hangs_after_garbage(dut):
    """FrameSync (or the processor) stops emitting for good once it has taken a beat with
    both SOF and EOL set, something only garbage has: a core that never recovers."""
    def mutate(m, outer, inner):
        hung = Signal()
        with m.If(outer.i.valid & outer.i.ready & outer.i.payload.sof & outer.i.payload.eol):
            m.d.sync += hung.eq(1)
        m.d.comb += outer.o.valid.eq(inner.o.valid & ~hung)
    return Shim(dut, mutate)


def arc_off_by_one(*, score, arc_length):
    """The candidate stage with a segment test one pixel short of the arc length."""
    with never_elaborated():    # the segment test it was built with, dropped here
        candidate = Candidate(score=score, arc_length=arc_length)
        candidate.segment_test = SegmentTest(arc_length=arc_length - 1)
    return candidate


def arc_minimum_one_short(m, beat, *, arc_length):
    """The max-threshold score's arc minima over arcs one pixel short of the arc length."""
    return arc_minima(m, beat, arc_length=arc_length - 1)


class ScoreOffByOne(FreeArcMinima):
    """The max-threshold score (from free arc minima) one too high."""

    def tree(self, m, beat):
        score, latency = super().tree(m, beat)
        return score + 1, latency


def held_into_reset(dut, output):
    """The ``output`` port (a valid or a ready) stays as it was into the first cycle of a
    reset, as a registered reset leaves it: the AXI rule (low in every cycle of reset) fails."""
    def mutate(m, outer, inner):
        was_high = Signal(reset_less=True)
        m.d.sync += was_high.eq(getattr(inner, output))
        m.d.comb += getattr(outer, output).eq(getattr(inner, output)
                                              | ResetSignal() & was_high)
    return Shim(dut, mutate)


def bounds_not_complemented(dut):
    """The thresholder of one cycle given the bounds as they are, not complemented (what a
    window and a thresholder that disagree on their form would do)."""
    def mutate(m, outer, inner):
        for copy in range(BOUND_COPIES):
            m.d.comb += [
                inner.i.payload.upper[copy].eq(complemented(outer.i.payload.upper[copy])),
                inner.i.payload.lower[copy].eq(complemented(outer.i.payload.lower[copy])),
            ]
    shim = Shim(dut, mutate)
    shim.latency = dut.latency      # what the bench waits for
    return shim


def end_not_waiting(dut):
    """FrameEnd lets every end beat go at once, as the IP did before it had one: frame_done
    ahead of the frame's last dense beats."""
    def mutate(m, outer, inner):
        m.d.comb += outer.done.eq(1)
    return Shim(dut, mutate)


def per_cell_off(dut, by):
    """The grid's selector told ``per_cell`` ``by`` more than the frame's (one more: a cell
    sends one too many; one fewer: a keypoint ranked within K is dropped)."""
    def mutate(m, outer, inner):
        m.d.comb += inner.per_cell.eq(outer.per_cell + by)
    return Shim(dut, mutate)


class NotClearedAfterReset(GridSelector):
    """The grid's selector keeping the words of an interrupted frame through a reset, as it
    did: the next frame's cells start with them."""

    def _clear_after_reset(self, m, banks, clearing):
        m.d.comb += clearing.eq(0)
