"""The contiguity test: n contiguous bright or dark pixels out of 16 (Kraft 2008)."""

from amaranth.hdl import Cat, Signal
from amaranth.lib import stream
from amaranth.lib.wiring import In, Out

from ...spec import arcs
from ..layouts import flags_layout, segment_layout
from ..pipeline import DATA, Stage

__all__ = ["SegmentTest"]


#: Arcs whose results the first cycle ORs together: four neighbouring arcs of 9 span 12 flags.
ARCS_PER_GROUP = 4


class SegmentTest(Stage):
    """A pixel is a candidate (a corner before NMS) if one of the 16 arcs of ``arc_length``
    pixels is all bright or all dark, and it is an interior pixel.

    The first cycle finds, per polarity, whether one of each group of ``ARCS_PER_GROUP``
    neighbouring arcs is complete (8 bits in all); the second ORs those. Done in one cycle, the
    test is three to four levels of logic deep, as many as the carry chains of the score beside
    it.

    Latency: 2 cycles. Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    def __init__(self, *, arc_length):
        self.arc_length = arc_length
        super().__init__({
            "i": In(stream.Signature(flags_layout)),
            "o": Out(stream.Signature(segment_layout)),
        }, arc_length=arc_length)

    @staticmethod
    def latency_for(*, arc_length):
        return 2

    def logic(self, m):
        beat = self.i.payload
        all_arcs = arcs(self.arc_length)
        groups = [all_arcs[start:start + ARCS_PER_GROUP]
                  for start in range(0, len(all_arcs), ARCS_PER_GROUP)]

        def found(flags, group):
            return Cat(Cat(flags[k] for k in arc).all() for arc in group).any()

        partial = Signal(2 * len(groups), **DATA)   # an arc in the group, bright then dark
        interior = Signal()
        valid = Signal()
        m.d.sync += [partial[index].eq(found(flags, group))
                     for index, (flags, group) in enumerate(
                         (flags, group) for flags in (beat.bright, beat.dark)
                         for group in groups)]
        m.d.sync += [interior.eq(beat.interior), valid.eq(self.i.valid),
                     self.o.valid.eq(valid), self.o.payload.candidate.eq(interior & partial.any())]
